"""Whole-body inverse-dynamics QP: joint torques that realise task accelerations on the full
rigid-body model, with the contact wrenches that go with them.

The pendulum-model walkers decide task accelerations: the CoM's (from the LIP), the torso's
angular one (PD to level at the heading), each swing sole's (trajectory + PD), and zero for the
stance soles. This QP meets them in the least-squares sense over x = [qdd (nv), f (6 per foot)],

    min  sum_i w_i |J_i qdd + Jdot_i qd - a_i|^2 + w_q |qdd_j - a_posture|^2 + w_f |f - f_nom|^2
    s.t. M_u qdd + h_u = J_u^T f                    (floating-base rows: only contact moves the robot)
         low <= M_a qdd + h_a - J_a^T f <= high     (actuated rows: the torque-speed envelope at dq)
         friction pyramid, normal-force bounds, CoP in the sole, per foot (controllers/mpc_qp.py),

and applies tau = M_a qdd + h_a - J_a^T f (h: bias forces minus passive damping). Why: on the
G1-mass biped leg (7.2 kg of 33 kg) a Cartesian J^T PD barely lifts the foot of a nearly straight
leg (knee lever 9 cm: 12-14 mm of a planned 60 mm clearance, measured) and the swing leg's
reaction on the torso went uncompensated. Here the swing foot gets the acceleration it asks for,
and the stance sole pays for its reaction inside its CoP limits; where the limits bind, the task
weights decide what gives. f is ground-on-robot, world frame, moments about each foot site.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import scipy.sparse as sparse
from locobench.controllers.leg_control import LegKinematics
from locobench.controllers.mpc_qp import ForceQPConfig, foot_constraint_rows, normal_force_bound_rows
from locobench.controllers.options import check
from locobench.controllers.osqp_workspace import OSQPWorkspace, upper_triangle_csc


@dataclass(frozen=True)
class WholeBodyWeights:
    """Weights of the task residuals (each in m/s^2 or rad/s^2) and of the regularisers."""

    com: float = 20.0  # the LIP's CoM acceleration: what keeps the DCM where the plan puts it
    torso: float = 1.0  # torso angular acceleration
    swing: float = 10.0  # swing-sole linear acceleration
    swing_rotation: float = 1.0  # swing-sole angular acceleration
    stance: float = 200.0  # stance soles held still (soft: a hard row can leave no feasible torque)
    posture: float = 1e-3  # joint accelerations toward the home posture: conditioning, not a task
    # per N^2 of each foot input's distance from the weight shared by the stance feet. The dynamics
    # rows fix only the net contact wrench: in double support this term alone decides how it splits
    # between the soles (at 1e-6 the split of one standing state varied by 37 N with the solver's
    # warm-start history; at 1e-4 by 0.2 N)
    force: float = 1e-4

    def __post_init__(self) -> None:
        for name in ("com", "torso", "swing", "swing_rotation", "stance", "posture", "force"):
            check("whole-body weights", name, getattr(self, name), 0.0)


@dataclass
class WholeBodyResult:
    tau: np.ndarray  # (n_joints,) joint torques, joint order
    forces: np.ndarray  # (n_feet, 6) ground-on-robot wrench at each foot site (world)
    qacc: np.ndarray  # (nv,) the accelerations the solution expects
    ok: bool
    iterations: int


@dataclass
class WholeBodyTasks:
    """Task accelerations (world frame) for one solve."""

    stance: np.ndarray  # (n_feet,) bool: soles held still and allowed to push
    com: np.ndarray  # (3,)
    torso: np.ndarray  # (3,) angular
    feet: np.ndarray  # (n_feet, 6) linear + angular acceleration of each swing sole (stance rows unused)
    posture: np.ndarray  # (n_joints,) joint accelerations of the posture regulariser


class WholeBodyQP:
    """One OSQP workspace of fixed pattern: the dense dynamics and torque rows, then the foot rows."""

    def __init__(self, kin: LegKinematics, force_cfg: ForceQPConfig, weights: WholeBodyWeights,
                 contact_damping: float = 20.0):
        spec = kin.spec
        if force_cfg.per_foot != 6 or kin.rows != 6:
            raise ValueError("WholeBodyQP needs flat feet (6-D sole wrenches)")
        self.kin, self.spec, self.cfg, self.w = kin, spec, force_cfg, weights
        self.contact_damping = contact_damping  # 1/s: a stance sole's residual velocity is damped out
        self.nv = nv = kin.model.nv
        self.n_feet = spec.n_legs
        self.nf = nf = 6 * self.n_feet
        self.n = n = nv + nf
        self._act = np.asarray(spec.dof_idx)
        if sorted(set(range(nv)) - set(self._act.tolist())) != list(range(6)):
            raise ValueError(f"{spec.name!r}: WholeBodyQP expects a free joint at dofs 0-5 and actuated joints after")
        n_dense = 6 + len(self._act)
        rows, cols, const, cos_c, sin_c, foot, lower, upper = foot_constraint_rows(force_cfg, 1)
        dense_r, dense_c = np.divmod(np.arange(n_dense * n), n)
        all_rows = np.concatenate([dense_r, n_dense + rows])
        all_cols = np.concatenate([dense_c, nv + cols])
        self._n_dense = n_dense
        order = np.lexsort((all_rows, all_cols))  # CSC: by column, then row
        self._a_rows, self._a_cols = all_rows[order], all_cols[order]
        self._a_order = order
        self._const, self._cos, self._sin, self._foot = const, cos_c, sin_c, foot
        self._n_rows = n_dense + int(rows.max()) + 1
        self._lower = np.concatenate([np.zeros(n_dense), lower])
        self._upper = np.concatenate([np.zeros(n_dense), upper])
        self._fz_row = n_dense + normal_force_bound_rows(rows, cols, const, lower, 6)
        self._p_rows, self._p_cols = upper_triangle_csc(n)
        self._posture_rows = np.zeros((len(self._act), nv))  # the posture task selects the joint dofs
        self._posture_rows[np.arange(len(self._act)), self._act] = 1.0
        self._qp = OSQPWorkspace(self._matrices, warm_starting=True, polishing=False, eps_abs=force_cfg.eps_abs,
                                 eps_rel=force_cfg.eps_rel, max_iter=force_cfg.max_iter)
        self._last: tuple[np.ndarray, np.ndarray] | None = None
        self._com_jac = np.zeros((3, nv))
        self._body_mass = kin.model.body_mass.copy()
        # the robot's bodies: the tree whose root is the free-floating torso
        self._robot_bodies = np.flatnonzero(kin.model.body_rootid == spec.torso_id).tolist()
        self._jacp, self._jacr = np.zeros((3, nv)), np.zeros((3, nv))  # mj_jacBody's output
        self._dotp, self._dotr = np.zeros((3, nv)), np.zeros((3, nv))  # mj_jacDot's
        self._foot_body = spec.model.site_bodyid[spec.foot_site_ids]

    # ---- kinematic terms ----------------------------------------------------------------------
    def _jac_dot_qvel(self, point: np.ndarray, body: int) -> np.ndarray:
        """(6,) Jdot qd of a point fixed to `body`: the acceleration it has at qdd = 0 (no gravity)."""
        mujoco.mj_jacDot(self.kin.model, self.kin.data, self._dotp, self._dotr, point, body)
        qd = self.kin.data.qvel
        return np.concatenate([self._dotp @ qd, self._dotr @ qd])

    def _com_terms(self) -> tuple[np.ndarray, np.ndarray]:
        """The whole-robot CoM Jacobian and its Jdot qd: the mass-weighted sum of each body's CoM
        point's Jdot qd (MuJoCo has no subtree-CoM jacDot; a difference of Jacobians over one control
        period would differentiate the noisy state the controller reads)."""
        m, d = self.kin.model, self.kin.data
        mujoco.mj_jacSubtreeCom(m, d, self._com_jac, self.spec.torso_id)
        bias = np.zeros(3)
        for b in self._robot_bodies:
            mujoco.mj_jacDot(m, d, self._dotp, None, d.xipos[b], b)
            bias += self._body_mass[b] * (self._dotp @ d.qvel)
        return self._com_jac.copy(), bias / self.spec.total_mass

    # ---- the QP -------------------------------------------------------------------------------
    def solve(self, state, tasks: WholeBodyTasks, tau_low: np.ndarray, tau_high: np.ndarray) -> WholeBodyResult:
        """Torques for the tasks at the state of the last `kin.update`; tau bounds in joint order."""
        kin, w, cfg, nv, s = self.kin, self.w, self.cfg, self.nv, self.cfg.input_scale
        d = kin.data
        mass = kin.mass_matrix
        h = d.qfrc_bias - d.qfrc_passive
        jc = np.vstack([kin.foot_jacobian(i) for i in range(self.n_feet)])  # (nf, nv)
        dense = np.zeros((self._n_dense, self.n))
        dense[:6, :nv] = mass[:6]
        dense[:6, nv:] = -s * jc[:, :6].T
        dense[6:, :nv] = mass[self._act]
        dense[6:, nv:] = -s * jc[:, self._act].T
        self._lower[:6] = self._upper[:6] = -h[:6]
        self._lower[6 : self._n_dense] = tau_low - h[self._act]
        self._upper[6 : self._n_dense] = tau_high - h[self._act]
        self._upper[self._fz_row] = tasks.stance * (cfg.fz_max / s)

        rows, targets, weights = [], [], []
        for i in range(self.n_feet):
            jac = jc[6 * i : 6 * i + 6]
            bias = self._jac_dot_qvel(d.site_xpos[self.spec.foot_site_ids[i]], int(self._foot_body[i]))
            if tasks.stance[i]:
                target = -self.contact_damping * (jac @ d.qvel) - bias
                weight = np.full(6, w.stance)
            else:
                target = tasks.feet[i] - bias
                weight = np.r_[np.full(3, w.swing), np.full(3, w.swing_rotation)]
            rows.append(jac), targets.append(target), weights.append(weight)
        com_jac, com_bias = self._com_terms()
        rows.append(com_jac), targets.append(tasks.com - com_bias), weights.append(np.full(3, w.com))
        mujoco.mj_jacBody(kin.model, d, self._jacp, self._jacr, self.spec.torso_id)
        torso_bias = self._jac_dot_qvel(d.xpos[self.spec.torso_id], self.spec.torso_id)[3:]
        rows.append(self._jacr.copy()), targets.append(tasks.torso - torso_bias), weights.append(np.full(3, w.torso))
        rows.append(self._posture_rows), targets.append(tasks.posture)
        weights.append(np.full(len(self._act), w.posture))
        a_task, b_task, w_task = np.vstack(rows), np.concatenate(targets), np.concatenate(weights)

        hessian = np.zeros((self.n, self.n))
        hessian[:nv, :nv] = 2.0 * a_task.T @ (w_task[:, None] * a_task)
        f_nom = np.zeros((self.n_feet, 6))
        f_nom[:, 2] = tasks.stance * (cfg.weight / max(int(tasks.stance.sum()), 1))
        hessian[nv:, nv:] = 2.0 * w.force * s * s * np.eye(self.nf)
        q = np.concatenate([-2.0 * a_task.T @ (w_task * b_task), -2.0 * w.force * s * f_nom.ravel()])

        foot_yaw = np.array([np.arctan2(r[1, 0], r[0, 0]) for r in state.foot_rot])
        c, sn = np.cos(foot_yaw)[self._foot], np.sin(foot_yaw)[self._foot]
        values = np.concatenate([dense.ravel(), self._const + self._cos * c + self._sin * sn])[self._a_order]
        res = self._qp.solve(q, self._lower, self._upper, values, hessian[self._p_rows, self._p_cols], warm=self._last)
        if not res.ok:
            self._last = None
            return WholeBodyResult(np.zeros(len(self._act)), np.zeros((self.n_feet, 6)), np.zeros(nv), False,
                                   res.iterations)
        self._last = (res.x.copy(), res.y.copy())
        qacc = res.x[:nv]
        # feet in the air: OSQP leaves ~1e-2 N there, zeroed
        f = (res.x[nv:].reshape(self.n_feet, 6) * (s * tasks.stance[:, None])).ravel()
        tau = mass[self._act] @ qacc + h[self._act] - jc[:, self._act].T @ f
        return WholeBodyResult(np.clip(tau, tau_low, tau_high), f.reshape(self.n_feet, 6), qacc, True, res.iterations)

    def _matrices(self, a_values: np.ndarray, p_values: np.ndarray) -> tuple[sparse.csc_matrix, sparse.csc_matrix]:
        p = sparse.csc_matrix((p_values, (self._p_rows, self._p_cols)), shape=(self.n, self.n))
        a = sparse.csc_matrix((a_values, (self._a_rows, self._a_cols)), shape=(self._n_rows, self.n))
        return p, a
