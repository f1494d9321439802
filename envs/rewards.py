"""The RL reward: legged_gym's velocity tracking plus the usual penalties, every weight a field.

The total is sum(weight * term) * control_dt, clipped at 0 from below when `only_positive` (as
legged_gym does, so early falls are not preferred to walking).
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np


@dataclass(frozen=True)
class RewardConfig:
    tracking_lin_vel: float = 1.0  # exp(-|v_xy - v_cmd|^2 / sigma), heading frame
    tracking_ang_vel: float = 0.5  # exp(-(w_z - w_cmd)^2 / sigma)
    lin_vel_z: float = -2.0  # v_z^2
    ang_vel_xy: float = -0.05  # |w_xy|^2 (body)
    orientation: float = 0.0  # |projected gravity_xy|^2
    torques: float = -0.01  # sum (tau / tau_max)^2: robot-independent scale
    dof_acc: float = -2.5e-7  # sum ((dq - dq_prev) / dt)^2
    action_rate: float = -0.01  # sum (a - a_prev)^2
    feet_air_time: float = 1.0  # sum (air_time - target) at touch-down, when commanded to move
    collision: float = -1.0  # contacts of non-foot bodies with the terrain
    termination: float = 0.0  # on a fall
    tracking_sigma: float = 0.25
    air_time_target: float = 0.5
    only_positive: bool = True

    def weights(self) -> dict[str, float]:
        skip = {"tracking_sigma", "air_time_target", "only_positive"}
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name not in skip}


def reward_terms(
    cfg: RewardConfig,
    *,
    lin_vel_heading: np.ndarray,
    ang_vel_body: np.ndarray,
    yaw_rate: np.ndarray,
    gravity_body: np.ndarray,
    command: np.ndarray,
    tau_rel: np.ndarray,
    dq: np.ndarray,
    dq_prev: np.ndarray,
    action: np.ndarray,
    action_prev: np.ndarray,
    air_time_at_touchdown: np.ndarray,
    touchdown: np.ndarray,
    n_collisions: np.ndarray,
    fell: np.ndarray,
    dt: float,
) -> dict[str, np.ndarray]:
    """Each term (unweighted), (N,) arrays; terms with weight 0 are skipped."""
    w = cfg.weights()
    t: dict[str, np.ndarray] = {}
    if w["tracking_lin_vel"]:
        err = np.sum((command[:, :2] - lin_vel_heading[:, :2]) ** 2, axis=1)
        t["tracking_lin_vel"] = np.exp(-err / cfg.tracking_sigma)
    if w["tracking_ang_vel"]:
        t["tracking_ang_vel"] = np.exp(-((command[:, 2] - yaw_rate) ** 2) / cfg.tracking_sigma)
    if w["lin_vel_z"]:
        t["lin_vel_z"] = lin_vel_heading[:, 2] ** 2
    if w["ang_vel_xy"]:
        t["ang_vel_xy"] = np.sum(ang_vel_body[:, :2] ** 2, axis=1)
    if w["orientation"]:
        t["orientation"] = np.sum(gravity_body[:, :2] ** 2, axis=1)
    if w["torques"]:
        t["torques"] = np.sum(tau_rel**2, axis=1)
    if w["dof_acc"]:
        t["dof_acc"] = np.sum(((dq - dq_prev) / dt) ** 2, axis=1)
    if w["action_rate"]:
        t["action_rate"] = np.sum((action - action_prev) ** 2, axis=1)
    if w["feet_air_time"]:
        moving = np.linalg.norm(command[:, :2], axis=1) > 0.1
        t["feet_air_time"] = np.sum((air_time_at_touchdown - cfg.air_time_target) * touchdown, axis=1) * moving
    if w["collision"]:
        t["collision"] = n_collisions.astype(np.float64)
    if w["termination"]:
        t["termination"] = fell.astype(np.float64)
    return t


def total_reward(cfg: RewardConfig, terms: dict[str, np.ndarray], dt: float, n: int) -> np.ndarray:
    w = cfg.weights()
    r = np.zeros(n)
    for name, value in terms.items():
        r += w[name] * value
    r *= dt
    return np.maximum(r, 0.0) if cfg.only_positive else r
