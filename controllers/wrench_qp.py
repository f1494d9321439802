"""Wrench distribution QP: the ground-reaction forces that best produce a desired net wrench.

The second stage of the pendulum-model controllers (controllers/lip_dcm.py): they decide how the
CoM should accelerate and how the torso should turn; this QP finds the per-foot forces (and sole
moments, for flat feet) that do it,

    min |A u - w_des|^2_S + r |u - u_nom|^2   s.t. the per-foot rows of controllers/mpc_qp.py
                                                   (friction pyramid, normal-force bounds, CoP in sole),

where A maps foot inputs to the net force and the moment about the CoM and u_nom is the weight
shared by the stance feet. Feet in the air get a zero normal-force bound, which zeroes every other
component through their friction and CoP rows. OSQP's workspace is built once; P and A change
values (not pattern) every solve.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sparse
from locobench.controllers.mpc_qp import ForceQPConfig, QPResult, foot_constraint_rows, normal_force_bound_rows
from locobench.controllers.osqp_workspace import OSQPWorkspace, upper_triangle_csc
from locobench.controllers.srb import rotation_error, skew


class WrenchQP:
    def __init__(self, cfg: ForceQPConfig, wrench_weights: np.ndarray):
        if cfg.horizon != 1:
            raise ValueError(f"WrenchQP solves one step, got horizon {cfg.horizon}")
        self.cfg = cfg
        self.m = m = cfg.n_feet * cfg.per_foot
        self._s = np.asarray(wrench_weights, dtype=np.float64)
        if self._s.shape != (6,):
            raise ValueError(f"wrench_weights must be 6 numbers (force, moment), got shape {self._s.shape}")
        self._p_rows, self._p_cols = upper_triangle_csc(m)
        rows, cols, const, cos_c, sin_c, foot, lower, upper = foot_constraint_rows(cfg, 1)
        order = np.lexsort((rows, cols))
        self._a_rows, self._a_cols = rows[order], cols[order]
        self._const, self._cos, self._sin, self._foot = const[order], cos_c[order], sin_c[order], foot[order]
        self._n_rows = int(rows.max()) + 1
        self._lower, self._upper = lower, upper.copy()
        self._fz_row = normal_force_bound_rows(rows, cols, const, lower, cfg.per_foot)
        self._qp = OSQPWorkspace(self._matrices, warm_starting=True, polishing=False, eps_abs=cfg.eps_abs,
                                 eps_rel=cfg.eps_rel, max_iter=cfg.max_iter)
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def wrench_matrix(self, com: np.ndarray, feet: np.ndarray) -> np.ndarray:
        """(6, m): net force and moment about `com` (world) of the foot inputs, unscaled."""
        a = np.zeros((6, self.m))
        p = self.cfg.per_foot
        for i, foot in enumerate(feet):
            a[:3, i * p : i * p + 3] = np.eye(3)
            a[3:, i * p : i * p + 3] = skew(foot - com)
            if p == 6:
                a[3:, i * p + 3 : i * p + 6] = np.eye(3)
        return a

    def solve(self, com: np.ndarray, feet: np.ndarray, stance: np.ndarray, foot_yaw: np.ndarray,
              wrench_des: np.ndarray) -> QPResult:
        """Foot inputs (n_feet, per_foot), ground-on-robot, for the desired net wrench about `com`."""
        cfg = self.cfg
        s = cfg.input_scale
        a = self.wrench_matrix(com, feet) * s
        nominal = np.zeros((cfg.n_feet, cfg.per_foot))
        nominal[:, 2] = stance * (cfg.weight / max(int(stance.sum()), 1))
        nominal = nominal.ravel() / s
        r = cfg.r_weight * s * s
        hessian = 2.0 * (a.T @ (self._s[:, None] * a) + r * np.eye(self.m))
        q = -2.0 * (a.T @ (self._s * wrench_des) + r * nominal)
        p_values = hessian[self._p_rows, self._p_cols]
        c, sn = np.cos(foot_yaw)[self._foot], np.sin(foot_yaw)[self._foot]
        a_values = self._const + self._cos * c + self._sin * sn
        upper = self._upper
        upper[self._fz_row] = stance * (cfg.fz_max / s)
        res = self._qp.solve(q, self._lower, upper, a_values, p_values, warm=self._last)
        if not res.ok:
            self._last = None
            return QPResult(np.zeros((cfg.n_feet, cfg.per_foot)), False, res.iterations)
        self._last = (res.x.copy(), res.y.copy())
        u = res.x.reshape(cfg.n_feet, cfg.per_foot) * s
        return QPResult(u * stance[:, None], True, res.iterations)

    def _matrices(self, a_values: np.ndarray, p_values: np.ndarray) -> tuple[sparse.csc_matrix, sparse.csc_matrix]:
        p = sparse.csc_matrix((p_values, (self._p_rows, self._p_cols)), shape=(self.m, self.m))
        a = sparse.csc_matrix((a_values, (self._a_rows, self._a_cols)), shape=(self._n_rows, self.m))
        return p, a


def torso_moment(inertia_world: np.ndarray, rot: np.ndarray, rot_des: np.ndarray, omega_world: np.ndarray,
                 kp: float, kd: float) -> np.ndarray:
    """Moment about the CoM that turns the torso toward rot_des: I (kp e_R - kd w), with e_R the
    rotation vector of rot_des rot^T for small errors (world frame)."""
    return inertia_world @ (kp * rotation_error(rot, rot_des) - kd * np.asarray(omega_world))
