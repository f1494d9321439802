"""Control-limited iLQG (Tassa, Mansard and Todorov, ICRA 2014), for any problem over a horizon.

iLQG improves a control sequence u_0..u_{N-1} (and the trajectory x_0..x_N it produces from a fixed
x_0) by repeating two passes:
- backward: the dynamics linearised along the trajectory (first derivatives only: that is what
  makes it iLQG rather than DDP) and the cost quadratised give, node by node from the end, a
  quadratic model Q(dx, du) of the cost-to-go. Its minimiser over du, with the controls kept in
  their box, is a box QP (`box_qp`, projected Newton). The result is an open-loop step k_t and
  feedback gains K_t on the controls that are not clamped.
- forward: the new controls u_t + alpha k_t + K_t (x_t - x_t_old), clamped into the box, are rolled
  out through the nonlinear dynamics; a line search over alpha accepts the first that reduces
  the cost by at least a fraction of the reduction the quadratic model expected.
Levenberg-Marquardt regularisation mu I on Q_uu keeps the backward pass well posed; mu falls after
an accepted step and rises after a failed one (Tassa's schedule).

A problem supplies, over whole trajectories (so a planner can evaluate all nodes in one call):
`linearize`, `quadratize`, `cost`, `rollout` (the clamped closed-loop forward pass) and the box
`lower` / `upper`. `StepProblem` builds the rollout from a plain step function.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Protocol

import casadi as ca
import numpy as np
from locobench.controllers.options import check
from scipy.linalg import lapack

if TYPE_CHECKING:
    from locobench.controllers.codegen import BufferedFunction


@dataclass(frozen=True)
class ILQGSettings:
    """Iterations, convergence and the regularisation schedule. The schedule is Tassa's (iLQG.m:
    factor 1.6, mu scaled by a growing factor on each failure, shrunk after each success, set to 0
    below mu_min); the values are ours, for MPC warm starts (Tassa starts at mu = 1, mu_min 1e-6,
    mu_max 1e10)."""

    max_iterations: int = 20
    tolerance: float = 1e-6  # converged: an accepted step reduced the cost by less than this fraction
    gradient_tolerance: float = 1e-5  # converged: the step k is this small against the controls (and mu < 1e-5)
    mu_init: float = 1e-6  # Levenberg-Marquardt term on Q_uu (0: plain Newton steps)
    mu_min: float = 1e-8
    mu_max: float = 1e8
    mu_factor: float = 1.6
    alphas: tuple[float, ...] = tuple(10.0 ** np.linspace(0.0, -3.0, 11))
    accept_ratio: float = 0.0  # accept a step whose actual / expected reduction exceeds this

    def __post_init__(self) -> None:
        o = "ilqg"
        check(o, "max_iterations", self.max_iterations, 1, 10_000, whole=True)
        check(o, "tolerance", self.tolerance, 0.0)
        check(o, "gradient_tolerance", self.gradient_tolerance, 0.0)
        check(o, "mu_init", self.mu_init, 0.0)
        check(o, "mu_min", self.mu_min, 0.0)
        check(o, "mu_max", self.mu_max, 0.0, low_open=True)
        check(o, "mu_factor", self.mu_factor, 1.0, low_open=True)
        if not self.alphas or any(not 0.0 < a <= 1.0 for a in self.alphas):
            raise ValueError(f"ilqg: alphas must be step sizes in (0, 1], got {self.alphas!r}")


@dataclass
class Quadratic:
    """The cost's derivatives along a trajectory: running terms at nodes 0..N-1, lx and lxx also at N."""

    lx: np.ndarray  # (N + 1, n)
    lxx: np.ndarray  # (N + 1, n, n)
    lu: np.ndarray  # (N, m)
    luu: np.ndarray  # (N, m, m)
    lux: np.ndarray  # (N, m, n)


