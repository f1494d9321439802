"""The force QP of convex MPC, in sparse (multiple-shooting) form, solved with OSQP built once.

Decision variables z = [x_1 .. x_N, u_0 .. u_{N-1}]: the predicted states and the inputs of every
foot at every step (force, plus moment for flat feet). The dynamics are equality rows
x_{k+1} - A x_k - B_k u_k = 0 (x_0 moves to the right-hand side). Feet the gait has in the air at
step k have their B_k columns zeroed, so their forces cannot act and the cost drives them to zero:
the bounds never change type, so OSQP never refactors for them. Per foot and step:

    |fx|, |fy| <= mu fz,  0 <= fz <= fz_max,
    flat feet:  |m_x'| <= (W/2) fz,  |m_y'| <= (L/2) fz  (centre of pressure in the sole; ' = sole frame),
                |m_z| <= torsion_mu fz.

The input cost is r |u - u_nom|^2 with u_nom the weight shared by the stance feet (a plain
r |u|^2 would let the plan push early and drop the robot at the horizon's end). The cost is
diagonal and constant, so P never changes (unless a per-step block cost is asked for, NMPC's
mobility term); each solve updates the matrix values (A, B, sole yaw), q (the reference) and the
dynamics bounds (A x_0, and the affine terms of a linearisation away from the origin), and
warm-starts from the previous solution shifted by one step (or as many as asked). Compared with
the condensed form this skips the condensing products
and refactors a much sparser KKT system.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import scipy.sparse as sparse
from locobench.controllers.options import check, check_each
from locobench.controllers.osqp_workspace import OSQPWorkspace
from locobench.controllers.srb import GRAVITY
from locobench.envs.robots import RobotSpec


@dataclass(frozen=True)
class ForceQPConfig:
    horizon: int
    n_feet: int
    per_foot: int  # 3 (point feet) or 6 (flat feet: force + moment)
    mu: float
    fz_max: float  # N
    sole_half_length: float = 0.0  # m (flat feet)
    sole_half_width: float = 0.0
    torsion_mu: float = 0.02  # m: |m_z| <= torsion_mu * fz
    r_weight: float = 4e-5  # on the deviation of each input from its nominal (the weight shared by the stance feet)
    friction_centring: float = 0.0  # per N^2, added on each foot's tangential force (fx, fy): keeps it near the
    # centre of its friction cone (the regulariser of Rathod's NMPC)
    weight: float = 0.0  # N, m g: the nominal vertical force per step is weight / number of stance feet
    input_scale: float = 1.0  # N per QP unit: inputs are solved for in u / input_scale (conditioning)
    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 4000


@dataclass(frozen=True)
class PlannerSettings:
    """What every force planner over a horizon (convex MPC, NMPC, iLQG) sets the same way, and its
    checks; `OWNER` names the planner in errors."""

    OWNER: ClassVar[str] = "force planner"
    horizon: int = 10
    mpc_dt: float = 0.03  # s per step, and between solves
    mu: float = 0.6  # friction coefficient the plan assumes (below the ground's, for margin)
    fz_max: float = 1.5  # max normal force per foot, in units of m g
    # state weights: roll, pitch, yaw, x, y, z, wx, wy, wz, vx, vy, vz
    q_weights: tuple[float, ...] | None = None  # None: the robot profile's (state_weights)
    r_weight: float = 1e-5  # per N^2 (and per (N m)^2 of foot moments), on the deviation from the nominal forces
    friction_centring: float = 0.0  # on tangential forces (Rathod's regulariser); 0: off

    def __post_init__(self) -> None:
        o = self.OWNER
        check(o, "horizon", self.horizon, 1, 200, whole=True)
        check(o, "mpc_dt", self.mpc_dt, 0.0, 0.5, low_open=True)
        check(o, "mu", self.mu, 0.0, 2.0, low_open=True)
        check(o, "fz_max", self.fz_max, 0.0, 10.0, low_open=True)
        if self.q_weights is not None:
            check_each(o, "q_weights", self.q_weights, 12, 0.0)
        check(o, "r_weight", self.r_weight, 0.0)
        check(o, "friction_centring", self.friction_centring, 0.0)


@dataclass(frozen=True)
class ForceQPSettings(PlannerSettings):
    """What the QP planners (convex MPC, NMPC) set of their force QP: PlannerSettings' fields (the
    friction-centring weight per N^2) and OSQP's."""

    OWNER: ClassVar[str] = "force QP"
    qp_input_scale: float = 10.0  # N per QP unit: forces near 1 condition ADMM well (25 vs 125 iterations)
    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 4000

    def __post_init__(self) -> None:
        super().__post_init__()
        o = self.OWNER
        check(o, "qp_input_scale", self.qp_input_scale, 0.0, low_open=True)
        check(o, "eps_abs", self.eps_abs, 0.0, 1.0, low_open=True)
        check(o, "eps_rel", self.eps_rel, 0.0, 1.0, low_open=True)
        check(o, "max_iter", self.max_iter, 1, whole=True)

    def qp_config(self, spec: RobotSpec, mass: float, per_foot: int) -> ForceQPConfig:
        """The ForceQPConfig for this robot (sole size from its feet, forces in units of its weight)."""
        half = spec.foot_size[0] if spec.foot_type == "flat" else np.zeros(3)
        weight = mass * GRAVITY
        return ForceQPConfig(horizon=self.horizon, n_feet=spec.n_legs, per_foot=per_foot, mu=self.mu,
                             fz_max=self.fz_max * weight, sole_half_length=float(half[0]),
                             sole_half_width=float(half[1]), r_weight=self.r_weight,
                             friction_centring=self.friction_centring, weight=weight,
                             input_scale=self.qp_input_scale, eps_abs=self.eps_abs, eps_rel=self.eps_rel,
                             max_iter=self.max_iter)


