"""Gait scheduler: which feet are on the ground when, for every model-based controller.

A gait is a periodic contact pattern: each leg's stance starts at a phase offset (fraction of the
cycle) and lasts `duty` of it. The scheduler turns time into contact flags, the phase within stance
or swing, the time left in each, and the contact table over an MPC horizon. A gait switch waits for
the current cycle to end, so no foot is lifted or dropped mid-phase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass(frozen=True)
class Gait:
    """A periodic contact pattern. offsets[i]: phase at which leg i's stance starts; duty: stance fraction."""

    name: str
    period: float  # s
    offsets: tuple[float, ...]
    duty: float

    def __post_init__(self) -> None:
        if not (self.period > 0 and math.isfinite(self.period)):
            raise ValueError(f"gait {self.name!r}: period must be positive, got {self.period!r}")
        if not 0 < self.duty <= 1:
            raise ValueError(f"gait {self.name!r}: duty must be in (0, 1], got {self.duty!r}")

    @cached_property
    def offset_array(self) -> np.ndarray:
        """offsets as a read-only array, built once (the scheduler reads them every tick; the
        module's gaits are shared)."""
        out = np.array(self.offsets, dtype=np.float64)
        out.flags.writeable = False
        return out

    @property
    def stance_s(self) -> float:
        return self.duty * self.period

    @property
    def swing_s(self) -> float:
        return (1.0 - self.duty) * self.period


# Quadruped legs FL, FR, RL, RR (MIT Cheetah gaits, in fractions of the cycle); biped L, R.
QUADRUPED_GAITS = {
    "trot": Gait("trot", 0.5, (0.0, 0.5, 0.5, 0.0), 0.5),
    "pace": Gait("pace", 0.5, (0.5, 0.0, 0.5, 0.0), 0.5),
    "bound": Gait("bound", 0.4, (0.5, 0.5, 0.0, 0.0), 0.4),
    "pronk": Gait("pronk", 0.4, (0.0, 0.0, 0.0, 0.0), 0.4),
    "walk": Gait("walk", 1.0, (0.0, 0.5, 0.75, 0.25), 0.75),  # crawl: one foot in the air at a time
    "stand": Gait("stand", 0.5, (0.0, 0.0, 0.0, 0.0), 1.0),
}
BIPED_GAITS = {
    "walk": Gait("walk", 0.8, (0.0, 0.5), 0.6),  # 0.32 s single support, 0.08 s double support, twice a cycle
    "stand": Gait("stand", 0.8, (0.0, 0.0), 1.0),
}


# a robot's profile names its table (controllers/profiles.py)
GAIT_TABLES: dict[str, dict[str, Gait]] = {"quadruped": QUADRUPED_GAITS, "biped": BIPED_GAITS}
# where each leg of a table's offsets must be: (place, sign of the hip's x, sign of its y; 0: any),
# in the base frame (x forward, y left). A robot listing its legs in another order runs another gait
# (a trot listed FL, FR, RR, RL is a pace).
LEG_PLACES: dict[str, tuple[tuple[str, int, int], ...]] = {
    "quadruped": (("front-left", 1, 1), ("front-right", 1, -1), ("rear-left", -1, 1), ("rear-right", -1, -1)),
    "biped": (("left", 0, 1), ("right", 0, -1)),
}


def default_table(n_legs: int) -> str:
    """The gait table whose patterns have one offset per leg of such a robot (a robot with no
    profile of its own: its contact patterns must fit its legs)."""
    legs = {name: len(table["stand"].offsets) for name, table in GAIT_TABLES.items()}
    fits = [name for name, count in legs.items() if count == n_legs]
    if not fits:
        known = ", ".join(f"{name} ({count} legs)" for name, count in legs.items())
        raise ValueError(f"no gait table fits a robot with {n_legs} legs (tables: {known})")
    return fits[0]


def make_gait(name: str, table: str, period: float | None = None, duty: float | None = None) -> Gait:
    """A named gait of a gait table, optionally with another period or duty."""
    gaits = GAIT_TABLES[table]
    if name not in gaits:
        raise ValueError(f"unknown gait {name!r} for the {table!r} gait table; expected one of: {', '.join(gaits)}")
    gait = gaits[name]
    return Gait(gait.name, period or gait.period, gait.offsets, duty or gait.duty)


class GaitScheduler:
    """Contact timing of one gait (and switches between gaits) over time."""

    def __init__(self, gait: Gait, t0: float = 0.0):
        self.gait = gait
        self.cycle_start = t0
        self._pending: Gait | None = None

    def switch(self, gait: Gait) -> None:
        """Change gait at the end of the current cycle."""
        if len(gait.offsets) != len(self.gait.offsets):
            raise ValueError(f"gait {gait.name!r} has {len(gait.offsets)} legs, "
                             f"the current one {len(self.gait.offsets)}")
        self._pending = gait

    @staticmethod
    def _roll(gait: Gait, start: float, pending: Gait | None, t: float) -> tuple[Gait, float, Gait | None]:
        """The cycle in force at time t: whole cycles passed, a pending switch taken at the first end."""
        while t >= start + gait.period:
            start += gait.period
            if pending is not None:
                gait, pending = pending, None
        return gait, start, pending

    def advance(self, t: float) -> None:
        """Move the cycle bookkeeping to time t (every query does this itself)."""
        self.gait, self.cycle_start, self._pending = self._roll(self.gait, self.cycle_start, self._pending, t)

    def _leg_phase(self, gait: Gait, cycle_start: float, t: float) -> np.ndarray:
        """Phase since each leg's stance start, in [0, 1)."""
        return ((t - cycle_start) / gait.period - gait.offset_array) % 1.0

    def contact(self, t: float) -> np.ndarray:
        """(n_legs,) bool: planned stance at time t."""
        self.advance(t)
        return self._leg_phase(self.gait, self.cycle_start, t) < self.gait.duty

    def phases(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(stance flags, progress in [0, 1) through the current stance or swing) at time t."""
        self.advance(t)
        g = self.gait
        p = self._leg_phase(g, self.cycle_start, t)
        stance = p < g.duty
        progress = np.where(stance, p / g.duty, (p - g.duty) / max(1.0 - g.duty, 1e-9))
        return stance, progress

    def time_left(self, t: float, phases: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """(n_legs,) s until each leg's current stance or swing ends; `phases` is phases(t) if the
        caller has it already."""
        stance, progress = self.phases(t) if phases is None else phases
        g = self.gait
        return (1.0 - progress) * np.where(stance, g.stance_s, g.swing_s)

    def contact_table(self, t: float, dt: float, horizon: int) -> np.ndarray:
        """(horizon, n_legs) bool: planned stance at t, t + dt, ... (a pending switch is honoured)."""
        self.advance(t)
        rows = np.empty((horizon, len(self.gait.offsets)), dtype=bool)
        gait, start, pending = self.gait, self.cycle_start, self._pending
        for k in range(horizon):  # look ahead without changing the scheduler
            tk = t + k * dt
            gait, start, pending = self._roll(gait, start, pending, tk)
            rows[k] = self._leg_phase(gait, start, tk) < gait.duty
        return rows
