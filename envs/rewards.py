"""The RL reward: legged_gym's velocity tracking plus the usual penalties, every weight a field.

The total is sum(weight * term) * control_dt, clipped at 0 from below when `only_positive` (as
legged_gym does, so early falls are not preferred to walking).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# Terms that are a row-wise sum of squares, in the order reward_terms() stacks them.
SQUARED_TERMS = ("tracking_lin_vel", "tracking_ang_vel", "lin_vel_z", "ang_vel_xy", "orientation", "torques",
                 "dof_acc", "action_rate")
OTHER_TERMS = ("feet_air_time", "collision", "termination", "gait_contact", "feet_clearance", "base_height",
               "feet_swing_height", "feet_stumble")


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
    gait_contact: float = 0.0  # fraction of feet whose contact matches the env's gait clock (needs one)
    feet_clearance: float = 0.0  # mean over the clock's swing feet of min(height / clearance_target, 1)
    clearance_target: float = 0.08  # m, foot site above the terrain under the base
    base_height: float = 0.0  # (base height over the terrain - the robot's nominal height)^2, m^2
    # sum over the clock's swing feet of (height - reference)^2 (m^2), the reference rising to
    # clearance_target mid-swing (GaitClock.swing_height); a negative weight. Quadratic, so a foot that
    # skims the ground is pulled up however far below the reference it is. An exp kernel of width 5 cm
    # is flat there (0.02 at a 10 cm error): with it (and feet_stumble) the front feet still skimmed at 2 cm
    # and it climbed 4 cm stairs but not 5 cm; with the squared error it climbed 5 cm (measured)
    feet_swing_height: float = 0.0
    feet_stumble: float = 0.0  # feet touching a near-vertical face (a riser), as legged_gym's feet_stumble
    tracking_sigma: float = 0.25
    air_time_target: float = 0.5
    only_positive: bool = True

    def weights(self) -> np.ndarray:
        """Weights in SQUARED_TERMS + OTHER_TERMS order."""
        return np.array([getattr(self, name) for name in SQUARED_TERMS + OTHER_TERMS], dtype=np.float64)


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
    foot_contact: np.ndarray | None = None,
    desired_contact: np.ndarray | None = None,
    foot_clearance: np.ndarray | None = None,
    base_height_error: np.ndarray | None = None,
    swing_reference: np.ndarray | None = None,
    foot_stumble: np.ndarray | None = None,
) -> np.ndarray:
    """(N, n_terms) unweighted terms, columns in SQUARED_TERMS + OTHER_TERMS order.

    The squared terms come from one stacked array and one segmented reduction: on small batches
    numpy's per-call overhead, not arithmetic, is the cost.
    """
    parts = [
        command[:, :2] - lin_vel_heading[:, :2],
        (command[:, 2] - yaw_rate)[:, None],
        lin_vel_heading[:, 2:3],
        ang_vel_body[:, :2],
        gravity_body[:, :2],
        tau_rel,
        (dq - dq_prev) / dt,
        action - action_prev,
    ]
    x = np.concatenate(parts, axis=1)
    nj = tau_rel.shape[1]
    offsets = [0, 2, 3, 4, 6, 8, 8 + nj, 8 + 2 * nj]  # where each part starts in x
    n = x.shape[0]
    terms = np.empty((n, len(SQUARED_TERMS) + len(OTHER_TERMS)))
    sq = terms[:, : len(SQUARED_TERMS)]
    np.add.reduceat(x * x, offsets, axis=1, out=sq)
    sq[:, :2] = np.exp(sq[:, :2] * (-1.0 / cfg.tracking_sigma))
    moving = np.add.reduce(command[:, :2] * command[:, :2], axis=1) > 0.01  # |command| > 0.1 m/s
    k = len(SQUARED_TERMS)
    terms[:, k] = np.add.reduce((air_time_at_touchdown - cfg.air_time_target) * touchdown, axis=1) * moving
    terms[:, k + 1] = n_collisions
    terms[:, k + 2] = fell
    if desired_contact is None:
        terms[:, k + 3 : k + 5] = 0.0
    else:
        terms[:, k + 3] = np.mean(foot_contact == desired_contact, axis=1)
        swing = ~desired_contact
        lifted = np.minimum(np.maximum(foot_clearance, 0.0) / cfg.clearance_target, 1.0)
        terms[:, k + 4] = np.sum(lifted * swing, axis=1) / np.maximum(np.sum(swing, axis=1), 1)
    terms[:, k + 5] = 0.0 if base_height_error is None else base_height_error * base_height_error
    if desired_contact is None or swing_reference is None:
        terms[:, k + 6] = 0.0
    else:
        terms[:, k + 6] = np.sum(np.square(foot_clearance - swing_reference) * ~desired_contact, axis=1)
    terms[:, k + 7] = 0.0 if foot_stumble is None else np.sum(foot_stumble, axis=1)
    return terms


def total_reward(cfg: RewardConfig, weights: np.ndarray, terms: np.ndarray, dt: float) -> np.ndarray:
    """dt * weighted sum of the terms, clipped at 0 from below when only_positive."""
    r = terms @ (weights * dt)
    return np.maximum(r, 0.0) if cfg.only_positive else r


def term_dict(terms: np.ndarray) -> dict[str, np.ndarray]:
    """The terms by name (for logging)."""
    return {name: terms[:, k] for k, name in enumerate(SQUARED_TERMS + OTHER_TERMS)}
