"""Actor and privileged (critic) observations, computed with numpy over the whole batch."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from locobench.envs.gait_clock import GaitClock
from locobench.envs.types import Command, RobotState


@dataclass(frozen=True)
class ObservationConfig:
    """Scales follow legged_gym; the height scan is a grid in the heading frame around the base."""

    lin_vel_scale: float = 2.0
    ang_vel_scale: float = 0.25
    dof_vel_scale: float = 0.05
    scan_x: tuple[float, ...] = (-0.6, -0.4, -0.2, 0.0, 0.2, 0.4, 0.6)
    scan_y: tuple[float, ...] = (-0.3, -0.15, 0.0, 0.15, 0.3)
    clip: float = 100.0  # every observation is clipped to +-clip (legged_gym's clip_observations)

    @property
    def n_scan(self) -> int:
        return len(self.scan_x) * len(self.scan_y)

    def scan_points(self) -> np.ndarray:
        """(n_scan, 2) grid points in the heading frame."""
        gx, gy = np.meshgrid(self.scan_x, self.scan_y, indexing="ij")
        return np.stack([gx.ravel(), gy.ravel()], axis=1)


def actor_size(n_joints: int, n_last: int, clock: bool = False) -> int:
    """projected gravity 3, ang vel 3, q 12, dq 12, last action, command 3 (and gait clock sin, cos 2)."""
    return 3 + 3 + 2 * n_joints + n_last + 3 + 2 * clock


def privileged_size(n_feet: int, cfg: ObservationConfig) -> int:
    """base lin vel 3, foot contacts, friction 1, push force 3, payload and motor strength 2, height scan."""
    return 3 + n_feet + 1 + 3 + 2 + cfg.n_scan


def actor_scales(cfg: ObservationConfig, n_joints: int, n_last: int, clock: bool = False) -> np.ndarray:
    """Per-entry scale of the actor observation, in actor_obs() order."""
    return np.concatenate([
        np.ones(3), np.full(3, cfg.ang_vel_scale), np.ones(n_joints), np.full(n_joints, cfg.dof_vel_scale),
        np.ones(n_last), [cfg.lin_vel_scale, cfg.lin_vel_scale, cfg.ang_vel_scale], np.ones(2 * clock),
    ])


def actor_obs(
    cfg: ObservationConfig,
    scales: np.ndarray,
    gravity_body: np.ndarray,
    ang_vel_body: np.ndarray,
    q_rel: np.ndarray,
    dq: np.ndarray,
    last: np.ndarray,
    command: np.ndarray,
    clock: np.ndarray | None = None,
) -> np.ndarray:
    """Proprioceptive observation (N, actor_size): projected gravity, base angular velocity,
    joint positions relative to home, joint velocities, last action, command, and the gait clock's
    (sin, cos) when there is one; scaled and clipped.
    One concatenate and a few whole-array ufuncs: on small batches numpy's per-call cost dominates."""
    parts = [gravity_body, ang_vel_body, q_rel, dq, last, command] + ([] if clock is None else [clock])
    obs = np.concatenate(parts, axis=1)
    obs *= scales
    np.minimum(obs, cfg.clip, out=obs)
    np.maximum(obs, -cfg.clip, out=obs)
    return obs.astype(np.float32)


def privileged_obs(
    cfg: ObservationConfig,
    lin_vel_body: np.ndarray,
    foot_contact: np.ndarray,
    friction: np.ndarray,
    push_force_rel: np.ndarray,
    randomisation: np.ndarray,
    height_scan: np.ndarray,
) -> np.ndarray:
    """What a critic may see and the actor may not (the real robot has no sensor for it).
    randomisation: (N, 2) added torso mass relative to the robot's, and motor strength."""
    obs = np.concatenate(
        [lin_vel_body * cfg.lin_vel_scale, foot_contact, friction[:, None], push_force_rel, randomisation,
         height_scan], axis=1,
    ).astype(np.float32)
    return np.clip(obs, -cfg.clip, cfg.clip, out=obs)


def actor_obs_from_state(cfg: ObservationConfig, q_home: np.ndarray, state: RobotState, last_action: np.ndarray,
                         command: Command, clock: GaitClock | None = None) -> np.ndarray:
    """The actor observation of one robot from its RobotState: what a policy deployed as a controller
    (which sees RobotState and Command, not the env's observation) feeds its network. Same numbers
    as the position-mode env's observation (the clock's phase is read off state.time)."""
    n = len(q_home)
    row = lambda v: np.asarray(v, dtype=np.float64)[None]  # noqa: E731
    scales = actor_scales(cfg, n, len(last_action), clock is not None)
    return actor_obs(cfg, scales, row(-state.base_rot[2, :]), row(state.base_ang_vel_body), row(state.q - q_home),
                     row(state.dq), row(last_action), row(command.as_array()),
                     None if clock is None else clock.features(np.array([state.time])))[0]
