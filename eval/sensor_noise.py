"""Sensor noise on what a controller reads (the `noise` key of the mismatch family).

Gaussian, drawn fresh at every control step from the episode's own generator, so an episode stays
a pure function of its seed. NOISE_STD is one unit of `noise=`: roughly what a legged robot's
state estimator and encoders deliver (IMU-fused base velocity within ~0.1 m/s, gyro ~0.05 rad/s,
attitude ~1 deg, encoders ~0.005 rad, differentiated joint speeds ~0.2 rad/s, forward-kinematics
foot positions ~5 mm). Contact flags and the terrain map are left as they are.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from locobench.envs.types import RobotState

NOISE_STD = {
    "base_lin_vel": 0.1,  # m/s
    "base_ang_vel": 0.05,  # rad/s
    "attitude": 0.0175,  # rad, a small rotation of the base frame
    "q": 0.005,  # rad
    "dq": 0.2,  # rad/s
    "foot_pos": 0.005,  # m
}


def _small_rotation(axis_angle: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (Rodrigues)."""
    angle = float(np.linalg.norm(axis_angle))
    if angle < 1e-12:
        return np.eye(3)
    k = axis_angle / angle
    skew = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * skew + (1.0 - np.cos(angle)) * skew @ skew


def _quat_of(rot: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a rotation matrix."""
    import mujoco

    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.reshape(-1))
    return quat


class SensorNoise:
    """`noisy(state)`: the state with NOISE_STD * level of Gaussian noise on what sensors measure."""

    def __init__(self, level: float, seed: int):
        if not (np.isfinite(level) and level >= 0):
            raise ValueError(f"sensor noise level must be a finite number >= 0, got {level!r}")
        self.level = float(level)
        self.rng = np.random.default_rng([seed, 0x5E4501])  # its own stream: the env's draws stay as they are

    def noisy(self, state: RobotState) -> RobotState:
        if self.level == 0:
            return state
        std = {k: v * self.level for k, v in NOISE_STD.items()}
        normal = self.rng.standard_normal
        rot = state.base_rot @ _small_rotation(std["attitude"] * normal(3))
        v_world = state.base_lin_vel_world + std["base_lin_vel"] * normal(3)
        return dataclasses.replace(
            state,
            base_rot=rot,
            base_quat=_quat_of(rot),
            base_lin_vel_world=v_world,
            base_lin_vel_body=rot.T @ v_world,
            base_ang_vel_body=state.base_ang_vel_body + std["base_ang_vel"] * normal(3),
            q=state.q + std["q"] * normal(state.q.shape),
            dq=state.dq + std["dq"] * normal(state.dq.shape),
            foot_pos=state.foot_pos + std["foot_pos"] * normal(state.foot_pos.shape),
        )
