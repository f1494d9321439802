"""A gait clock for RL: a periodic contact schedule the policy sees as a phase and is rewarded for
following (periodic reward composition, Siekmann et al. 2021; the gait phase of walk-these-ways).

It makes stepping the easy thing to learn: without it, PPO on a few thousand steps per second first
finds standing still, and stepping only emerges after many more samples. The schedule uses the gait
conventions of the model-based controllers (controllers/gait.py): leg i's stance starts at phase
offsets[i] and lasts `duty` of the cycle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GaitClock:
    period: float  # s
    offsets: tuple[float, ...]  # phase at which each leg's stance starts, in the robot's leg order
    duty: float  # stance fraction of the cycle

    def __post_init__(self) -> None:
        if not (math.isfinite(self.period) and self.period > 0):
            raise ValueError(f"gait clock period must be positive, got {self.period!r}")
        if not 0 < self.duty <= 1:
            raise ValueError(f"gait clock duty must be in (0, 1], got {self.duty!r}")
        if not self.offsets or not all(0 <= o < 1 for o in self.offsets):
            raise ValueError(f"gait clock offsets must be phases in [0, 1), got {self.offsets!r}")

    def phase(self, t: np.ndarray) -> np.ndarray:
        """Cycle phase in [0, 1) at times t (s since the episode started)."""
        return np.mod(np.asarray(t, dtype=np.float64) / self.period, 1.0)

    def features(self, t: np.ndarray) -> np.ndarray:
        """(N, 2) sin and cos of the phase: what the actor observes."""
        angle = 2.0 * np.pi * self.phase(t)
        return np.stack([np.sin(angle), np.cos(angle)], axis=-1)

    def leg_phase(self, t: np.ndarray) -> np.ndarray:
        """(N, n_legs) phase of each leg's own cycle in [0, 1): stance on [0, duty), then swing."""
        return np.mod(self.phase(t)[..., None] - np.asarray(self.offsets), 1.0)

    def desired_contact(self, t: np.ndarray) -> np.ndarray:
        """(N, n_legs) bool: which feet the schedule has on the ground at times t."""
        return self.leg_phase(t) < self.duty

    def swing_height(self, t: np.ndarray, apex: float) -> np.ndarray:
        """(N, n_legs) reference foot height: apex * sin(pi * swing progress) in swing, 0 in stance
        (a phase-tied swing trajectory, as MuJoCo Playground's feet-phase reward tracks one)."""
        if self.duty >= 1:
            return np.zeros(np.shape(self.leg_phase(t)))
        progress = (self.leg_phase(t) - self.duty) / (1.0 - self.duty)
        return apex * np.sin(np.pi * np.clip(progress, 0.0, 1.0))  # stance: progress < 0, clipped to 0
