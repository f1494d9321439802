"""Benchmark scenarios: a string like "push:dv=0.5,dir=90" -> env settings and a success rule.

Defaults that depend on the robot (walking speed, stair tread) are chosen by its number of legs,
so a new RobotSpec gets the quadruped's or the biped's benchmark.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from locobench.controllers.registry import parse_spec_string
from locobench.envs.robots import RobotSpec
from locobench.envs.tasks import CommandConfig, Push, PushConfig
from locobench.envs.terrain import TERRAIN_KEYS, TERRAIN_LADDERS, TERRAIN_TYPES, TerrainConfig, generate_terrain

PUSH_WINDOW_S = 4.0  # a push is survived when there is no fall in the 4 s after it
FLAT_RAMP_S = 0.5  # commands ramp up from standing, so a 1 m/s step is not an impulse


def _is_biped(spec: RobotSpec) -> bool:
    return spec.n_legs == 2


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario: its name, the given string, every parameter (defaults filled in), and
    what the env needs."""

    name: str
    text: str
    params: dict[str, Any]
    env_kwargs: dict[str, Any] = field(compare=False)
    goal_x: float | None = None  # terrain: the base must pass this x
    push_time_s: float | None = None

    @property
    def duration_s(self) -> float:
        return float(self.env_kwargs["max_episode_s"])


def _flat(p: dict[str, Any], spec: RobotSpec, quick: bool) -> Scenario:
    defaults = {"vx": 0.0, "vy": 0.0, "yaw": 0.0, "duration": 5.0 if quick else 20.0}
    p = _fill("flat", p, defaults)
    command = CommandConfig(vx=p["vx"], vy=p["vy"], yaw=p["yaw"], ramp_s=FLAT_RAMP_S)
    return Scenario("flat", "", p, {"task": "flat", "command": command, "max_episode_s": p["duration"]})


def _push(p: dict[str, Any], spec: RobotSpec, quick: bool) -> Scenario:
    defaults = {"dv": None, "dir": 0.0, "vx": 0.2 if _is_biped(spec) else 0.3, "t": 3.0, "dur": 0.1}
    p = _fill("push", p, defaults, required=("dv",))
    push = PushConfig(pushes=(Push(dv=p["dv"], dir_deg=p["dir"], start_s=p["t"], duration_s=p["dur"]),))
    command = CommandConfig(vx=p["vx"], ramp_s=FLAT_RAMP_S)
    duration = p["t"] + p["dur"] + PUSH_WINDOW_S
    return Scenario("push", "", p, {"task": "push", "command": command, "push": push, "max_episode_s": duration},
                    push_time_s=p["t"])


def _terrain(p: dict[str, Any], spec: RobotSpec, quick: bool) -> Scenario:
    ttype = p.get("type")
    if ttype not in TERRAIN_TYPES or ttype == "flat":
        valid = [t for t in TERRAIN_TYPES if t != "flat"]
        raise ValueError(f"terrain scenario: unknown terrain type {ttype!r}; expected one of: {', '.join(valid)}")
    key = TERRAIN_KEYS[ttype]
    defaults = {"type": ttype, key: None, "level": None, "vx": 0.25 if _is_biped(spec) else 0.4}
    p = _fill("terrain", p, defaults)
    if (p[key] is None) == (p["level"] is None):
        raise ValueError(f"terrain scenario {ttype!r}: give either {key}=... or level=... "
                         f"(levels 0..{len(TERRAIN_LADDERS[ttype]) - 1}: {TERRAIN_LADDERS[ttype]})")
    level = 0 if p["level"] is None else int(p["level"])
    tread = 0.35 if _is_biped(spec) else 0.30
    terrain = TerrainConfig(type=ttype, size=p[key], level=level, tread=tread)
    p[key] = terrain.value()
    if p["vx"] <= 0:
        raise ValueError(f"terrain scenario: vx must be > 0 to cross the patch, got {p['vx']}")
    goal = generate_terrain(terrain, seed=0).goal_x  # the layout (not the roughness) is seed-independent
    duration = 2.0 * goal / p["vx"] + 5.0  # twice the nominal time to the goal, plus 5 s
    command = CommandConfig(vx=p["vx"], ramp_s=FLAT_RAMP_S, heading_hold=True)
    kwargs = {"task": "terrain", "command": command, "terrain": terrain, "max_episode_s": duration}
    return Scenario("terrain", "", p, kwargs, goal_x=goal)


SCENARIOS = {"flat": _flat, "push": _push, "terrain": _terrain}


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
    return replace(SCENARIOS[name](params, spec, quick), text=text)