@dataclass
class QPResult:
    inputs: np.ndarray  # (n_feet, per_foot) of the first step
    ok: bool
    iterations: int
    states: np.ndarray | None = None  # (N, n): the predicted x_1 .. x_N
    plan_inputs: np.ndarray | None = None  # (N, n_feet, per_foot): u_0 .. u_{N-1}, feet in the air zeroed


def shared_weight(contact: np.ndarray, weight: float, per_foot: int) -> np.ndarray:
    """The weight shared equally by the feet on the ground, straight up: (..., n_feet, per_foot) for
    a (..., n_feet) contact mask. The QPs' nominal input, NMPC's first guess, the stack's fallback."""
    forces = np.zeros((*contact.shape, per_foot))
    forces[..., 2] = contact * (weight / np.maximum(contact.sum(axis=-1, keepdims=True), 1))
    return forces


def foot_constraint_rows(cfg: ForceQPConfig, n_steps: int):
    """Per foot and step: friction pyramid, normal-force bounds, and for flat feet the centre of
    pressure and torsion rows, on inputs ordered [step][foot][per_foot] (columns 0 .. n_steps*m-1).

    Each entry is const + cos(yaw) c + sin(yaw) s of its foot's sole yaw (soles rotate the CoP
    rows). Returns rows, cols, const, cos, sin, foot of each entry, and each row's lower, upper."""
    mu, w, ln, mt = cfg.mu, cfg.sole_half_width, cfg.sole_half_length, cfg.torsion_mu
    rows, cols, const, cos_c, sin_c, foot, lower, upper = [], [], [], [], [], [], [], []
    row = 0

    def add(terms, lo, hi, i):
        nonlocal row
        for col, k0, kc, ks in terms:
            rows.append(row), cols.append(col), const.append(k0), cos_c.append(kc), sin_c.append(ks)
            foot.append(i)
        lower.append(lo)
        upper.append(hi)
        row += 1

    for k in range(n_steps):
        for i in range(cfg.n_feet):
            c = (k * cfg.n_feet + i) * cfg.per_foot
            fx, fy, fz = c, c + 1, c + 2
            for col, sign in ((fx, 1.0), (fx, -1.0), (fy, 1.0), (fy, -1.0)):
                add([(col, sign, 0.0, 0.0), (fz, -mu, 0.0, 0.0)], -np.inf, 0.0, i)
            add([(fz, 1.0, 0.0, 0.0)], 0.0, cfg.fz_max / cfg.input_scale, i)
            if cfg.per_foot == 6:
                mx, my, mz = c + 3, c + 4, c + 5
                for sign in (1.0, -1.0):  # sole-frame x moment: cos m_x + sin m_y
                    add([(mx, 0.0, sign, 0.0), (my, 0.0, 0.0, sign), (fz, -w, 0.0, 0.0)], -np.inf, 0.0, i)
                for sign in (1.0, -1.0):  # sole-frame y moment: -sin m_x + cos m_y
                    add([(mx, 0.0, 0.0, -sign), (my, 0.0, sign, 0.0), (fz, -ln, 0.0, 0.0)], -np.inf, 0.0, i)
                for sign in (1.0, -1.0):
                    add([(mz, sign, 0.0, 0.0), (fz, -mt, 0.0, 0.0)], -np.inf, 0.0, i)
    return (np.array(rows), np.array(cols), np.array(const), np.array(cos_c), np.array(sin_c),
            np.array(foot), np.array(lower), np.array(upper))


