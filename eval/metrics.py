"""Episode metrics: what a results.jsonl line reports about the motion (not the controller), and
what "tracking the command" means in a scenario's success."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

SETTLE_S = 1.0  # the raw tracking RMSEs (vel_rmse, yaw_rate_rmse) are measured after the first second
MIN_COMMANDED = 0.05  # m (or rad): below it nothing was commanded, and progress is not scored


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

    def _arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(times, dt per sample, commands, velocities); dt is the time since the previous sample."""
        t = np.asarray(self.t)
        dt = np.diff(t, prepend=t[0] - (t[1] - t[0] if len(t) > 1 else 0.0))
        return t, dt, np.asarray(self.cmd).reshape(-1, 3), np.asarray(self.vel).reshape(-1, 3)

    def tracking_rmse(self) -> tuple[float | None, float | None]:
        """(velocity RMSE over forward + lateral, yaw-rate RMSE), after SETTLE_S: the raw errors,
        the sway within each step included."""
        if not self.t:
            return None, None
        t, _, cmd, vel = self._arrays()
        keep = t > SETTLE_S
        if not keep.any():
            return None, None
        err = (vel - cmd)[keep]
        return float(np.sqrt(np.mean(err[:, 0] ** 2 + err[:, 1] ** 2))), float(np.sqrt(np.mean(err[:, 2] ** 2)))

    def achieved(self, after_s: float) -> tuple[float | None, float | None, float | None]:
        """Mean heading-frame (vx, vy, yaw rate) after `after_s` (None: no sample after it)."""
        t, dt, _, vel = self._arrays() if self.t else (np.zeros(0),) * 4
        keep = t > after_s
        if not keep.any():
            return None, None, None
        w = dt[keep] / dt[keep].sum()
        return tuple(float(x) for x in w @ vel[keep])  # type: ignore[return-value]

    def progress(self, after_s: float = 0.0) -> tuple[float | None, float | None]:
        """(distance moved along the commanded direction / commanded distance, yaw turned in the
        commanded sense / commanded yaw angle), both counted after `after_s` (the end of the
        command's ramp); None where nothing (of that kind) was commanded."""
        if len(self.t) < 2:
            return None, None
        t, dt, cmd, vel = self._arrays()
        keep = t > after_s
        dt, cmd, vel = dt[keep], cmd[keep], vel[keep]
        speed = np.linalg.norm(cmd[:, :2], axis=1)
        along = np.divide((vel[:, :2] * cmd[:, :2]).sum(axis=1), speed, out=np.zeros_like(speed), where=speed > 0)
        commanded = float((speed * dt).sum())
        linear = float((along * dt).sum()) / commanded if commanded > MIN_COMMANDED else None
        turn = float((np.abs(cmd[:, 2]) * dt).sum())
        yaw = float((np.sign(cmd[:, 2]) * vel[:, 2] * dt).sum()) / turn if turn > MIN_COMMANDED else None
        return linear, yaw

    def cycle_means(self, cycle_s: float) -> tuple[np.ndarray, np.ndarray]:
        """(times, velocity error averaged over the gait cycle that ends at each time): the error of
        the walk, without the sway within a step that every legged gait has (a DCM biped's lateral
        velocity swings by ~0.1 m/s every step). Only times a whole cycle into the episode."""
        t, _, cmd, vel = self._arrays()
        err = vel - cmd
        n = max(1, round(cycle_s / float(np.median(np.diff(t))))) if len(t) > 1 else 1
        csum = np.cumsum(np.vstack([np.zeros((1, 3)), err]), axis=0)
        idx = np.arange(len(t))
        lo = np.maximum(0, idx + 1 - n)
        mean = (csum[idx + 1] - csum[lo]) / (idx + 1 - lo)[:, None]
        whole = idx + 1 >= n
        return t[whole], mean[whole]

    def cycle_rmse(self, cycle_s: float, after_s: float = SETTLE_S) -> tuple[float | None, float | None]:
        """(velocity, yaw-rate) RMS of the cycle-averaged errors of cycles that start after `after_s`."""
        if len(self.t) < 2:
            return None, None
        t, mean = self.cycle_means(cycle_s)
        mean = mean[t >= after_s + cycle_s - 1e-9]
        if not len(mean):
            return None, None
        return float(np.sqrt(np.mean(mean[:, 0] ** 2 + mean[:, 1] ** 2))), float(np.sqrt(np.mean(mean[:, 2] ** 2)))

    def recovery_time(self, after_s: float, cycle_s: float, bound: float) -> float | None:
        """Seconds from `after_s` (a push's end) until the cycle-averaged velocity error is within
        `bound` and stays within it to the end; None if it is not within it at the end."""
        if len(self.t) < 2:
            return None
        t, mean = self.cycle_means(cycle_s)
        keep = t >= after_s
        t, err = t[keep], np.linalg.norm(mean[keep, :2], axis=1)
        if not len(t) or err[-1] > bound:
            return None
        out = np.flatnonzero(err > bound)
        return 0.0 if not len(out) else float(t[out[-1] + 1] - after_s)

    def peak_command(self) -> np.ndarray:
        """(|v| forward + lateral, |yaw rate|): the largest command of the episode."""
        cmd = np.asarray(self.cmd) if self.cmd else np.zeros((1, 3))
        return np.array([np.linalg.norm(cmd[:, :2], axis=1).max(), np.abs(cmd[:, 2]).max()])


