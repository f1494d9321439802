"""Leg control: ground forces and foot targets -> joint torques, with Jacobians from MuJoCo.

The controller keeps its own MjData of the robot (no terrain), sets it from the RobotState and asks
MuJoCo for foot Jacobians (`mj_jacSite`) and bias forces, so nothing here knows a link length.

- stance legs: tau = -J^T w + bias, where w is the ground-on-robot force (and moment, for flat feet);
- swing legs:  tau = J^T (Lambda a_des + Kp (p_des - p) + Kd (v_des - v)) + bias (gravity and
  Coriolis of the leg), Lambda the leg's inertia seen at the foot: on Go1-mass legs the PD alone
  lagged its trajectory by ~0.05 s and landed the foot at 1 m/s.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np
from locobench.controllers.options import check, check_each
from locobench.controllers.srb import rotation_error
from locobench.envs.robots import RobotSpec
from locobench.envs.types import RobotState

# The LAPACK gufuncs behind np.linalg.solve / inv: the same results without ~5 us of checks a call.
# Those checks include the LinAlgError on a singular matrix (here NaN and a warning instead); the
# matrices below are positive definite (a mass-matrix block, and J M^-1 J^T + 1e-6 I).
try:
    from numpy.linalg._umath_linalg import inv as _inv
    from numpy.linalg._umath_linalg import solve as _solve

    def _batched_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        return _solve(a, b, signature="dd->d")

    def _batched_inv(a: np.ndarray) -> np.ndarray:
        return _inv(a, signature="d->d")
except ImportError:  # a numpy without them: the public functions
    _batched_solve, _batched_inv = np.linalg.solve, np.linalg.inv


@dataclass(frozen=True)
class SwingGains:
    """Cartesian PD of a swing foot (N/m, N s/m) and, for flat feet, of its orientation."""

    # MIT's (700, 700, 150) / 7 with the acceleration fed forward; on the Go1-mass legs a stiffer,
    # better damped vertical axis halved the touch-down speed (0.59 -> 0.31 m/s median at 0.5 m/s)
    # and kept the 1 m/s trot up (measured, convex_mpc)
    kp: tuple[float, float, float] = (700.0, 700.0, 400.0)
    kd: tuple[float, float, float] = (10.0, 10.0, 15.0)
    kp_rot: float = 30.0
    kd_rot: float = 1.0

    def __post_init__(self) -> None:
        check_each("swing gains", "kp", self.kp, 3, 0.0)
        check_each("swing gains", "kd", self.kd, 3, 0.0)
        check("swing gains", "kp_rot", self.kp_rot, 0.0)
        check("swing gains", "kd_rot", self.kd_rot, 0.0)

    @cached_property
    def kp_array(self) -> np.ndarray:
        """kp as a read-only array, built once (the swing PD runs every tick)."""
        return _read_only(self.kp)

    @cached_property
    def kd_array(self) -> np.ndarray:
        return _read_only(self.kd)


def _read_only(values: tuple[float, ...]) -> np.ndarray:
    out = np.array(values, dtype=np.float64)
    out.flags.writeable = False  # shared by every controller with these gains
    return out


def scale_into_limits(tau: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """tau scaled down as a whole until every joint is within [low, high] (the motors' torque-speed
    envelope at the joints' speeds, RobotSpec.torque_envelope). The motors clip each joint on its
    own, which turns a Cartesian swing force into a force in another direction (the foot then
    scuffs or lands off target); one common factor keeps the joint-torque direction. A joint whose
    bound has the other sign (a motor above its rated speed can only brake) cannot be met by
    scaling and is left to the motor's clip. It scales the gravity compensation in tau too, so a
    saturated swing foot also sags a little: the alternative (scale only the PD part) was not tried."""
    k = 1.0
    for t, lo, hi in zip(tau.tolist(), low.tolist(), high.tolist(), strict=True):
        if t > hi > 0.0:
            k = min(k, hi / t)
        elif t < lo < 0.0:
            k = min(k, lo / t)
    return tau * k


class LegKinematics:
    """Foot Jacobians and leg bias torques of one robot at a given state."""

    def __init__(self, spec: RobotSpec):
        self.spec = spec
        self.model = spec.model
        self.data = mujoco.MjData(self.model)
        self.rows = 6 if spec.foot_type == "flat" else 3
        self._jac = np.zeros((spec.n_legs, 6, self.model.nv))
        leg_dofs = [np.asarray(spec.dof_idx[s]) for s in spec.leg_joint_slices]
        self._mass = np.zeros((self.model.nv, self.model.nv))
        if len({len(d) for d in leg_dofs}) != 1:
            raise ValueError(f"{spec.name}: legs with different joint counts {[len(d) for d in leg_dofs]} "
                             "are not supported by LegKinematics")
        dofs = np.array(leg_dofs)  # (legs, joints per leg)
        legs = np.arange(spec.n_legs)[:, None, None]
        # fancy indices that gather every leg's Jacobian block and joint-space inertia in one step; the
        # Jacobian's as flat indices in (leg, joint, row) order: one take() gives each leg's block in
        # Fortran order, the layout a[:, idx] gives (J^T @ w then runs as it always has, to the bit)
        jac_index = np.broadcast_arrays(legs, np.arange(self.rows)[None, :, None], dofs[:, None, :])
        self._jac_take = np.ravel_multi_index(jac_index, self._jac.shape).transpose(0, 2, 1).copy()
        self._mass_index = (dofs[:, :, None], dofs[:, None, :])
        self._leg_jac = np.zeros((spec.n_legs, self.rows, dofs.shape[1]))
        self._bias = np.zeros((spec.n_legs, dofs.shape[1]))
        self._inertia: np.ndarray | None = None
        self._inertia_reg = 1e-6 * np.eye(self.rows)
        self._no_angular = np.zeros(self.rows - 3)

    def update(self, state: RobotState) -> None:
        """Kinematics, Jacobians and bias forces at the state (no contacts: the model has no ground)."""
        d, spec = self.data, self.spec
        d.qpos[0:3], d.qpos[3:7] = state.base_pos, state.base_quat
        d.qpos[spec.qpos_idx] = state.q
        d.qvel[0:3] = state.base_lin_vel_world
        d.qvel[3:6] = state.base_ang_vel_body
        d.qvel[spec.dof_idx] = state.dq
        mujoco.mj_fwdPosition(self.model, d)  # kinematics, CoM, the inertia matrix
        mujoco.mj_fwdVelocity(self.model, d)  # cvel and the bias forces; no accelerations needed
        for k, site in enumerate(spec.foot_site_ids):
            mujoco.mj_jacSite(self.model, d, self._jac[k, :3], self._jac[k, 3:], site)
        mujoco.mj_fullM(self.model, d, self._mass)
        self._leg_jac = self._jac.take(self._jac_take).transpose(0, 2, 1)
        self._bias = d.qfrc_bias[self._mass_index[1][:, 0, :]]
        self._inertia = None  # computed for every leg at the first foot_inertia() of this state

    def foot_inertia(self, leg: int) -> np.ndarray:
        """(rows, rows) inertia of the leg seen at its foot, the base held still: (J M^-1 J^T)^-1."""
        if self._inertia is None:  # all legs in one batched solve (per-leg calls cost more in numpy overhead)
            jac = self._leg_jac
            mobility = jac @ _batched_solve(self._mass[self._mass_index], jac.transpose(0, 2, 1))
            self._inertia = _batched_inv(mobility + self._inertia_reg)
        return self._inertia[leg]

    def com(self) -> np.ndarray:
        """Whole-robot CoM (world) at the last update()."""
        return self.data.subtree_com[self.spec.torso_id].copy()

    def com_velocity(self) -> np.ndarray:
        """Whole-robot CoM velocity (world) at the last update(), swinging legs included."""
        mujoco.mj_subtreeVel(self.model, self.data)
        return self.data.subtree_linvel[self.spec.torso_id].copy()

    @property
    def mass_matrix(self) -> np.ndarray:
        """(nv, nv) joint-space inertia (armature included) at the last update()."""
        return self._mass

    def foot_jacobian(self, leg: int) -> np.ndarray:
        """(6, nv) linear and angular velocity of the foot site per generalized velocity (world)."""
        return self._jac[leg]

    def leg_jacobian(self, leg: int) -> np.ndarray:
        """(rows, joints of the leg): foot linear (and angular) velocity per joint velocity."""
        return self._leg_jac[leg]

    def leg_bias(self, leg: int) -> np.ndarray:
        """Gravity + Coriolis torques at the leg's joints (compensated for swing legs)."""
        return self._bias[leg]

    def stance_torque(self, leg: int, wrench: np.ndarray) -> np.ndarray:
        """-J^T w + bias: the joint torques that make the foot press with ground-on-robot wrench w.

        The bias (the leg links' own gravity and Coriolis torques) belongs here too: w carries the
        whole robot, legs included, and the joint rows of the floating-base equations of motion are
        tau = bias - J^T w (the same statics as the `stand` controller)."""
        return -self.leg_jacobian(leg).T @ wrench[: self.rows] + self.leg_bias(leg)

    def swing_torque(self, leg: int, state: RobotState, p_des: np.ndarray, v_des: np.ndarray,
                     gains: SwingGains, rot_des: np.ndarray | None = None,
                     a_des: np.ndarray | None = None) -> np.ndarray:
        """Cartesian PD toward (p_des, v_des) (world) plus the leg's bias torques, with the
        trajectory's acceleration a_des fed forward through the leg's inertia; flat feet also hold
        `rot_des` (default: level, at the base's heading)."""
        force = (gains.kp_array * (p_des - state.foot_pos[leg])
                 + gains.kd_array * (v_des - state.foot_vel[leg]))
        wrench = force
        if self.rows == 6:
            if rot_des is None:
                yaw = np.arctan2(state.base_rot[1, 0], state.base_rot[0, 0])
                c, s = np.cos(yaw), np.sin(yaw)
                rot_des = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
            rot = state.foot_rot[leg]
            err = rotation_error(rot, rot_des)
            omega = self._jac[leg, 3:] @ self.data.qvel
            wrench = np.concatenate([force, gains.kp_rot * err - gains.kd_rot * omega])
        if a_des is not None:  # the whole wrench that gives the foot a_des and no angular acceleration
            accel = a_des if self.rows == 3 else np.concatenate([a_des, self._no_angular])
            wrench = wrench + self.foot_inertia(leg) @ accel
        return self.leg_jacobian(leg).T @ wrench + self.leg_bias(leg)
