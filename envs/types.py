"""The env's action and state types: what every controller receives and returns.

They live in `envs/` because the env defines its own interface; controllers import them from here
(imports run eval -> training -> controllers -> envs, never back).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

JOINT_COMMAND_FIELDS = ("q_des", "dq_des", "kp", "kd", "tau_ff")


@dataclass
class JointCommand:
    """The command a real motor driver takes, one entry per joint.

    The env applies tau = clip(kp * (q_des - q) + kd * (dq_des - dq) + tau_ff, -tau_max, tau_max)
    at every physics step until the next command.
    """

    q_des: np.ndarray
    dq_des: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    tau_ff: np.ndarray

    @classmethod
    def from_flat(cls, action: np.ndarray, n_joints: int) -> JointCommand:
        """Split a flat motor-mode action (5 * n_joints, field-major) into a JointCommand."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (5 * n_joints,):
            raise ValueError(f"motor-mode action must have shape ({5 * n_joints},), got {a.shape}")
        return cls(*a.reshape(5, n_joints))

    def flat(self) -> np.ndarray:
        """The flat motor-mode action: q_des, dq_des, kp, kd, tau_ff concatenated."""
        return np.concatenate([self.q_des, self.dq_des, self.kp, self.kd, self.tau_ff])


@dataclass(frozen=True)
class Command:
    """Target base velocity in the heading frame: forward (m/s), left (m/s), yaw rate (rad/s)."""

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0

    def as_array(self) -> np.ndarray:
        return np.array([self.vx, self.vy, self.yaw_rate])


@dataclass
class RobotState:
    """What a model-based controller reads: the true simulator state unless an estimator is named.

    Frames: "world" is the inertial frame (z up); "body" is the base (torso) frame. Feet are in the
    order of `RobotSpec.foot_names`. Forces are ground-on-robot, in world coordinates.
    """

    time: float
    base_pos: np.ndarray  # (3,) world
    base_quat: np.ndarray  # (4,) w, x, y, z
    base_rot: np.ndarray  # (3, 3) body -> world
    base_lin_vel_world: np.ndarray  # (3,)
    base_lin_vel_body: np.ndarray  # (3,)
    base_ang_vel_body: np.ndarray  # (3,)
    q: np.ndarray  # (n_joints,)
    dq: np.ndarray  # (n_joints,)
    foot_pos: np.ndarray  # (n_feet, 3) world, at the foot sites
    foot_vel: np.ndarray  # (n_feet, 3) world
    foot_rot: np.ndarray  # (n_feet, 3, 3) foot site frame -> world (soles of flat feet)
    foot_contact: np.ndarray  # (n_feet,) bool
    foot_force: np.ndarray  # (n_feet, 3) world, summed over the foot's contacts
    foot_terrain_height: np.ndarray  # (n_feet,) known terrain height under each foot; NaN when blind
    source: str = "true"  # "true" (simulator) or "estimated"
    # height query of the known terrain (x, y -> z, broadcast; a hidden step is not in it), for
    # controllers allowed to see terrain; None where no map is available
    terrain_height: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None
    terrain_info: str = "map"  # "map": terrain_height is the known map; "blind": no terrain is given

    @property
    def base_ang_vel_world(self) -> np.ndarray:
        return self.base_rot @ self.base_ang_vel_body

    @property
    def yaw(self) -> float:
        return float(np.arctan2(self.base_rot[1, 0], self.base_rot[0, 0]))
