"""Velocity commands and pushes: the disturbances and goals of an episode, as configs + per-env state.

Everything random is drawn from the env's own generator, so an episode is a pure function of its
seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


def _check_finite(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not math.isfinite(value):
            raise ValueError(f"{owner}: {name} must be finite, got {value!r}")


@dataclass(frozen=True)
class CommandConfig:
    """Target base velocity (vx, vy in m/s, yaw rate in rad/s) in the heading frame.

    Fixed by default; with `sample=True` a new target is drawn uniformly from `ranges` every
    `resample_s`. Each new target is reached by a linear ramp of `ramp_s` seconds (the first one
    ramps up from standing). With `heading_hold=True` the yaw-rate component steers the heading back
    to its start value instead (yaw = clip(gain * heading error, +-1 rad/s)), as terrain crossings do.
    With `start_jitter_s` > 0 the first target starts (its ramp begins) at a time drawn per episode,
    uniform in [0, start_jitter_s]: the phase of the controller's gait when the command arrives varies.
    """

    vx: float = 0.0
    vy: float = 0.0
    yaw: float = 0.0
    sample: bool = False
    ranges: tuple[tuple[float, float], ...] | None = None  # None: the robot's command_ranges
    resample_s: float = 10.0
    ramp_s: float = 0.0
    heading_hold: bool = False
    heading_gain: float = 1.0
    start_jitter_s: float = 0.0

    def __post_init__(self) -> None:
        _check_finite("CommandConfig", vx=self.vx, vy=self.vy, yaw=self.yaw, ramp_s=self.ramp_s,
                      start_jitter_s=self.start_jitter_s)
        if self.ramp_s < 0 or self.resample_s <= 0 or self.start_jitter_s < 0:
            raise ValueError(f"CommandConfig: ramp_s and start_jitter_s must be >= 0 and resample_s > 0, "
                             f"got {self.ramp_s}, {self.start_jitter_s}, {self.resample_s}")
        if self.ranges is not None and (len(self.ranges) != 3 or any(lo > hi for lo, hi in self.ranges)):
            raise ValueError(f"CommandConfig: ranges must be three (low, high) pairs, got {self.ranges!r}")


@dataclass(frozen=True)
class Push:
    """One push: velocity change `dv` (m/s) of the whole robot, horizontal direction `dir_deg` in the
    heading frame at push start (0 = forward, 90 = left), from `start_s` for `duration_s`.

    With `jitter_s` > 0 the start is drawn per episode, uniform in [start_s, start_s + jitter_s], so
    a controller cannot know when it comes. With `cycle_s` > 0 and `strata` > 1 (the window then a
    whole number of cycles) the draw keeps to phase stratum `stratum` of a cycle of that length:
    uniform over the window's cycles, and within a cycle uniform over [stratum, stratum + 1) / strata
    of it (a benchmark gives each seed its stratum, eval/scenarios.py)."""

    dv: float
    dir_deg: float = 0.0
    start_s: float = 3.0
    duration_s: float = 0.1
    jitter_s: float = 0.0
    cycle_s: float = 0.0
    strata: int = 1
    stratum: int = 0

    def __post_init__(self) -> None:
        _check_finite("Push", dv=self.dv, dir_deg=self.dir_deg, start_s=self.start_s, duration_s=self.duration_s,
                      jitter_s=self.jitter_s, cycle_s=self.cycle_s)
        if self.dv < 0 or self.duration_s <= 0 or self.start_s < 0 or self.jitter_s < 0 or self.cycle_s < 0:
            raise ValueError(f"Push: need dv >= 0, duration_s > 0, start_s >= 0, jitter_s >= 0, cycle_s >= 0, "
                             f"got {self}")
        if not (isinstance(self.strata, int) and self.strata >= 1 and 0 <= self.stratum < self.strata):
            raise ValueError(f"Push: need whole strata >= 1 and 0 <= stratum < strata, got {self.strata}, "
                             f"{self.stratum}")
        cycles = self.jitter_s / self.cycle_s if self.cycle_s > 0 else 0.0
        if self.strata > 1 and self.jitter_s > 0 and (self.cycle_s <= 0 or abs(cycles - round(cycles)) > 1e-9
                                                      or round(cycles) < 1):
            raise ValueError(f"Push: a stratified push needs jitter_s a whole number of cycles of cycle_s > 0, "
                             f"got jitter_s={self.jitter_s}, cycle_s={self.cycle_s}")

    def draw_start(self, rng: np.random.Generator) -> float:
        """This episode's start time (s)."""
        if self.jitter_s <= 0:
            return self.start_s
        if self.cycle_s <= 0 or self.strata == 1:
            return self.start_s + rng.uniform(0.0, self.jitter_s)
        cycles = round(self.jitter_s / self.cycle_s)
        phase = (self.stratum + rng.uniform()) / self.strata
        return self.start_s + self.cycle_s * (int(rng.integers(cycles)) + phase)


