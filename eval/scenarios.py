"""Benchmark scenarios: a string like "push:dv=0.5,dir=90" -> env settings, when the episode ends,
and the success rule, which each scenario owns (`Scenario.failure`).

Defaults that depend on the robot (its gait cycle, walking speeds, stair tread, the terrain sizes
it may meet) are its RobotBenchmark (eval/robot_benchmark.py): its module's, or the Go1's scaled to
its size.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from locobench.controllers.registry import parse_spec_string
from locobench.envs.core import MAX_MOTOR_FLAT_TO
from locobench.envs.robots import RobotSpec
from locobench.envs.tasks import CommandConfig, Push, PushConfig
from locobench.envs.terrain import TERRAIN_KEYS, TERRAIN_LADDERS, TERRAIN_TYPES, TerrainConfig, generate_terrain
from locobench.eval.metrics import EpisodeTrace, TrackingRule
from locobench.eval.robot_benchmark import benchmark_of

# The version of what a scenario string means (its episode distribution and success rule). It is part
# of every record and of the resume key: after a change that moves results, bump it, and a results
# directory reruns its episodes instead of mixing old and new ones. 1: before seeds varied the trial;
# 2: seeds vary the trial, success means 70 % progress; 3: 90 % progress after the ramp, pushes at a
# stratified time within four gait cycles, judged on the last two cycles' RMS, biped stairs from 1 cm.
PROTOCOL_VERSION = 3

PUSH_WINDOW_S = 4.0  # a push is survived when there is no fall in the 4 s after it (the episode then ends)
PUSH_CYCLES = 4  # the push comes anywhere in this many gait cycles after `t`: a controller cannot time it
PUSH_STRATA = 8  # the gait cycle's phase strata: seed k pushes in stratum push_stratum(k)
FLAT_RAMP_S = 0.5  # commands ramp up from standing, so a 1 m/s step is not an impulse

# What a seed varies, as a real trial would (`vary=0` in a scenario turns it off): the push time
# (over PUSH_CYCLES gait cycles, its phase stratum by seed: push_stratum) and the command's start (uniform over
# one gait cycle), the home joint angles by up to INIT_JOINT_NOISE_RAD, and the ground's friction by
# up to FRICTION_JITTER (relative) where the scenario does not fix it.
INIT_JOINT_NOISE_RAD = 0.02
FRICTION_JITTER = 0.1
TRACKING = TrackingRule()


def push_stratum(seed: int) -> int:
    """The phase stratum of seed k: k mod 8 with its three bits reversed (0, 4, 2, 6, 1, 5, 3, 7), so
    that every eight consecutive seeds cover the gait cycle once and the first few spread over it
    (seeds 0-4: eighths 0, 4, 2, 6 and 1, no gap wider than a quarter cycle)."""
    k = seed % PUSH_STRATA
    return int(f"{k:03b}"[::-1], 2)


def terrain_ladder(ttype: str, spec: RobotSpec) -> tuple[float, ...]:
    """The sizes of a terrain type's ladder for this robot, easiest first."""
    return tuple(float(v) for v in benchmark_of(spec).ladders.get(ttype, TERRAIN_LADDERS[ttype]))


MAX_DURATION_S = 3600.0
MAX_PUSH_DV = 5.0  # m/s: beyond it a push launches the robot rather than testing its balance
MAX_PUSH_DURATION_S = 1.0  # a push, not a steady wind
# The smallest terrain size per size key is zero, itself excluded; the largest a robot of the class
# could meet is its RobotBenchmark.terrain_highs.
TERRAIN_UNITS = {"deg": "deg", "rise": "m", "amp": "m", "height": "m", "width": "m", "gap": "m", "mu": ""}


def _in_range(scenario: str, key: str, value: float, low: float, high: float, what: str, unit: str = "",
              low_open: bool = False) -> None:
    """A one-line error naming the key, the value and the allowed range, unless low <= value <= high."""
    if (value > low if low_open else value >= low) and value <= high:
        return
    unit = f" {unit}" if unit else ""
    raise ValueError(f"scenario {scenario!r}: {key}={value:g} is outside {what} "
                     f"{'(' if low_open else '['}{low:g}, {high:g}]{unit}")


def _check_command(scenario: str, p: dict[str, Any], spec: RobotSpec, keys: tuple[str, ...]) -> None:
    """Commanded speeds inside the robot's command limits (RobotSpec.command_limits: the envelope a
    benchmark may ask of the class, wider than the RL sampling range command_ranges)."""
    ranges = dict(zip(("vx", "vy", "yaw"), spec.command_limits, strict=True))
    units = {"vx": "m/s", "vy": "m/s", "yaw": "rad/s"}
    for key in keys:
        low, high = ranges[key]
        _in_range(scenario, key, p[key], low, high, f"the {spec.name}'s command limits", units[key])


