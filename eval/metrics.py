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


    def _arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(dt per sample, commands, velocities); dt is the time since the previous sample."""
        t = np.asarray(self.t)
        dt = np.diff(t, prepend=t[0] - (t[1] - t[0] if len(t) > 1 else 0.0))
        return dt, np.asarray(self.cmd), np.asarray(self.vel)

    def progress(self) -> tuple[float | None, float | None]:
        """(distance moved along the commanded direction / commanded distance, yaw turned in the
        commanded sense / commanded yaw angle); None where nothing (of that kind) was commanded."""
        if len(self.t) < 2:
            return None, None
        dt, cmd, vel = self._arrays()
        speed = np.linalg.norm(cmd[:, :2], axis=1)
        along = np.divide((vel[:, :2] * cmd[:, :2]).sum(axis=1), speed, out=np.zeros_like(speed), where=speed > 0)
        commanded = float((speed * dt).sum())
        linear = float((along * dt).sum()) / commanded if commanded > MIN_COMMANDED else None
        turn = float((np.abs(cmd[:, 2]) * dt).sum())
        yaw = float((np.sign(cmd[:, 2]) * vel[:, 2] * dt).sum()) / turn if turn > MIN_COMMANDED else None
        return linear, yaw

    def cycle_rmse(self, cycle_s: float) -> tuple[float | None, float | None]:
        """(velocity, yaw-rate) RMSE, after SETTLE_S + one cycle, of the errors averaged over each
        trailing gait cycle: how well the walk follows the command, without the sway within a step
        that every legged gait has (a DCM biped's lateral velocity swings by ~0.1 m/s every step)."""
        if len(self.t) < 2:
            return None, None
        t = np.asarray(self.t)
        err = np.asarray(self.vel) - np.asarray(self.cmd)
        n = max(1, round(cycle_s / float(np.median(np.diff(t)))))
        csum = np.cumsum(np.vstack([np.zeros((1, 3)), err]), axis=0)
        idx = np.arange(len(t))
        lo = np.maximum(0, idx + 1 - n)
        mean = ((csum[idx + 1] - csum[lo]) / (idx + 1 - lo)[:, None])[t > SETTLE_S + cycle_s]
        if not len(mean):
            return None, None
        return float(np.sqrt(np.mean(mean[:, 0] ** 2 + mean[:, 1] ** 2))), float(np.sqrt(np.mean(mean[:, 2] ** 2)))

    def mean_error_at_end(self, window_s: float) -> float | None:
        """|mean heading-frame velocity error| (forward + lateral) over the last window_s seconds."""
        if not self.t:
            return None
        t = np.asarray(self.t)
        keep = t >= t[-1] - window_s
        err = (np.asarray(self.vel) - np.asarray(self.cmd))[keep, :2].mean(axis=0)
        return float(np.linalg.norm(err))

    def peak_command(self) -> np.ndarray:
        """(|v| forward + lateral, |yaw rate|): the largest command of the episode."""
        cmd = np.asarray(self.cmd) if self.cmd else np.zeros((1, 3))
        return np.array([np.linalg.norm(cmd[:, :2], axis=1).max(), np.abs(cmd[:, 2]).max()])


MIN_COMMANDED = 0.05  # m (or rad): below it nothing was commanded, and progress is not scored


@dataclass(frozen=True)
class TrackingRule:
    """What "tracking" means in a scenario's success (README "Scenarios"): the robot covers at least
    `min_progress` of the commanded distance (and yaw angle); the RMSE of its velocity error,
    averaged over each gait cycle (EpisodeTrace.cycle_rmse), is at most max(rmse_floor,
    rmse_fraction |v|), and that of its yaw rate at most max(yaw_rmse_floor, rmse_fraction |yaw|);
    after a push, its mean velocity error over the last `resume_window_s` is within the first bound."""

    min_progress: float = 0.7
    rmse_floor: float = 0.1  # m/s
    rmse_fraction: float = 0.3
    yaw_rmse_floor: float = 0.2  # rad/s
    resume_window_s: float = 1.0

    def velocity_bound(self, speed: float) -> float:
        return max(self.rmse_floor, self.rmse_fraction * speed)

    def yaw_bound(self, yaw_rate: float) -> float:
        return max(self.yaw_rmse_floor, self.rmse_fraction * yaw_rate)

    def walking_failure(self, trace: EpisodeTrace, cycle_s: float) -> str | None:
        """Why a walking episode did not track its command, or None if it did."""
        speed, yaw_rate = trace.peak_command()
        linear, yaw = trace.progress()
        vel_rmse, yaw_rmse = trace.cycle_rmse(cycle_s)
        if linear is not None and linear < self.min_progress:
            return f"progress {linear:.2f} of the commanded distance < {self.min_progress:g}"
        if yaw is not None and yaw < self.min_progress:
            return f"turned {yaw:.2f} of the commanded yaw < {self.min_progress:g}"
        if vel_rmse is not None and vel_rmse > self.velocity_bound(speed):
            return f"vel_rmse_cycle {vel_rmse:.3f} > {self.velocity_bound(speed):.3f} m/s"
        if yaw_rmse is not None and yaw_rmse > self.yaw_bound(yaw_rate):
            return f"yaw_rate_rmse_cycle {yaw_rmse:.3f} > {self.yaw_bound(yaw_rate):.3f} rad/s"
        return None

    def resume_failure(self, trace: EpisodeTrace) -> str | None:
        """Why a pushed robot did not resume tracking by the end of the episode, or None."""
        error = trace.mean_error_at_end(self.resume_window_s)
        bound = self.velocity_bound(float(trace.peak_command()[0]))
        if error is not None and error > bound:
            return f"mean velocity error {error:.3f} > {bound:.3f} m/s over the last {self.resume_window_s:g} s"
        return None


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