def normal_force_bound_rows(rows: np.ndarray, cols: np.ndarray, const: np.ndarray, lower: np.ndarray,
                            per_foot: int) -> np.ndarray:
    """The rows of foot_constraint_rows' output that bound a foot's normal force, 0 <= fz <= fz_max:
    a foot in the air gets an upper bound of 0 there, which zeroes its other components too."""
    return np.array([r for r, c, k in zip(rows, cols, const, strict=True)
                     if c % per_foot == 2 and k == 1.0 and lower[r] == 0.0])


class ForceQP:
    """min sum_k |x_k - x_ref_k|^2_L + r |u_k|^2  s.t. dynamics and the per-foot force constraints."""

    def __init__(self, cfg: ForceQPConfig, state_weights: np.ndarray,
                 pattern: tuple[np.ndarray, np.ndarray] | None = None, block: np.ndarray | None = None):
        """pattern: (n, n) and (n, m) bool masks of the entries of A_k and B_k that can be nonzero
        (e.g. SingleRigidBody.discrete_pattern); entries outside it are left out of the constraint
        matrix. None keeps the dense blocks. block: indices of state entries that a per-step dense
        quadratic couples (solve's `state_cost`; NMPC's mobility term); None: P stays diagonal."""
        self.cfg = cfg
        self.n = n = len(state_weights)
        self.m = m = cfg.n_feet * cfg.per_foot
        h = cfg.horizon
        if pattern is None:
            pattern = (np.ones((n, n), bool), np.ones((n, m), bool))
        if pattern[0].shape != (n, n) or pattern[1].shape != (n, m):
            raise ValueError(f"pattern shapes {pattern[0].shape}, {pattern[1].shape}: need ({n}, {n}), ({n}, {m})")
        self._a_pattern, self._b_pattern = np.asarray(pattern[0], bool), np.asarray(pattern[1], bool)
        self.nx, self.nu = h * n, h * m
        self._weights = np.tile(state_weights, h)
        r = np.full((h, cfg.n_feet, cfg.per_foot), cfg.r_weight)
        r[:, :, :2] += cfg.friction_centring
        r = 2.0 * cfg.input_scale**2 * r.ravel()  # the weights of the scaled inputs
        self._p = sparse.diags(np.concatenate([2.0 * self._weights, r])).tocsc()
        self._block = None if block is None else np.asarray(block, dtype=int)
        if self._block is not None:
            self._hessian_pattern()
        self._build_matrix()
        self._qp = OSQPWorkspace(self._matrices, warm_starting=True, polishing=False, eps_abs=cfg.eps_abs,
                                 eps_rel=cfg.eps_rel, max_iter=cfg.max_iter)
        self._last: tuple[np.ndarray, np.ndarray] | None = None

    def _hessian_pattern(self) -> None:
        """P's pattern with a dense upper triangle over `block` at every step: the diagonal, then
        each step's off-diagonal pairs, in CSC order; where each diagonal and pair entry sits."""
        n, h, blk = self.n, self.cfg.horizon, self._block
        size = self.nx + self.nu
        pairs = [(a, b) for a in range(len(blk)) for b in range(a + 1, len(blk))]
        rows = list(range(size)) + [k * n + min(blk[a], blk[b]) for k in range(h) for a, b in pairs]
        cols = list(range(size)) + [k * n + max(blk[a], blk[b]) for k in range(h) for a, b in pairs]
        order = np.lexsort((rows, cols))
        where = np.empty(len(order), dtype=int)
        where[order] = np.arange(len(order))  # entry i of (rows, cols) sits at where[i] in CSC order
        self._p_rows, self._p_cols = np.array(rows)[order], np.array(cols)[order]
        self._p_diag = where[:size]
        self._p_pairs = where[size:].reshape(h, len(pairs)) if pairs else np.zeros((h, 0), dtype=int)
        self._pair_index = np.array(pairs, dtype=int).reshape(-1, 2)
        self._p_base = self._p.diagonal()

    def _p_values(self, state_cost: np.ndarray) -> np.ndarray:
        """P's values with the per-step block Hessians (h, b, b) added."""
        n, blk = self.n, self._block
        values = np.zeros(len(self._p_rows))
        diag = self._p_base.copy()
        steps = np.arange(self.cfg.horizon)[:, None] * n
        diag[(steps + blk[None, :]).ravel()] += np.einsum("kbb->kb", state_cost).ravel()
        values[self._p_diag] = diag
        if len(self._pair_index):
            values[self._p_pairs] = state_cost[:, self._pair_index[:, 0], self._pair_index[:, 1]]
        return values

    # ---- the constraint matrix: a fixed pattern whose values are gathered from a source vector ----
    def _build_matrix(self) -> None:
        """Each nonzero of A is src[index]: src = [1, -A_k (N*n*n), -B_k masked (N*n*m), force-row
        values], the force-row values being const + cos(yaw) c + sin(yaw) s per entry. Only the
        pattern's entries of A_k (off the identity) and B_k are in the matrix."""
        n, m, h = self.n, self.m, self.cfg.horizon
        rows, cols, src = [], [], []
        off_a, off_b = 1, 1 + h * n * n
        for k in range(h):  # dynamics rows k*n .. k*n+n-1: x_{k+1} - A_k x_k - B_k u_k = 0
            for i in range(n):
                rows.append(k * n + i), cols.append(k * n + i), src.append(0)
                if k > 0:
                    for j in np.flatnonzero(self._a_pattern[i]):
                        rows.append(k * n + i), cols.append((k - 1) * n + j), src.append(off_a + (k * n + i) * n + j)
                for j in np.flatnonzero(self._b_pattern[i]):
                    rows.append(k * n + i), cols.append(self.nx + k * m + j), src.append(off_b + (k * n + i) * m + j)
        con_rows, con_cols, const, cos_c, sin_c, foot, lower, upper = foot_constraint_rows(self.cfg, h)
        self._con_const, self._con_cos, self._con_sin, self._con_foot = const, cos_c, sin_c, foot
        off_c = off_b + h * n * m
        self._src_len = off_c + len(const)
        rows += list(self.nx + con_rows)
        cols += list(self.nx + con_cols)
        src += list(off_c + np.arange(len(const)))
        rows, cols, src = np.array(rows), np.array(cols), np.array(src)
        order = np.lexsort((rows, cols))  # CSC: by column, then row
        self._a_rows, self._a_src = rows[order], src[order]
        self._a_indptr = np.searchsorted(cols[order], np.arange(self.nx + self.nu + 1))
        self._n_rows = self.nx + int(con_rows.max()) + 1
        self._lower = np.concatenate([np.zeros(self.nx), lower])
        self._upper = np.concatenate([np.zeros(self.nx), upper])

    def _values(self, a_d: np.ndarray, b_d: np.ndarray, contact: np.ndarray, foot_yaw: np.ndarray) -> np.ndarray:
        cfg = self.cfg
        mask = np.repeat(contact, cfg.per_foot, axis=1).astype(np.float64)  # (N, m)
        c, s = np.cos(foot_yaw)[self._con_foot], np.sin(foot_yaw)[self._con_foot]
        src = np.concatenate([
            [1.0], -a_d.ravel(), -(b_d * (mask * cfg.input_scale)[:, None, :]).ravel(),
            self._con_const + self._con_cos * c + self._con_sin * s,
        ])
        return src[self._a_src]

    def solve(self, a_d: np.ndarray, b_d: np.ndarray, x0: np.ndarray, x_ref: np.ndarray,
              contact: np.ndarray, foot_yaw: np.ndarray, affine: np.ndarray | None = None,
              state_cost: tuple[np.ndarray, np.ndarray] | None = None, warm_shift: int = 1,
              guess: tuple[np.ndarray, np.ndarray] | None = None) -> QPResult:
        """a_d, b_d: discrete dynamics, one (n, n) / (n, m) pair for all steps or (N, n, n) / (N, n, m)
        per step; x_ref: (N, n); contact: (N, n_feet) bool; foot_yaw: (n_feet,); affine: (N, n), the
        c_k of x_{k+1} = A_k x_k + B_k u_k + c_k (a linearisation away from the origin; None: 0);
        state_cost: (H (N, b, b), g (N, n)), a further cost 1/2 x_k' H_k x_k + g_k' x_k on x_1..x_N,
        H_k over the block given at construction. warm_shift: steps the previous solution is moved
        earlier to warm-start this one (1 between MPC steps; 0 for another iterate of one problem).
        guess: (x_1..x_N (N, n), u (N, n_feet, per_foot) in N), where the first solve of this QP
        starts (a one-off problem's linearisation point); later solves start from the last one."""
        cfg, n, m, h = self.cfg, self.n, self.m, self.cfg.horizon
        a_d = np.broadcast_to(a_d, (h, n, n))
        b_d = np.broadcast_to(b_d, (h, n, m))
        ax = self._values(a_d, b_d, contact, foot_yaw)
        nominal = shared_weight(contact, cfg.weight, cfg.per_foot)
        r = 2.0 * cfg.r_weight * cfg.input_scale  # d/du' of r |s u' - u_nom|^2 at u' = 0, per unit of u_nom
        q = np.concatenate([-2.0 * self._weights * x_ref.ravel(), -r * nominal.ravel()])
        if affine is not None:
            self._lower[: self.nx] = self._upper[: self.nx] = np.asarray(affine, dtype=np.float64).ravel()
            first = a_d[0] @ x0 + affine[0]
        else:
            self._lower[: self.nx] = self._upper[: self.nx] = 0.0
            first = a_d[0] @ x0
        self._lower[:n] = first
        self._upper[:n] = first
        p_values = None
        if self._block is not None:
            hess = np.zeros((h, len(self._block), len(self._block))) if state_cost is None else state_cost[0]
            p_values = self._p_values(hess)
            if state_cost is not None:
                q[: self.nx] += np.asarray(state_cost[1]).ravel()
        elif state_cost is not None:
            raise ValueError("ForceQP: state_cost needs the block given at construction")
        if self._last is not None:
            warm = (self._shifted(self._last[0], n, m, warm_shift), self._last[1])
        elif guess is not None:  # no previous solution: start from the caller's (x_1..x_N, u_0..u_N-1), no duals
            scale = np.broadcast_to(cfg.input_scale, (cfg.per_foot,))
            u = (np.asarray(guess[1]).reshape(h, cfg.n_feet, cfg.per_foot) / scale).ravel()
            warm = (np.concatenate([np.asarray(guess[0]).ravel(), u]), np.zeros(self._n_rows))
        else:
            warm = None
        res = self._qp.solve(q, self._lower, self._upper, ax, p_values, warm=warm)
        if not res.ok:
            self._last = None
            return QPResult(np.zeros((cfg.n_feet, cfg.per_foot)), False, res.iterations)
        self._last = (res.x.copy(), res.y.copy())
        u = res.x[self.nx :].reshape(h, cfg.n_feet, cfg.per_foot) * (cfg.input_scale * contact[:, :, None])
        return QPResult(u[0], True, res.iterations, res.x[: self.nx].reshape(h, n), u)

    def _matrices(self, a_values: np.ndarray, p_values: np.ndarray | None
                  ) -> tuple[sparse.csc_matrix, sparse.csc_matrix]:
        size = self.nx + self.nu
        a = sparse.csc_matrix((a_values, self._a_rows, self._a_indptr), shape=(self._n_rows, size))
        if p_values is None:
            return self._p, a
        indptr = np.searchsorted(self._p_cols, np.arange(size + 1))  # explicit zeros stay in the pattern
        return sparse.csc_matrix((p_values, self._p_rows, indptr), shape=(size, size)), a

    def _shifted(self, z: np.ndarray, n: int, m: int, steps: int = 1) -> np.ndarray:
        """The solution moved `steps` earlier (the last step repeated): a warm start."""
        if steps <= 0:
            return z
        x, u = z[: self.nx].reshape(-1, n), z[self.nx :].reshape(-1, m)
        keep = np.minimum(np.arange(len(x)) + steps, len(x) - 1)
        return np.concatenate([x[keep].ravel(), u[keep].ravel()])
