"""Linear inverted pendulum (LIP) and its divergent component of motion (DCM), REFERENCES.md:

    c'' = w^2 (c - p),   w = sqrt(g / z_c),   xi = c + c' / w,   xi' = w (xi - p),

with c the CoM (xy), p the ZMP / centre of pressure and z_c the CoM height over the ground. With p
constant the DCM diverges from it in closed form, xi(t) = p + (xi_0 - p) e^{w t}, and the CoM
follows it; these closed forms are what the DCM walking controller plans with.

Also here:
- `StepAdjustment`: Khadiv et al.'s per-tick QP over the next footstep u, tau = e^{w T} (the step
  time) and the DCM offset b, subject to the DCM equality u + b - (xi - u0) e^{-w t} tau = u0;
- `ZmpPlanner`: the LIP stage of the quadruped two-stage scheme (Rathod's seed): the CoM motion over
  a horizon whose ZMP stays inside the gait's support polygon (lines for a trot, triangles for a
  crawl), written with the ZMP as a convex combination of the stance feet.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sparse
from locobench.controllers.options import check
from locobench.controllers.osqp_workspace import OSQPWorkspace
from locobench.controllers.srb import GRAVITY


def lip_omega(height: float) -> float:
    """Natural frequency sqrt(g / z_c) of a LIP with its CoM `height` above the ground (1/s)."""
    if not (math.isfinite(height) and height > 0):
        raise ValueError(f"LIP height must be positive, got {height!r}")
    return math.sqrt(GRAVITY / height)


def dcm(com: np.ndarray, com_vel: np.ndarray, omega: float) -> np.ndarray:
    """xi = c + c' / w."""
    return np.asarray(com) + np.asarray(com_vel) / omega


def dcm_after(t: float, xi0: np.ndarray, zmp: np.ndarray, omega: float) -> np.ndarray:
    """The DCM t seconds later with the ZMP held at `zmp`: p + (xi0 - p) e^{w t}."""
    return zmp + (np.asarray(xi0) - zmp) * math.exp(omega * t)


def lip_after(t: float, com: np.ndarray, com_vel: np.ndarray, zmp: np.ndarray,
              omega: float) -> tuple[np.ndarray, np.ndarray]:
    """CoM position and velocity t seconds later with the ZMP held at `zmp` (closed form)."""
    ch, sh = math.cosh(omega * t), math.sinh(omega * t)
    d = np.asarray(com) - zmp
    return zmp + d * ch + np.asarray(com_vel) * sh / omega, d * omega * sh + np.asarray(com_vel) * ch