@dataclass(frozen=True)
class EpisodeEnd:
    """What the runner saw of an episode, for its scenario to judge."""

    trace: EpisodeTrace
    fell: bool
    error: str | None
    reached_goal: bool
    command_start_s: float
    push_start_s: tuple[float, ...] = ()


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario: its name, the given string, every parameter (defaults filled in), what the
    env needs, and (in subclasses) its success rule and what it measures beyond every scenario."""

    name: str
    text: str
    params: dict[str, Any]
    env_kwargs: dict[str, Any] = field(compare=False)
    cycle_s: float = 0.5  # the robot's gait cycle: the window of the jitters and of the tracking averages

    @property
    def duration_s(self) -> float:
        return float(self.env_kwargs["max_episode_s"])

    @property
    def goal_x(self) -> float | None:
        return None

    def env_kwargs_for(self, seed: int) -> dict[str, Any]:
        """The env settings of this seed's episode (a push's phase stratum depends on the seed)."""
        return self.env_kwargs

    def end_s(self, push_start_s: tuple[float, ...]) -> float:
        """When the episode ends, given what the seed drew."""
        return self.duration_s

    def ramp_end_s(self, command_start_s: float) -> float:
        return command_start_s + FLAT_RAMP_S

    def failure(self, end: EpisodeEnd) -> str | None:
        """None if the episode did its task, else why not ("fell", "error", or the rule it missed)."""
        if end.error is not None:
            return "error"
        if end.fell:
            return "fell"
        return self._missed(end)

    def _missed(self, end: EpisodeEnd) -> str | None:
        return None

    def measures(self, end: EpisodeEnd, spec: RobotSpec) -> dict[str, Any]:
        """Record fields this kind of scenario adds."""
        return {}


@dataclass(frozen=True)
class FlatScenario(Scenario):
    """Walk at a commanded velocity: success is no fall and tracking (TrackingRule.walking_failure)."""

    def _missed(self, end: EpisodeEnd) -> str | None:
        return TRACKING.walking_failure(end.trace, self.cycle_s, self.ramp_end_s(end.command_start_s))


@dataclass(frozen=True)
class PushScenario(Scenario):
    """Walk, take one push at a time the seed draws, and keep walking: no fall in the PUSH_WINDOW_S
    after it (the episode ends then), and the walk tracked again over the last gait cycles."""

    def env_kwargs_for(self, seed: int) -> dict[str, Any]:
        push_config: PushConfig = self.env_kwargs["push"]
        (push,) = push_config.pushes
        if push.strata == 1:
            return self.env_kwargs
        return {**self.env_kwargs, "push": replace(push_config, pushes=(replace(push, stratum=push_stratum(seed)),))}

    def end_s(self, push_start_s: tuple[float, ...]) -> float:
        return min(self.duration_s, max(push_start_s, default=0.0) + self.params["dur"] + PUSH_WINDOW_S)

    def _missed(self, end: EpisodeEnd) -> str | None:
        return TRACKING.resume_failure(end.trace, self.cycle_s)

    def measures(self, end: EpisodeEnd, spec: RobotSpec) -> dict[str, Any]:
        push_end = max(end.push_start_s, default=0.0) + self.params["dur"]
        bound = TRACKING.velocity_bound(abs(self.params["vx"]))
        recovered = None if end.fell or end.error else end.trace.recovery_time(push_end, self.cycle_s, bound)
        return {"impulse_Ns": spec.total_mass * self.params["dv"],
                "resume_error": TRACKING.resume_error(end.trace, self.cycle_s),
                "recovery_time_s": recovered}  # from the push's end until the cycle-averaged error stays in bound


@dataclass(frozen=True)
class TerrainScenario(Scenario):
    """Cross a patch: success is the base passing `goal` (0.5 m beyond the patch) in time, no fall."""

    goal: float = 0.0

    @property
    def goal_x(self) -> float | None:
        return self.goal

    def _missed(self, end: EpisodeEnd) -> str | None:
        return None if end.reached_goal else "timeout"

    def measures(self, end: EpisodeEnd, spec: RobotSpec) -> dict[str, Any]:
        return {"reached_goal": end.reached_goal, "goal_x": self.goal}


# What the robot or its world may differ by from the model a controller was built on (the
# `mismatch` family): key -> (value as modelled, lowest, highest, meaning).
MISMATCH_KEYS: dict[str, tuple[float, float, float, str]] = {
    "payload": (0.0, 0.0, 1.0, "unmodelled mass on the torso, as a fraction of the robot's"),
    "strength": (1.0, 0.1, 1.0, "every motor's torque, as a fraction of its model"),
    "latency": (0.0, 0.0, 0.1, "s between a command and the motors acting on it"),
    "noise": (0.0, 0.0, 5.0, "sensor noise on what the controller reads, in units of eval/sensor_noise.py's"),
    "friction": (1.0, 0.05, 2.0, "the ground's friction, as a fraction of the modelled 0.9"),
    "flat_to": (0.0, 0.0, MAX_MOTOR_FLAT_TO, "the fraction of no-load speed up to which every motor keeps its "
                "full torque (0: the modelled line from the stall torque)"),
}


def _flat(p: dict[str, Any], spec: RobotSpec, quick: bool) -> Scenario:
    defaults = {"vx": 0.0, "vy": 0.0, "yaw": 0.0, "duration": 5.0 if quick else 20.0, "vary": 1.0}
    given = {k for k in p if k in MISMATCH_KEYS}
    p = _fill("flat", p, {**defaults, **{k: v[0] for k, v in MISMATCH_KEYS.items()}})
    _check_command("flat", p, spec, ("vx", "vy", "yaw"))
    _in_range("flat", "duration", p["duration"], 0.0, MAX_DURATION_S, "the allowed episode length", "s",
              low_open=True)
    for key in given:
        _, low, high, what = MISMATCH_KEYS[key]
        _in_range("flat", key, p[key], low, high, f"the range of {key} ({what})")
    vary = _vary("flat", p)
    command = CommandConfig(vx=p["vx"], vy=p["vy"], yaw=p["yaw"], ramp_s=FLAT_RAMP_S,
                            start_jitter_s=_gait_cycle(spec) if vary else 0.0)
    kwargs = {"task": "flat", "command": command, "max_episode_s": p["duration"], **_seed_variation(vary),
              **_mismatch(p, spec)}
    for key in set(MISMATCH_KEYS) - given:  # a record's params show only the mismatch it was given
        del p[key]
    return FlatScenario("flat", "", p, kwargs)


def _mismatch(p: dict[str, Any], spec: RobotSpec) -> dict[str, Any]:
    """The env settings of the mismatch keys that differ from the model (noise is the runner's)."""
    out: dict[str, Any] = {}
    if p["payload"] > 0:
        out["added_mass"] = p["payload"] * spec.total_mass
    if p["strength"] != 1.0:
        out["motor_strength"] = p["strength"]
    if p["latency"] > 0:
        out["command_latency_s"] = p["latency"]
    if p["friction"] != 1.0:
        out["friction"] = p["friction"] * TerrainConfig().friction
    if p["flat_to"] > 0:
        out["motor_flat_to"] = p["flat_to"]
    return out


def _push(p: dict[str, Any], spec: RobotSpec, quick: bool) -> Scenario:
    defaults = {"dv": None, "dir": 0.0, "vx": benchmark_of(spec).push_vx, "t": 2.0, "dur": 0.1, "vary": 1.0}
    p = _fill("push", p, defaults, required=("dv",))
    _in_range("push", "dv", p["dv"], 0.0, MAX_PUSH_DV, "the allowed velocity change", "m/s")
    _check_command("push", p, spec, ("vx",))
    _in_range("push", "t", p["t"], 0.0, MAX_DURATION_S, "the episode", "s")
    _in_range("push", "dur", p["dur"], 0.0, MAX_PUSH_DURATION_S, "a push's duration", "s", low_open=True)
    vary = _vary("push", p)
    cycle = _gait_cycle(spec)
    window = PUSH_CYCLES * cycle if vary else 0.0
    push = PushConfig(pushes=(Push(dv=p["dv"], dir_deg=p["dir"], start_s=p["t"], duration_s=p["dur"],
                                   jitter_s=window, cycle_s=cycle, strata=PUSH_STRATA if vary else 1),))
    command = CommandConfig(vx=p["vx"], ramp_s=FLAT_RAMP_S, start_jitter_s=cycle if vary else 0.0)
    duration = p["t"] + window + p["dur"] + PUSH_WINDOW_S  # the window after the latest possible push
    kwargs = {"task": "push", "command": command, "push": push, "max_episode_s": duration, **_seed_variation(vary)}
    return PushScenario("push", "", p, kwargs)


def _terrain(p: dict[str, Any], spec: RobotSpec, quick: bool) -> Scenario:
    ttype = p.get("type")
    if ttype not in TERRAIN_TYPES or ttype == "flat":
        valid = [t for t in TERRAIN_TYPES if t != "flat"]
        raise ValueError(f"terrain scenario: unknown terrain type {ttype!r}; expected one of: {', '.join(valid)}")
    key = TERRAIN_KEYS[ttype]
    settings = benchmark_of(spec)
    defaults = {"type": ttype, key: None, "level": None, "vx": settings.terrain_vx, "vary": 1.0}
    p = _fill("terrain", p, defaults)
    if (p[key] is None) == (p["level"] is None):
        raise ValueError(f"terrain scenario {ttype!r}: give either {key}=... or level=... "
                         f"(levels 0..{len(terrain_ladder(ttype, spec)) - 1}: {terrain_ladder(ttype, spec)})")
    if p[key] is not None:
        _in_range("terrain", key, p[key], 0.0, settings.terrain_highs[key],
                  f"the {ttype} sizes a {spec.name}-class robot could meet", TERRAIN_UNITS[key], low_open=True)
    tread = settings.stair_tread
    size = p[key]
    if size is None:
        ladder = terrain_ladder(ttype, spec)
        level = p["level"]
        if not (level == int(level) and 0 <= level < len(ladder)):
            raise ValueError(f"scenario 'terrain': level {level:g} out of range for {ttype!r} on the {spec.name}: "
                             f"its ladder has {len(ladder)} levels (0..{len(ladder) - 1}: {ladder})")
        size = ladder[int(level)]
    try:
        terrain = TerrainConfig(type=ttype, size=size, tread=tread)
    except ValueError as exc:
        raise ValueError(f"scenario 'terrain': {exc}") from exc
    p[key] = terrain.value()
    if p["vx"] <= 0:
        raise ValueError(f"scenario 'terrain': vx must be > 0 to cross the patch, got {p['vx']:g}")
    _check_command("terrain", p, spec, ("vx",))
    goal = generate_terrain(terrain, seed=0).goal_x  # the layout (not the roughness) is seed-independent
    duration = 2.0 * goal / p["vx"] + 5.0  # twice the nominal time to the goal, plus 5 s
    vary = _vary("terrain", p)
    command = CommandConfig(vx=p["vx"], ramp_s=FLAT_RAMP_S, heading_hold=True,
                            start_jitter_s=_gait_cycle(spec) if vary else 0.0)
    kwargs = {"task": "terrain", "command": command, "terrain": terrain, "max_episode_s": duration,
              **_seed_variation(vary)}
    return TerrainScenario("terrain", "", p, kwargs, goal=goal)


SCENARIOS = {"flat": _flat, "push": _push, "terrain": _terrain}


def _gait_cycle(spec: RobotSpec) -> float:
    return benchmark_of(spec).gait_cycle_s


def _vary(name: str, p: dict[str, Any]) -> bool:
    if p["vary"] not in (0.0, 1.0):
        raise ValueError(f"scenario {name!r}: vary must be 1 (a seed varies the trial) or 0, got {p['vary']:g}")
    return p["vary"] == 1.0


def _seed_variation(vary: bool) -> dict[str, float]:
    """The env settings through which a seed varies a trial (the push and command draws are in their configs)."""
    return {"init_joint_noise": INIT_JOINT_NOISE_RAD, "friction_jitter": FRICTION_JITTER} if vary else {}


def _fill(name: str, given: dict[str, Any], defaults: dict[str, Any], required: tuple[str, ...] = ()) -> dict[str, Any]:
    """Defaults filled in; unknown, missing required and non-finite values named in the error."""
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise ValueError(f"scenario {name!r}: unknown key(s) {unknown}; expected some of: {', '.join(defaults)}")
    p = {**defaults, **given}
    for k, v in given.items():
        if k == "type":
            continue
        if not isinstance(v, float) or not math.isfinite(v):
            raise ValueError(f"scenario {name!r}: {k} must be a finite number, got {v!r}")
    missing = [k for k in required if p[k] is None]
    if missing:
        raise ValueError(f"scenario {name!r}: missing required key(s) {missing}")
    return p


def parse_scenario(text: str, spec: RobotSpec, quick: bool = False) -> Scenario:
    """Parse 'NAME' or 'NAME:key=value,...' for a robot; errors name the bad name or key."""
    name, params = parse_spec_string(text)
    if name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; expected one of: {', '.join(SCENARIOS)}")
    return replace(SCENARIOS[name](params, spec, quick), text=text, cycle_s=_gait_cycle(spec))