class TrajectoryProblem(Protocol):
    lower: np.ndarray  # (N, m) control bounds
    upper: np.ndarray

    def linearize(self, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(A (N, n, n), B (N, n, m)): d x_{t+1} / d x_t and / d u_t along the trajectory."""
        ...

    def quadratize(self, xs: np.ndarray, us: np.ndarray) -> Quadratic: ...

    def cost(self, xs: np.ndarray, us: np.ndarray) -> float: ...

    def rollout(self, x0: np.ndarray, xs: np.ndarray, us: np.ndarray, k: np.ndarray, K: np.ndarray,
                alpha: float) -> tuple[np.ndarray, np.ndarray]:
        """The closed-loop forward pass: u_t = clip(us_t + alpha k_t + K_t (x_t - xs_t)), x_{t+1} = f(x_t, u_t)."""
        ...


@dataclass
class BoxQPResult:
    x: np.ndarray
    free: np.ndarray  # bool: the variables not held at a bound
    solved: np.ndarray | None  # H_ff^-1 rhs[free] for the caller's `rhs` (None: none asked, or none free)
    ok: bool  # False: H was not positive definite on the free set


def _solve_pd(H: np.ndarray, rhs: np.ndarray) -> np.ndarray | None:
    """H^-1 rhs by one Cholesky solve (LAPACK dposv), or None if H is not positive definite."""
    _, x, info = lapack.dposv(H, rhs)
    return x if info == 0 else None


def box_qp(H: np.ndarray, g: np.ndarray, lower: np.ndarray, upper: np.ndarray, x0: np.ndarray | None = None,
           rhs: np.ndarray | None = None, max_iter: int = 100, tol: float = 1e-8, armijo: float = 0.1,
           shrink: float = 0.6) -> BoxQPResult:
    """min 1/2 x'Hx + g'x s.t. lower <= x <= upper, by projected Newton (Tassa's boxQP): Newton steps
    on the variables not clamped (at a bound with the gradient pushing outward), a projected line
    search, until the free gradient vanishes or no descent is left. Also returns H_ff^-1 rhs[free]
    (iLQG's feedback gains need it with the final free set).

    Variables whose bounds meet (a foot in the air has no normal force to choose) are constants.
    When the Newton point of the rest lies inside the box it is the answer at once: that takes one
    LAPACK call, and it is the common case in MPC."""
    x = np.clip(np.zeros_like(g) if x0 is None else x0, lower, upper)
    movable = lower < upper
    if not movable.all():  # solve over the movable variables, the fixed ones folded into g
        free = np.zeros_like(movable)
        if not movable.any():
            return BoxQPResult(x, free, None, True)
        sub = box_qp(H[np.ix_(movable, movable)], g[movable] + H[np.ix_(movable, ~movable)] @ x[~movable],
                     lower[movable], upper[movable], x[movable], None if rhs is None else rhs[movable],
                     max_iter, tol, armijo, shrink)
        x[movable] = sub.x
        free[movable] = sub.free
        return BoxQPResult(x, free, sub.solved, sub.ok)
    both = _solve_pd(H, -g[:, None] if rhs is None else np.column_stack([-g, rhs]))
    if both is None:
        return BoxQPResult(x, movable, None, False)
    newton = both[:, 0]
    if np.all(newton >= lower) and np.all(newton <= upper):
        return BoxQPResult(newton, movable, None if rhs is None else both[:, 1:], True)
    value = 0.5 * x @ H @ x + g @ x
    free = movable
    for _ in range(max_iter):
        grad = g + H @ x
        free = ~(((x <= lower) & (grad > 0)) | ((x >= upper) & (grad < 0)))
        if not free.any():
            return BoxQPResult(x, free, None, True)
        grad_free = grad[free]
        if grad_free @ grad_free < tol * tol:
            break
        # Newton on the free variables, the clamped ones held where they are
        held = g[free] + H[np.ix_(free, ~free)] @ x[~free]
        step_free = _solve_pd(H[np.ix_(free, free)], -held[:, None])
        if step_free is None:
            return BoxQPResult(x, free, None, False)
        search = np.zeros_like(x)
        search[free] = step_free[:, 0] - x[free]
        slope = search @ grad
        if slope >= -1e-14:  # no descent left
            break
        step = 1.0
        while True:
            trial = np.clip(x + step * search, lower, upper)
            trial_value = 0.5 * trial @ H @ trial + g @ trial
            if (trial_value - value) / (step * slope) > armijo:
                break
            step *= shrink
            if step < 1e-10:
                break
        if step < 1e-10:
            break
        x, value = trial, trial_value
    solved = None
    if rhs is not None and free.any():
        solved = _solve_pd(H[np.ix_(free, free)], rhs[free])
        if solved is None:
            return BoxQPResult(x, free, None, False)
    return BoxQPResult(x, free, solved, True)


@dataclass
class ILQGResult:
    xs: np.ndarray  # (N + 1, n)
    us: np.ndarray  # (N, m)
    k: np.ndarray  # (N, m) the last backward pass's open-loop step
    K: np.ndarray  # (N, m, n) its feedback gains (zero rows for clamped controls)
    cost: float
    costs: list[float] = field(default_factory=list)  # the initial cost, then after each accepted step
    iterations: int = 0  # backward passes
    converged: bool = False
    mu: float = 0.0  # the regularisation it ended with (warm-start the next solve with it)
    failed: bool = False  # the regularisation ran past mu_max without an improving step


def backward_pass(A: np.ndarray, B: np.ndarray, quad: Quadratic, us: np.ndarray, lower: np.ndarray,
                  upper: np.ndarray, mu: float, k_guess: np.ndarray | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(k, K, dV) with dV = (sum k'Q_u, sum 1/2 k'Q_uu k) for the expected reduction; None where a
    Q_uu + mu I was not positive definite on its free controls."""
    n_nodes, m = us.shape
    n = A.shape[1]
    k = np.zeros((n_nodes, m))
    K = np.zeros((n_nodes, m, n))
    dV = np.zeros(2)
    vx, vxx = quad.lx[-1].copy(), quad.lxx[-1].copy()
    eye = np.eye(m)
    for t in range(n_nodes - 1, -1, -1):
        a, b = A[t], B[t]
        qx = quad.lx[t] + a.T @ vx
        qu = quad.lu[t] + b.T @ vx
        vxx_a = vxx @ a
        qxx = quad.lxx[t] + a.T @ vxx_a
        qux = quad.lux[t] + b.T @ vxx_a
        quu = quad.luu[t] + b.T @ vxx @ b
        quu = 0.5 * (quu + quu.T)
        box = box_qp(quu + mu * eye, qu, lower[t] - us[t], upper[t] - us[t],
                     None if k_guess is None else k_guess[t], rhs=qux)
        if not box.ok:
            return None
        kt, free = box.x, box.free
        Kt = np.zeros((m, n))
        if free.any():
            Kt[free] = -box.solved
        k[t], K[t] = kt, Kt
        dV += (kt @ qu, 0.5 * kt @ quu @ kt)
        vx = qx + Kt.T @ quu @ kt + Kt.T @ qu + qux.T @ kt
        vxx = qxx + Kt.T @ quu @ Kt + Kt.T @ qux + qux.T @ Kt
        vxx = 0.5 * (vxx + vxx.T)
    return k, K, dV


Mask = tuple[tuple[bool, ...], ...]


def _mask(x: np.ndarray) -> Mask:
    return tuple(tuple(row) for row in np.asarray(x, dtype=bool).tolist())


@dataclass(frozen=True)
class Structure:
    """Where a problem's A, B, l_xx, l_uu and l_ux can be nonzero, the same at every node: the
    compiled backward pass leaves out the products with the other entries, which it never reads
    (they must be exactly 0; nothing checks it at run time, tests/test_ilqg.py does along real
    plans). Leaving out a product with an exact zero changes no bit of a finite result (up to the
    sign of a zero), where the compiler does not fuse multiply-adds (x86-64's baseline has no FMA),
    only the work: a centroidal model's RK4 Jacobians A and B are 56 % and 64-78 % filled, its
    cost's l_xx is diagonal, l_uu block-diagonal per foot and l_ux zero. Masks as tuples, so that
    one compiled pass serves every planner with the same structure."""

    a: Mask  # (n, n)
    b: Mask  # (n, m)
    lxx: Mask  # (n, n)
    luu: Mask  # (m, m)
    lux: Mask  # (m, n)

    @classmethod
    def of(cls, a: np.ndarray, b: np.ndarray, lxx: np.ndarray, luu: np.ndarray, lux: np.ndarray) -> Structure:
        """From boolean arrays (True: may be nonzero)."""
        n, m = np.shape(b)
        for name, x, shape in (("a", a, (n, n)), ("lxx", lxx, (n, n)), ("luu", luu, (m, m)), ("lux", lux, (m, n))):
            if np.shape(x) != shape:
                raise ValueError(f"Structure: {name} must have shape {shape} (b is {(n, m)}), got {np.shape(x)}")
        return cls(_mask(a), _mask(b), _mask(lxx), _mask(luu), _mask(lux))

    @classmethod
    def dense(cls, n: int, m: int) -> Structure:
        """Every entry may be nonzero."""
        return cls.of(np.ones((n, n)), np.ones((n, m)), np.ones((n, n)), np.ones((m, m)), np.ones((m, n)))

    @property
    def n(self) -> int:
        return len(self.b)

    @property
    def m(self) -> int:
        return len(self.b[0])


def _sparsity(mask: Mask) -> ca.Sparsity:
    rows, cols = np.nonzero(np.array(mask, dtype=bool).reshape(len(mask), -1))
    return ca.Sparsity.triplet(len(mask), len(mask[0]), rows.tolist(), cols.tolist())


def _gather_index(mask: Mask, n_nodes: int) -> np.ndarray:
    """Flat indices into an (N, r, c) C-ordered array of per-node matrices that give the nonzeros of
    the fold's input: the nodes last to first, each node's mask entries in column-major order."""
    m = np.array(mask, dtype=bool).reshape(len(mask), -1)
    r, c = m.shape
    cols, rows = np.nonzero(m.T)  # column-major: by column, then row
    node = np.arange(n_nodes - 1, -1, -1)[:, None]
    return (node * (r * c) + rows * c + cols).ravel()


def _masked_solve(quu: ca.SX, mu: ca.SX, mask: ca.SX, qu: ca.SX, k_held: ca.SX,
                  qux: ca.SX | None) -> tuple[ca.SX, ca.SX | None, list[ca.SX]]:
    """(k, K, Cholesky pivots) of Q given the held controls' steps k_held (mask 0): Q_uu + mu I on
    the free controls, the identity on the held ones, their right-hand sides zeroed, by Cholesky
    and substitution; K only where qux is given."""
    m = quu.shape[0]
    h = ca.diag(mask) @ (quu + mu * ca.SX.eye(m)) @ ca.diag(mask) + ca.diag(1 - mask)
    rhs = ca.diag(mask) @ (-(qu + quu @ k_held) if qux is None else ca.horzcat(-(qu + quu @ k_held), -qux))
    low = ca.SX(m, m)  # Cholesky h = L L' (structurally lower triangular: the solves below substitute)
    pivots = []
    for j in range(m):
        d = h[j, j] - ca.sumsqr(low[j, :j]) if j else h[j, j]
        pivots.append(d)
        low[j, j] = ca.sqrt(ca.fmax(d, 1e-300))
        for i in range(j + 1, m):
            low[i, j] = (h[i, j] - (ca.dot(low[i, :j].T, low[j, :j].T) if j else 0)) / low[j, j]
    sol = ca.solve(low.T, ca.solve(low, rhs))
    return sol[:, 0] + k_held, (None if qux is None else sol[:, 1:]), pivots


def _riccati_node(structure: Structure, local_iterations: int = 0) -> ca.Function:
    """One node of the backward pass, symbolic: (V_x, V_xx) at t+1, A, B, the cost terms (A, B,
    l_xx, l_uu, l_ux sparse as `structure` says), mu, the box of the step k (low, high) and a first
    active set (held: 1 for a control held at a bound, at_low: 1 where that bound is low) ->
    (V_x, V_xx) at t, k, K, dV, the smallest Cholesky pivot of Q_uu + mu I over the free controls
    (<= 0: not positive definite), the box QP's gradient at k and the active set used.

    A held control takes the step to its bound and no gains, as box_qp's clamped ones; the free
    ones minimise Q given it. Before the final solve, `local_iterations` times, the node updates its
    own active set as CompiledBackwardPass's loop does the whole horizon's (hold a control whose step
    left the box, free a held one whose gradient points inside), from k alone (without K and V:
    each about a tenth of a pass): where the bounds bind, one pass then finds what took the loop
    several. The final solve is the same arithmetic whatever the iterations did, so a given active
    set gives the same bits. Only the final set's Cholesky pivots are reported: an iteration
    through a set on which Q_uu + mu I is indefinite is not caught (on an indefinite problem the
    answer may then differ from box_qp's; ilqg's centroidal problem is positive definite)."""
    st = structure
    n, m = st.n, st.m
    vx, vxx = ca.SX.sym("vx", n), ca.SX.sym("vxx", n, n)
    a, b = ca.SX.sym("a", _sparsity(st.a)), ca.SX.sym("b", _sparsity(st.b))
    lx, lxx, lu, luu, lux = (ca.SX.sym("lx", n), ca.SX.sym("lxx", _sparsity(st.lxx)), ca.SX.sym("lu", m),
                             ca.SX.sym("luu", _sparsity(st.luu)), ca.SX.sym("lux", _sparsity(st.lux)))
    mu, low, high = ca.SX.sym("mu"), ca.SX.sym("low", m), ca.SX.sym("high", m)
    held_in, at_low_in = ca.SX.sym("held", m), ca.SX.sym("at_low", m)
    qx, qu = lx + a.T @ vx, lu + b.T @ vx
    qxx, qux, quu = lxx + a.T @ vxx @ a, lux + b.T @ vxx @ a, luu + b.T @ vxx @ b
    quu = 0.5 * (quu + quu.T)
    regularised = quu + mu * ca.SX.eye(m)
    fixed = high - low <= 0  # bounds that meet: always held (the caller holds them at low)
    held, at_low = held_in, at_low_in

    def step_of_held(held: ca.SX, at_low: ca.SX) -> ca.SX:  # selections, not products: a bound may be infinite
        return ca.if_else(held, ca.if_else(at_low, low, high), 0.0)

    for _ in range(local_iterations):
        k, _, _ = _masked_solve(quu, mu, 1 - held, qu, step_of_held(held, at_low), None)
        grad = qu + regularised @ k
        below, above = k < low - 1e-12, k > high + 1e-12
        pulled_in = held * (1 - fixed) * (at_low * (grad < 0) + (1 - at_low) * (grad > 0))
        held = ca.fmax(ca.fmax(held * (1 - pulled_in), below), above)
        at_low = below + (1 - below) * (1 - above) * at_low
    k, K, pivots = _masked_solve(quu, mu, 1 - held, qu, step_of_held(held, at_low), qux)
    vx_new = qx + K.T @ quu @ k + K.T @ qu + qux.T @ k
    vxx_new = qxx + K.T @ quu @ K + K.T @ qux + qux.T @ K
    vxx_new = 0.5 * (vxx_new + vxx_new.T)
    d_v = ca.vertcat(k.T @ qu, 0.5 * k.T @ quu @ k)
    pivot = pivots[0]
    for d in pivots[1:]:
        pivot = ca.fmin(pivot, d)
    grad = qu + regularised @ k  # the box QP's gradient at k: its sign tells a held control's side
    return ca.Function("riccati_node", [vx, vxx, a, b, lx, lxx, lu, luu, lux, mu, low, high, held_in, at_low_in],
                       [vx_new, vxx_new, k, K, d_v, pivot, grad, held, at_low])


@functools.lru_cache(maxsize=8)
def _riccati_function(structure: Structure, local_iterations: int, codegen: bool) -> ca.Function:
    """_riccati_node, compiled (controllers/codegen.py) where asked: once per structure and process."""
    from locobench.controllers.codegen import compiled

    node = _riccati_node(structure, local_iterations)
    return compiled(node) if codegen else node


class CompiledBackwardPass:
    """The backward pass in one compiled call over all nodes, with an active-set loop around it: a
    pass runs again with the controls whose step k left its box held at the bound they crossed (no
    gains for them), and with the held controls whose gradients do not push outward (the KKT sign)
    released, both at once. When every step is inside its box and every held control pushes
    outward, the answer is box_qp's at every node. It returns None (and ilqg() runs
    `backward_pass`, with its exact box QPs) when `attempts` passes do not get there, or when
    Q_uu + mu I is not positive definite on the free controls.

    **The active set is warm-started**: a call starts from the controls the previous call ended
    with held (at the same side of their box), since one iteration's active set is mostly the
    next's. `shift(nodes)` moves it along with a planner's warm start; `forget()` drops it. Where
    Q_uu + mu I is positive definite (ilqg's centroidal problem: Gauss-Newton, and the ratio term on
    every control) the box QP's KKT point is unique, so the answer does not depend on the start,
    only the number of passes does; where it is indefinite on controls a warm start holds, a pass
    from it can succeed where one from nothing held would have handed over to the box QPs.

    **Where bounds keep changing, the nodes settle their own** (`local_iterations`, see
    _riccati_node): a biped's centre-of-pressure and friction bounds took 3.0 passes a call, and
    take 1.0 with two local iterations, at a fifth more work per pass. A call uses that fold when
    the previous one needed it (more than one pass, or a node that changed its active set), else
    the plain one (a trot's quadruped: 1.0 passes). Either gives the same bits for a given final
    active set.

    `structure` (default dense) says which entries of A, B and the cost's second derivatives can
    be nonzero: the fold reads only those."""

    def __init__(self, n: int, m: int, horizon: int, codegen: bool = True, attempts: int = 8,
                 structure: Structure | None = None, local_iterations: int = 2):
        structure = Structure.dense(n, m) if structure is None else structure
        if (structure.n, structure.m) != (n, m):
            raise ValueError(f"CompiledBackwardPass: structure is for n={structure.n}, m={structure.m}, "
                             f"not n={n}, m={m}")
        if local_iterations < 0:
            raise ValueError(f"CompiledBackwardPass: local_iterations must be >= 0, got {local_iterations}")
        self.n, self.m, self.horizon, self.attempts = n, m, horizon, attempts

        self._structure, self._codegen = structure, codegen
        # both built now, so that no compile falls inside a timed run
        self._plain = self._fold(0)
        self._settling = self._fold(local_iterations) if local_iterations else self._plain
        self._use_settling = False  # the last call needed the nodes to settle their active sets
        # per input 2..8 (A, B, l_x, l_xx, l_u, l_uu, l_ux): where the fold's nonzeros sit in the problem's arrays
        self._gather = [_gather_index(mask, horizon) for mask in
                        (structure.a, structure.b, ((True,),) * n, structure.lxx, ((True,),) * m, structure.luu,
                         structure.lux)]
        self._active: tuple[np.ndarray, np.ndarray] | None = None  # (held, at_low) the last call ended with
        self.passes = 0  # the last call's (for benchmarks and tests)

    def _fold(self, local_iterations: int) -> BufferedFunction:
        from locobench.controllers.codegen import BufferedFunction

        node = _riccati_function(self._structure, local_iterations, self._codegen)
        return BufferedFunction(node.mapaccum("riccati", self.horizon, 2))  # (V_x, V_xx) carried node to node

    def forget(self) -> None:
        """Start the next call with no control held."""
        self._active = None

    def shift(self, nodes: int) -> None:
        """Move the remembered active set `nodes` earlier (the last node's repeated), as a planner's
        shifted warm start moves its controls."""
        if self._active is None or nodes == 0:
            return
        if not 0 < nodes < self.horizon:
            self._active = None
            return
        index = np.minimum(np.arange(self.horizon) + nodes, self.horizon - 1)
        self._active = (self._active[0][index], self._active[1][index])

    def _load(self, fold: BufferedFunction, A: np.ndarray, B: np.ndarray, quad: Quadratic, mu: float, low: np.ndarray,
              high: np.ndarray) -> None:
        """What every pass shares. The per-node inputs go straight into the fold's buffers: nodes last
        to first, nonzeros only (l_x, l_xx: nodes 0..N-1). The flat gathers do not see shapes, so
        they are checked here."""
        n, m, h = self.n, self.m, self.horizon
        for name, value, shape in (("A", A, (h, n, n)), ("B", B, (h, n, m)), ("lx", quad.lx, (h + 1, n)),
                                   ("lxx", quad.lxx, (h + 1, n, n)), ("lu", quad.lu, (h, m)),
                                   ("luu", quad.luu, (h, m, m)), ("lux", quad.lux, (h, m, n)), ("box", low, (h, m))):
            if np.shape(value) != shape:
                raise ValueError(f"CompiledBackwardPass: {name} has shape {np.shape(value)}, expected {shape} "
                                 f"(horizon {h}, n={n}, m={m})")
        rev = slice(None, None, -1)
        fold.set(0, quad.lx[-1])
        fold.set(1, quad.lxx[-1])
        for i, (value, index) in enumerate(zip((A, B, quad.lx, quad.lxx, quad.lu, quad.luu, quad.lux), self._gather,
                                               strict=True), start=2):
            np.take(value, index, out=fold.buffer(i), mode="clip")  # "clip": no buffering (the indices are valid)
        fold.set(9, mu)
        fold.set(10, low[rev].T)
        fold.set(11, high[rev].T)

    def __call__(self, A: np.ndarray, B: np.ndarray, quad: Quadratic, us: np.ndarray, lower: np.ndarray,
                 upper: np.ndarray, mu: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        n, m, h = self.n, self.m, self.horizon
        rev = slice(None, None, -1)  # the fold runs from the last node to the first
        low, high = lower - us, upper - us  # the box of the step k
        fold = self._settling if self._use_settling else self._plain
        self._load(fold, A, B, quad, mu, low, high)
        fixed = ~(high - low > 0)  # as the fold tells them: bounds that meet are held, not released
        if self._active is None:
            held, at_low = fixed.copy(), np.zeros_like(fixed)
        else:
            held, at_low = self._active[0] | fixed, self._active[1] | fixed
        for attempt in range(self.attempts):
            self.passes = attempt + 1
            fold.set(12, held[rev].T)
            fold.set(13, at_low[rev].T)
            k, K, d_v, pivot, grad, held_used, at_low_used = fold.run((2, 3, 4, 5, 6, 7, 8))
            if not np.all(pivot > 0.0):
                return None
            k, grad = k.T[rev], grad.T[rev]
            held_after = held_used.T[rev] > 0.5  # the active set the nodes ended with
            changed = not np.array_equal(held_after, held)  # a node changed its own
            held, at_low = held_after, at_low_used.T[rev] > 0.5
            below, above = k < low - 1e-12, k > high + 1e-12
            # held controls whose gradient says the optimum would move them back inside
            pulled_in = held & ~fixed & np.where(at_low, grad < 0.0, grad > 0.0)
            if not (below.any() or above.any() or pulled_in.any()):  # box_qp's answer: the KKT point
                self._active = (held & ~fixed, at_low & ~fixed)
                self._use_settling = attempt > 0 or changed
                return k, K.reshape(m, h, n).transpose(1, 0, 2)[rev], d_v.sum(axis=1)
            # free those and hold the crossed ones, in one pass
            held = (held & ~pulled_in) | below | above
            at_low = np.where(below, True, np.where(above, False, at_low))
            if fold is not self._settling:  # the bounds bind where they did not: let the nodes settle them
                fold = self._settling
                self._load(fold, A, B, quad, mu, low, high)
        self._active = None
        self._use_settling = True
        return None


def open_loop(problem: TrajectoryProblem, x0: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(xs, us): the controls clipped into the box and rolled out from x0 with no feedback."""
    us = np.clip(us, problem.lower, problem.upper)
    n_nodes, m = us.shape
    return problem.rollout(x0, np.zeros((n_nodes + 1, len(x0))), us, np.zeros((n_nodes, m)),
                           np.zeros((n_nodes, m, len(x0))), 0.0)


def ilqg(problem: TrajectoryProblem, x0: np.ndarray, us: np.ndarray, settings: ILQGSettings = ILQGSettings(),
         mu: float | None = None) -> ILQGResult:
    """Control-limited iLQG from the controls `us` (clipped into the box); `mu` overrides the
    settings' initial regularisation (a warm start)."""
    s = settings
    n_nodes, m = us.shape
    zeros_k = np.zeros((n_nodes, m))
    zeros_K = np.zeros((n_nodes, m, len(x0)))
    xs, us = open_loop(problem, x0, us)
    cost = problem.cost(xs, us)
    if not np.isfinite(cost):
        return ILQGResult(xs, us, zeros_k, zeros_K, cost, [cost], 0, False, 0.0, True)
    result = ILQGResult(xs, us, zeros_k, zeros_K, cost, [cost])
    mu = s.mu_init if mu is None else mu
    factor = 1.0
    k = None
    moved = True  # the trajectory changed since it was last linearised
    for iteration in range(1, s.max_iterations + 1):
        result.iterations = iteration
        if moved:
            A, B = problem.linearize(xs, us)
            quad = problem.quadratize(xs, us)
        fast = getattr(problem, "fast_backward", None)  # an optional compiled pass (CompiledBackwardPass)
        while True:  # the backward pass, with more regularisation until Q_uu is positive definite
            backward = None if fast is None else fast(A, B, quad, us, problem.lower, problem.upper, mu)
            if backward is None:
                backward = backward_pass(A, B, quad, us, problem.lower, problem.upper, mu, k)
            if backward is not None:
                break
            factor = max(factor * s.mu_factor, s.mu_factor)
            mu = max(s.mu_min, mu * factor)
            if mu > s.mu_max:
                result.failed, result.mu = True, mu
                return result
        k, K, dV = backward
        result.k, result.K = k, K
        # a small step is convergence only when it is not the regularisation that made it small
        if mu < 1e-5 and np.mean(np.max(np.abs(k) / (np.abs(us) + 1.0), axis=1)) < s.gradient_tolerance:
            result.converged = True
            break
        accepted = False
        for alpha in s.alphas:
            new_xs, new_us = problem.rollout(x0, xs, us, k, K, alpha)
            new_cost = problem.cost(new_xs, new_us)
            expected = -alpha * (dV[0] + alpha * dV[1])
            actual = cost - new_cost
            ratio = actual / expected if expected > 0 else np.sign(actual)
            if np.isfinite(new_cost) and ratio > s.accept_ratio:
                accepted = True
                break
        moved = accepted
        if accepted:
            factor = min(factor / s.mu_factor, 1.0 / s.mu_factor)
            mu = mu * factor if mu > s.mu_min else 0.0
            xs, us = new_xs, new_us
            improvement = cost - new_cost
            cost = new_cost
            result.xs, result.us, result.cost = xs, us, cost
            result.costs.append(cost)
            if improvement < s.tolerance * max(abs(cost), 1e-12):
                result.converged = True
                break
        else:
            factor = max(factor * s.mu_factor, s.mu_factor)
            mu = max(s.mu_min, mu * factor)
            if mu > s.mu_max:
                result.failed = True
                break
    result.mu = mu
    return result


@dataclass
class StepProblem:
    """A TrajectoryProblem from plain callables: `step(x, u) -> x_next`, `step_jacobians(x, u) ->
    (A, B)`, and a cost given by `running(x, u)`, `terminal(x)` and their `quadratize`. For tests and
    small problems; planners supply their own batched version."""

    step: Callable[[np.ndarray, np.ndarray], np.ndarray]
    step_jacobians: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    running: Callable[[np.ndarray, np.ndarray], float]
    terminal: Callable[[np.ndarray], float]
    quadratize_fn: Callable[[np.ndarray, np.ndarray], Quadratic]
    lower: np.ndarray
    upper: np.ndarray

    def linearize(self, xs: np.ndarray, us: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pairs = [self.step_jacobians(x, u) for x, u in zip(xs[:-1], us, strict=True)]
        return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])

    def quadratize(self, xs: np.ndarray, us: np.ndarray) -> Quadratic:
        return self.quadratize_fn(xs, us)

    def cost(self, xs: np.ndarray, us: np.ndarray) -> float:
        return float(sum(self.running(x, u) for x, u in zip(xs[:-1], us, strict=True)) + self.terminal(xs[-1]))

    def rollout(self, x0: np.ndarray, xs: np.ndarray, us: np.ndarray, k: np.ndarray, K: np.ndarray,
                alpha: float) -> tuple[np.ndarray, np.ndarray]:
        new_xs = np.zeros_like(xs)
        new_us = np.zeros_like(us)
        new_xs[0] = x0
        for t in range(len(us)):
            new_us[t] = np.clip(us[t] + alpha * k[t] + K[t] @ (new_xs[t] - xs[t]), self.lower[t], self.upper[t])
            new_xs[t + 1] = self.step(new_xs[t], new_us[t])
        return new_xs, new_us