def lip_transition(omega: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact one-axis discretisation of the LIP with the ZMP held over dt: x' = A x + B p, x = (c, c')."""
    ch, sh = math.cosh(omega * dt), math.sinh(omega * dt)
    return np.array([[ch, sh / omega], [omega * sh, ch]]), np.array([1.0 - ch, -omega * sh])


def nominal_dcm_offset(step: np.ndarray, width: float, tau: float, side: float) -> np.ndarray:
    """DCM offset b = xi_end - u at the end of a steady step (Khadiv et al., REFERENCES.md).

    step: (L, W) the commanded displacement per step in the heading frame (forward, sideways);
    width: the nominal distance between the feet l_p; side: +1 when the next foot is the left one.
    Periodic walking gives b_x = L / (tau - 1) and b_y = -side l_p / (1 + tau) + W / (tau - 1): the
    DCM ends each step between the feet, ahead by what the next step needs."""
    return np.array([step[0] / (tau - 1.0), -side * width / (1.0 + tau) + step[1] / (tau - 1.0)])


@dataclass(frozen=True)
class StepAdjustmentConfig:
    """Weights and bounds of the step-adjustment QP (Khadiv et al. 2016; bounds as REFERENCES.md)."""

    w_step: float = 1.0  # on |u - u_nom|^2 (m^-2)
    w_tau: float = 10.0  # on (tau - tau_nom)^2
    w_offset: float = 1000.0  # on |b - b_nom|^2: the plan keeps the nominal DCM offset, moving u instead
    step_time_min: float = 0.25  # s
    step_time_max: float = 0.8  # s
    reach_forward: float = 0.45  # m, |u - u0| along the heading
    width_min: float = 0.12  # m, sideways from the support foot toward the swing side (no crossing)
    width_max: float = 0.45  # m

    def __post_init__(self) -> None:
        o = "step adjustment"
        for name in ("w_step", "w_tau", "w_offset"):
            check(o, name, getattr(self, name), 0.0)
        check(o, "step_time_min", self.step_time_min, 0.05, 5.0)
        check(o, "step_time_max", self.step_time_max, self.step_time_min, 5.0)
        check(o, "reach_forward", self.reach_forward, 0.0, 2.0, low_open=True)
        check(o, "width_min", self.width_min, 0.0, 2.0)
        check(o, "width_max", self.width_max, self.width_min, 2.0, low_open=True)


@dataclass
class StepPlan:
    footstep: np.ndarray  # (2,) world
    step_time: float  # s, the duration of the current step (from its start)
    offset: np.ndarray  # (2,) DCM offset b
    ok: bool


class StepAdjustment:
    """Per tick: the next footstep and step time that put the predicted end-of-step DCM at the
    nominal offset from the next foot. Variables z = (u_x, u_y, tau, b_x, b_y), world frame."""

    def __init__(self, cfg: StepAdjustmentConfig, omega: float):
        self.cfg, self.omega = cfg, omega
        self._p = sparse.diags([2 * cfg.w_step, 2 * cfg.w_step, 2 * cfg.w_tau, 2 * cfg.w_offset,
                                2 * cfg.w_offset]).tocsc()
        # rows 0-1: u + b - k tau = u0 (k = (xi - u0) e^{-w t}); rows 2-3: heading-frame reach of u;
        # row 4: tau bounds. The pattern is fixed; k and the heading change the values.
        self._rows = np.array([0, 2, 3, 1, 2, 3, 0, 1, 4, 0, 1])
        self._cols = np.array([0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 4])
        self._qp = OSQPWorkspace(lambda a, _: (self._p, sparse.csc_matrix((a, (self._rows, self._cols)), shape=(5, 5))),
                                 polishing=True, eps_abs=1e-7, eps_rel=1e-7, max_iter=4000)

    def tau_bounds(self) -> tuple[float, float]:
        return (math.exp(self.omega * self.cfg.step_time_min), math.exp(self.omega * self.cfg.step_time_max))

    def solve(self, xi: np.ndarray, support: np.ndarray, elapsed: float, nominal_step: np.ndarray,
              nominal_time: float, nominal_offset: np.ndarray, yaw: float, side: float) -> StepPlan:
        """xi: measured DCM; support: u0, the stance foot (xy); elapsed: time since the step began;
        nominal_step: u_nom (xy, world); side: +1 if the swing foot is the left one."""
        cfg, w = self.cfg, self.omega
        u0 = np.asarray(support, dtype=np.float64)[:2]
        k = (np.asarray(xi)[:2] - u0) * math.exp(-w * elapsed)
        c, s = math.cos(yaw), math.sin(yaw)
        # A in CSC order (column by column): u_x in rows 0, 2, 3; u_y in 1, 2, 3; tau in 0, 1, 4; b_x, b_y
        values = np.array([1.0, c, -s, 1.0, s, c, -k[0], -k[1], 1.0, 1.0, 1.0])
        lo_tau = max(self.tau_bounds()[0], math.exp(w * (elapsed + 0.02)))  # a step cannot end in the past
        hi_tau = max(self.tau_bounds()[1], lo_tau)
        # reach in the heading frame: forward |.| <= reach, sideways toward the swing side
        f0 = c * u0[0] + s * u0[1]
        l0 = -s * u0[0] + c * u0[1]
        side_lo, side_hi = sorted((side * cfg.width_min, side * cfg.width_max))
        lower = np.array([u0[0], u0[1], f0 - cfg.reach_forward, l0 + side_lo, lo_tau])
        upper = np.array([u0[0], u0[1], f0 + cfg.reach_forward, l0 + side_hi, hi_tau])
        tau_nom = math.exp(w * nominal_time)
        q = -2.0 * np.array([cfg.w_step * nominal_step[0], cfg.w_step * nominal_step[1], cfg.w_tau * tau_nom,
                             cfg.w_offset * nominal_offset[0], cfg.w_offset * nominal_offset[1]])
        res = self._qp.solve(q, lower, upper, values)
        z = res.x
        if not res.ok or z[2] <= 1.0:
            return StepPlan(np.asarray(nominal_step, float).copy(), nominal_time, np.asarray(nominal_offset), False)
        return StepPlan(z[:2].copy(), math.log(z[2]) / w, z[3:5].copy(), True)


@dataclass(frozen=True)
class ZmpPlannerConfig:
    horizon: int = 10
    dt: float = 0.05  # s per step
    w_vel: float = 10.0  # on |c' - v_des|^2
    w_pos: float = 2.0  # on |c - c_ref|^2 (c_ref moves at v_des from the current CoM)
    w_centre: float = 0.05  # on the ZMP weights' deviation from the stance feet's centre (margin)

    def __post_init__(self) -> None:
        check("zmp planner", "horizon", self.horizon, 1, 200, whole=True)
        check("zmp planner", "dt", self.dt, 0.0, 0.5, low_open=True)
        for name in ("w_vel", "w_pos", "w_centre"):
            check("zmp planner", name, getattr(self, name), 0.0)


class ZmpPlanner:
    """The CoM over a horizon, the ZMP of each step a convex combination of that step's stance feet.

    Variables: x_1..x_N (c_x, c_y, c'_x, c'_y) and lambda_0..lambda_{N-1} (one weight per foot);
    rows: LIP dynamics with p_k = F_k lambda_k (F_k: the feet's xy at step k), sum lambda_k = 1,
    0 <= lambda_k <= contact_k. So the ZMP is inside the support polygon of every step by
    construction, for any gait (a trot's diagonal line, a crawl's triangle, four-foot stance)."""

    def __init__(self, cfg: ZmpPlannerConfig, n_feet: int, omega: float):
        self.cfg, self.nf, self.omega = cfg, n_feet, omega
        n, h = 4, cfg.horizon
        self.nx, self.nl = n * h, n_feet * h
        a1, b1 = lip_transition(omega, cfg.dt)
        self._a1, self._b1 = a1, b1
        w = np.tile([cfg.w_pos, cfg.w_pos, cfg.w_vel, cfg.w_vel], h)
        self._wx = w
        self._p = sparse.diags(np.concatenate([2 * w, np.full(self.nl, 2 * cfg.w_centre)])).tocsc()
        rows, cols, kinds = [], [], []  # kinds: ("I",), ("A", value), ("B", k, axis, foot)
        for k in range(h):
            for ax in range(2):  # state (c_ax, v_ax) at indices 4k + ax, 4k + 2 + ax
                ic, iv = 4 * k + ax, 4 * k + 2 + ax
                for r in (ic, iv):
                    rows.append(r), cols.append(r), kinds.append(("I",))
                if k > 0:
                    pc, pv = 4 * (k - 1) + ax, 4 * (k - 1) + 2 + ax
                    for r, i in ((ic, 0), (iv, 1)):
                        for cc, j in ((pc, 0), (pv, 1)):
                            rows.append(r), cols.append(cc), kinds.append(("A", -a1[i, j]))
                for f in range(n_feet):
                    for r, i in ((ic, 0), (iv, 1)):
                        rows.append(r), cols.append(self.nx + k * n_feet + f), kinds.append(("B", k, ax, f, i))
            for f in range(n_feet):  # sum of weights row, then the weight's own bound row
                rows.append(self.nx + k), cols.append(self.nx + k * n_feet + f), kinds.append(("I",))
        for j in range(self.nl):
            rows.append(self.nx + h + j), cols.append(self.nx + j), kinds.append(("I",))
        order = np.lexsort((rows, cols))
        self._rows, self._cols = np.array(rows)[order], np.array(cols)[order]
        self._kinds = [kinds[i] for i in order]
        self._const = np.array([1.0 if k[0] == "I" else (k[1] if k[0] == "A" else 0.0) for k in self._kinds])
        self._b_pos = np.array([i for i, k in enumerate(self._kinds) if k[0] == "B"])
        self._b_idx = np.array([(k[1], k[2], k[3], k[4]) for k in self._kinds if k[0] == "B"])
        self._n_rows = self.nx + h + self.nl
        shape = (self._n_rows, self.nx + self.nl)
        self._qp = OSQPWorkspace(lambda a, _: (self._p, sparse.csc_matrix((a, (self._rows, self._cols)), shape=shape)),
                                 polishing=False, eps_abs=1e-5, eps_rel=1e-5, max_iter=4000, warm_starting=True)

    def solve(self, com: np.ndarray, com_vel: np.ndarray, v_des: np.ndarray, feet: np.ndarray,
              contact: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
        """com, com_vel, v_des: (2,); feet: (N, n_feet, 2) foot xy at each step (footholds for feet
        that land later); contact: (N, n_feet) bool. Returns (ZMP of each step (N, 2), the CoM
        (x, y, vx, vy) at steps 1..N (N, 4), ok)."""
        cfg, h, nf = self.cfg, self.cfg.horizon, self.nf
        values = self._const.copy()
        k, ax, f, i = self._b_idx.T
        values[self._b_pos] = -self._b1[i] * feet[k, f, ax]  # - B p_k = - B F_k lambda_k
        x0 = np.array([com[0], com[1], com_vel[0], com_vel[1]])
        first = np.zeros(4)
        for axis in range(2):
            first[[axis, 2 + axis]] = self._a1 @ x0[[axis, 2 + axis]]
        lower = np.concatenate([np.zeros(self.nx), np.ones(h), np.zeros(self.nl)])
        upper = np.concatenate([np.zeros(self.nx), np.ones(h), contact.astype(np.float64).ravel()])
        lower[:4], upper[:4] = first, first
        steps = np.arange(1, h + 1)[:, None] * cfg.dt
        ref = np.concatenate([com[None] + steps * v_des[None], np.broadcast_to(v_des, (h, 2))], axis=1)
        centre = contact / np.maximum(contact.sum(axis=1, keepdims=True), 1)
        q = np.concatenate([-2 * self._wx * ref.ravel(), -2 * cfg.w_centre * centre.ravel()])
        res = self._qp.solve(q, lower, upper, values)
        if not res.ok:
            return np.zeros((h, 2)), np.zeros((h, 4)), False
        lam = res.x[self.nx :].reshape(h, nf)
        zmp = np.einsum("kf,kfa->ka", lam, feet)
        return zmp, res.x[: self.nx].reshape(h, 4), True