@dataclass(frozen=True)
class TrackingRule:
    """What "tracking the command" means (README "Success"). Walking: at least `min_progress` of
    the commanded distance (and yaw angle) covered after the command's ramp, and the RMS of the
    velocity error averaged over each gait cycle (EpisodeTrace.cycle_means) at most
    max(rmse_floor, rmse_fraction |v|) (yaw rate: max(yaw_rmse_floor, rmse_fraction |yaw|)). After
    a push: the same cycle-averaged RMS over the last `resume_cycles` gait cycles within that bound.

    A controller walking at 72 % of its command covers 72 % of the distance and fails; the DCM
    biped's sway at 0.3 m/s averages out over its cycle and passes."""

    min_progress: float = 0.9
    rmse_floor: float = 0.1  # m/s
    rmse_fraction: float = 0.3
    yaw_rmse_floor: float = 0.2  # rad/s
    resume_cycles: int = 2

    def velocity_bound(self, speed: float) -> float:
        return max(self.rmse_floor, self.rmse_fraction * speed)

    def yaw_bound(self, yaw_rate: float) -> float:
        return max(self.yaw_rmse_floor, self.rmse_fraction * yaw_rate)

    def walking_failure(self, trace: EpisodeTrace, cycle_s: float, ramp_end_s: float) -> str | None:
        """Why a walking episode did not track its command, or None if it did."""
        speed, yaw_rate = trace.peak_command()
        linear, yaw = trace.progress(ramp_end_s)
        vel_rmse, yaw_rmse = trace.cycle_rmse(cycle_s, ramp_end_s)
        commanded = speed * cycle_s > MIN_COMMANDED or yaw_rate * cycle_s > MIN_COMMANDED
        if commanded and (vel_rmse is None or (linear is None and yaw is None)):
            return "too short to judge: no whole gait cycle after the command's ramp"
        if linear is not None and linear < self.min_progress:
            return f"progress {linear:.2f} of the commanded distance < {self.min_progress:g}"
        if yaw is not None and yaw < self.min_progress:
            return f"turned {yaw:.2f} of the commanded yaw < {self.min_progress:g}"
        if vel_rmse is not None and vel_rmse > self.velocity_bound(speed):
            return f"vel_rmse_cycle {vel_rmse:.3f} > {self.velocity_bound(speed):.3f} m/s"
        if yaw_rmse is not None and yaw_rmse > self.yaw_bound(yaw_rate):
            return f"yaw_rate_rmse_cycle {yaw_rmse:.3f} > {self.yaw_bound(yaw_rate):.3f} rad/s"
        return None

    def resume_error(self, trace: EpisodeTrace, cycle_s: float) -> float | None:
        """RMS of the cycle-averaged velocity error over the last `resume_cycles` cycles."""
        if len(trace.t) < 2:
            return None
        t, mean = trace.cycle_means(cycle_s)
        last = mean[t >= trace.t[-1] - (self.resume_cycles - 1) * cycle_s - 1e-9]  # windows inside the last cycles
        return float(np.sqrt(np.mean(last[:, 0] ** 2 + last[:, 1] ** 2))) if len(last) else None

    def resume_failure(self, trace: EpisodeTrace, cycle_s: float) -> str | None:
        """Why a pushed robot did not resume tracking by the end of the episode, or None."""
        error = self.resume_error(trace, cycle_s)
        bound = self.velocity_bound(float(trace.peak_command()[0]))
        if error is not None and error > bound:
            return (f"velocity error {error:.3f} > {bound:.3f} m/s (RMS of cycle means) over the last "
                    f"{self.resume_cycles} gait cycles")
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