@dataclass(frozen=True)
class PushConfig:
    """Pushes on the torso: a fixed list, and/or random ones every U(interval_s) seconds with
    dv ~ U(dv_range) in a uniformly random direction. Force = m_total * dv / duration at the torso
    CoM, through `xfrc_applied`, so the impulse is m_total * dv."""

    pushes: tuple[Push, ...] = ()
    random: bool = False
    interval_s: tuple[float, float] = (2.0, 4.0)
    dv_range: tuple[float, float] = (0.2, 0.8)
    duration_s: float = 0.1

    def __post_init__(self) -> None:
        # accept what gym.make kwargs carry: a list of Push or of dicts of Push fields
        pushes = tuple(Push(**p) if isinstance(p, dict) else p for p in self.pushes)
        if not all(isinstance(p, Push) for p in pushes):
            raise ValueError(f"PushConfig: pushes must be Push objects or dicts, got {self.pushes!r}")
        object.__setattr__(self, "pushes", tuple(sorted(pushes, key=lambda p: p.start_s)))
        for a, b in zip(self.pushes, self.pushes[1:], strict=False):
            if b.start_s < a.start_s + a.jitter_s + a.duration_s:
                raise ValueError(f"PushConfig: pushes overlap ({a} and {b}); give them one after the other")
        if self.random and not (0 < self.interval_s[0] <= self.interval_s[1]):
            raise ValueError(f"PushConfig: interval_s must be 0 < low <= high, got {self.interval_s}")
        if self.random and not (0 <= self.dv_range[0] <= self.dv_range[1]):
            raise ValueError(f"PushConfig: dv_range must be 0 <= low <= high, got {self.dv_range}")


@dataclass
class ScheduledPush:
    """A push in physics steps, its force direction fixed when it starts."""

    start_step: int
    n_steps: int
    dv: float
    dir_deg: float
    force: np.ndarray | None = None  # world force (N), set at the first active step

    @property
    def end_step(self) -> int:
        return self.start_step + self.n_steps


@dataclass
class PushSchedule:
    """The pushes of one env's episode, in order; random ones are drawn one ahead."""

    config: PushConfig
    dt: float
    queue: list[ScheduledPush] = field(default_factory=list)

    def reset(self, rng: np.random.Generator) -> None:
        self.queue = [self._scheduled(p.draw_start(rng), p.duration_s, p.dv, p.dir_deg) for p in self.config.pushes]
        if self.config.random:
            self._draw_random(rng, after_s=0.0)
        self.queue.sort(key=lambda p: p.start_step)

    def _scheduled(self, start_s: float, duration_s: float, dv: float, dir_deg: float) -> ScheduledPush:
        return ScheduledPush(round(start_s / self.dt), max(1, round(duration_s / self.dt)), dv, dir_deg)

    def _draw_random(self, rng: np.random.Generator, after_s: float) -> None:
        c = self.config
        start = after_s + rng.uniform(*c.interval_s)
        self.queue.append(self._scheduled(start, c.duration_s, rng.uniform(*c.dv_range), rng.uniform(0.0, 360.0)))

    def current(self, step: int) -> ScheduledPush | None:
        """The first push not yet over at physics step `step`."""
        while self.queue and self.queue[0].end_step <= step:
            self.queue.pop(0)
        return self.queue[0] if self.queue else None

    def advance(self, step: int, rng: np.random.Generator) -> None:
        """Drop finished pushes; keep one random push pending."""
        if self.current(step) is None and self.config.random:
            self._draw_random(rng, after_s=step * self.dt)


@dataclass
class CommandState:
    """The command of one env over an episode: current value, target, and its ramp."""

    config: CommandConfig
    ranges: np.ndarray  # (3, 2)
    value: np.ndarray = field(default_factory=lambda: np.zeros(3))
    start: np.ndarray = field(default_factory=lambda: np.zeros(3))
    target: np.ndarray = field(default_factory=lambda: np.zeros(3))
    t_change: float = 0.0
    t_next_sample: float = math.inf

    def reset(self, rng: np.random.Generator) -> None:
        self.start = np.zeros(3)
        jitter = self.config.start_jitter_s
        self._new_target(rng.uniform(0.0, jitter) if jitter > 0 else 0.0, rng)
        late = self.config.ramp_s > 0 or self.t_change > 0
        self.value = self.start.copy() if late else self.target.copy()
        if self.config.heading_hold:
            self.value[2] = 0.0

    def _new_target(self, t: float, rng: np.random.Generator) -> None:
        c = self.config
        if c.sample:
            self.target = rng.uniform(self.ranges[:, 0], self.ranges[:, 1])
            self.t_next_sample = t + c.resample_s
        else:
            self.target = np.array([c.vx, c.vy, c.yaw], dtype=np.float64)
        self.t_change = t

    def update(self, t: float, base_rot: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The command at time t (s), given the base orientation (for heading hold)."""
        c = self.config
        if t >= self.t_next_sample:
            self.start = self.value.copy()
            self._new_target(t, rng)
        if t < self.t_change:  # a delayed start: still at the previous value
            self.value = self.start
        elif c.ramp_s > 0 and t - self.t_change < c.ramp_s:
            self.value = self.start + ((t - self.t_change) / c.ramp_s) * (self.target - self.start)
        else:
            self.value = self.target  # shared, never written to: heading hold below copies first
        if c.heading_hold:  # steer back to the initial heading (yaw 0)
            yaw = math.atan2(base_rot[1, 0], base_rot[0, 0])
            self.value = self.value.copy()
            self.value[2] = min(1.0, max(-1.0, -c.heading_gain * yaw))
        return self.value
