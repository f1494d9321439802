"""Episode metrics: what a results.jsonl line reports about the motion (not the controller)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

SETTLE_S = 1.0  # tracking errors are measured after the first second


@dataclass
class EpisodeTrace:
    """Per control step: time, commanded and measured heading-frame velocity and yaw rate."""

    t: list[float] = field(default_factory=list)
    cmd: list[np.ndarray] = field(default_factory=list)
    vel: list[np.ndarray] = field(default_factory=list)  # (vx, vy, yaw_rate) heading frame

    def add(self, t: float, command: np.ndarray, v_heading_xy: np.ndarray, yaw_rate: float) -> None:
        self.t.append(t)
        self.cmd.append(np.asarray(command, dtype=np.float64))
        self.vel.append(np.array([v_heading_xy[0], v_heading_xy[1], yaw_rate]))

    def tracking_rmse(self) -> tuple[float | None, float | None]:
        """(velocity RMSE over forward + lateral, yaw-rate RMSE), after SETTLE_S."""
        if not self.t:
            return None, None
        t = np.asarray(self.t)
        keep = t > SETTLE_S
        if not keep.any():
            return None, None
        err = (np.asarray(self.vel) - np.asarray(self.cmd))[keep]
        vel = float(np.sqrt(np.mean(err[:, 0] ** 2 + err[:, 1] ** 2)))
        yaw = float(np.sqrt(np.mean(err[:, 2] ** 2)))
        return vel, yaw


def heading_velocity(base_rot: np.ndarray, v_world: np.ndarray) -> np.ndarray:
    """World velocity expressed in the heading (yaw-only) frame."""
    yaw = math.atan2(base_rot[1, 0], base_rot[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * v_world[0] + s * v_world[1], -s * v_world[0] + c * v_world[1], v_world[2]])


def cost_of_transport(energy_j: float, mass: float, gravity: float, distance_m: float) -> float | None:
    """Mechanical cost of transport sum|tau . dq| dt / (m g d); None when the robot barely moved."""
    if distance_m < 0.1:
        return None
    return energy_j / (mass * gravity * distance_m)
