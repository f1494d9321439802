"""`ilqg`: iLQG MPC on single-rigid-body dynamics (the bounding seed), a planner on the stepping stack.

The model is NMPC's CentroidalModel (controllers/centroidal.py): 12 states, one RK4 step per node,
the feet where the stack plans them (a stride on at each later landing). The solver is
control-limited iLQG (controllers/ilqg_solver.py: box-QP backward pass, Levenberg-Marquardt
regularisation, line search), warm-started from the previous solution shifted by the nodes
elapsed, a few iterations per plan.

**Every force constraint is a box.** iLQG handles bounds on its controls, not general
inequalities, so each foot's input is written in coordinates where the friction pyramid, the
unilateral and bounded normal force and (flat feet) the centre of pressure and torsion limits
are bounds:

    v = (rho_x, rho_y, s[, c_x, c_y, c_z]),  fz = s m g,  fx = rho_x fz,  fy = rho_y fz,
    sole-frame moments (c_x fz, c_y fz), torsion c_z fz, turned by the sole's yaw into the world,

with |rho| <= mu, 0 <= s <= fz_max (0 for a foot the gait has in the air, or that has not landed
yet), |c_x| <= half width, |c_y| <= half length, |c_z| <= torsion_mu: the same region as convex
MPC's and NMPC's rows. The dynamics in v are exact (CasADi differentiates through the map); the
force cost is Gauss-Newton through it.

**Cost** (the seed's x~'Q x~ + u~'R u~): the stack's reference with the robot profile's state
weights, r |u - u_ref|^2 on the forces, and friction_centring |rho|^2 (which also keeps Q_uu
positive definite for feet in the air). u_ref is the seed's heuristic, vertical impulse scaling
(its eq. 18): each stance foot carries m g T_p / (n_feet T_s) = m g / (n_feet duty) upward plus
its share of the centripetal force m (w x v_des) of a commanded turn (the seed writes the turn's
force along the heading; perpendicular to the velocity is what turns). The heuristic is also the
first guess for a foot that has no previous solution to start from.

**Feedback.** The plan carries the first node's gains, K_u = (du/dv) K_0, and the predicted next
state: between plans the stack applies u + K_u (x - x_pred(t)) (MuJoCo MPC's iLQG policy does
the same with its time-varying gains), clipped to the friction pyramid and normal-force bound.

**Footholds** (`footholds=true`, the seed's u = [r, f]): each landing within the horizon may move by
delta from the stack's foothold (a box of +-foothold_box per axis: the seed's leg-reach bound as a
box, about a foothold that already sits under the hip), at foothold_weight |delta|^2. The feet's
offsets join the state (2 per foot): a foot landing at node k stands at its foothold plus delta_k,
and keeps that offset until it lands again; delta is a control bounded to 0 at nodes where the foot
does not land. The plan hands each swinging foot's first-landing delta to the stack
(ForcePlan.foothold_offsets), which swings the foot there.

A plan whose regularisation ran away, or that is not finite, raises PlanFailed: the stack counts
it and falls back to the shared weight; the next plan starts from the heuristic.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np
from locobench.controllers.centroidal import N_CENTROIDAL, CentroidalModel
from locobench.controllers.centroidal_nlp import CentroidalNLP
from locobench.controllers.codegen import BufferedFunction, compiled
from locobench.controllers.ilqg_solver import (
    CompiledBackwardPass,
    ILQGSettings,
    Quadratic,
    Structure,
    ilqg,
    open_loop,
)
from locobench.controllers.mpc_qp import PlannerSettings
from locobench.controllers.options import check
from locobench.controllers.srb import GRAVITY, RigidBodyParams
from locobench.controllers.stepping import (
    ForcePlan,
    PlanFailed,
    PlannerContext,
    PlanRequest,
    SteppingConfig,
    SteppingStack,
    make_stepping_controller,
)
from locobench.envs.robots import RobotSpec

SOLVERS = ("ilqg", "ipopt")


@dataclass(frozen=True)
class ILQGConfig(PlannerSettings):
    """PlannerSettings' fields (NMPC's horizon; friction_centring weighs the ratios of the box
    coordinates, rho and c, squared) and iLQG's own."""

    OWNER: ClassVar[str] = "ilqg"
    horizon: int = 12
    friction_centring: float = 1e-3  # also keeps Q_uu positive definite for feet in the air: > 0
    torsion_mu: float = 0.02  # m: |m_z| <= torsion_mu fz (flat feet)
    # per plan; the warm start does the rest (3 tracked the same at 1.6x the time, biped vx 0.3 and quadruped 1 m/s)
    max_iterations: int = 2
    tolerance: float = 1e-4  # relative cost change at which a plan has converged
    feedback: bool = True  # hand the first node's gains to the stack (False: a zero-order hold of forces)
    stride_feet: bool = True  # as NMPC's
    codegen: bool = True  # compiled C for the model's functions (controllers/codegen.py)
    # "ipopt": the same problem solved to convergence by IPOPT each plan (controllers/centroidal_nlp.py),
    # no feedback gains: the seed's SQP comparison, in the loop
    solver: str = "ilqg"
    # footholds as decision variables (the seed's u = [r, f]): each landing within the horizon moves by
    # delta from the stack's foothold, |delta_x|, |delta_y| <= foothold_box, at foothold_weight |delta|^2
    footholds: bool = False
    foothold_box: float = 0.08  # m per axis about the stack's foothold: the seed's leg-reach bound (its eq. 13)
    foothold_weight: float = 3.5  # per m^2: the seed's R_r / Q_z (35000 / 500000) times our z weight (50)

    def __post_init__(self) -> None:
        super().__post_init__()
        o = self.OWNER
        if self.solver not in SOLVERS:
            raise ValueError(f"ilqg: solver must be one of {', '.join(SOLVERS)}, got {self.solver!r}")
        check(o, "horizon", self.horizon, 2, 200, whole=True)
        check(o, "friction_centring", self.friction_centring, 0.0, low_open=True)
        check(o, "torsion_mu", self.torsion_mu, 0.0, 1.0)
        check(o, "max_iterations", self.max_iterations, 1, 1000, whole=True)
        check(o, "tolerance", self.tolerance, 0.0)
        check(o, "foothold_box", self.foothold_box, 0.0, 0.5)
        check(o, "foothold_weight", self.foothold_weight, 0.0)


class BoxInputs:
    """The box coordinates v of the foot inputs u (module docstring): the map u = g(v, sole yaw) in
    CasADi, and each foot's bounds."""

    def __init__(self, n_feet: int, per_foot: int, weight: float):
        self.n_feet, self.per_foot, self.weight = n_feet, per_foot, weight
        self.n_input = n_feet * per_foot

    def forces(self, v: ca.SX, yaw: ca.SX) -> ca.SX:
        parts = []
        for i in range(self.n_feet):
            vi = v[i * self.per_foot : (i + 1) * self.per_foot]
            fz = self.weight * vi[2]
            parts += [vi[0] * fz, vi[1] * fz, fz]
            if self.per_foot == 6:
                c, s = ca.cos(yaw[i]), ca.sin(yaw[i])
                mx_sole, my_sole = vi[3] * fz, vi[4] * fz
                parts += [c * mx_sole - s * my_sole, s * mx_sole + c * my_sole, vi[5] * fz]
        return ca.vertcat(*parts)

    def bounds(self, contact: np.ndarray, mu: float, fz_max: float, sole: tuple[float, float],
               torsion_mu: float) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper), each (N, n_input), for a (N, n_feet) contact table; fz_max in m g."""
        per = [mu, mu, fz_max] + ([sole[1], sole[0], torsion_mu] if self.per_foot == 6 else [])
        upper = np.tile(np.array(per), (*contact.shape, 1))
        lower = -upper
        lower[..., 2] = 0.0
        upper[..., 2] = np.where(contact, fz_max, 0.0)
        n = contact.shape[0]
        return lower.reshape(n, -1), upper.reshape(n, -1)

    def of_forces(self, u: np.ndarray, yaw: np.ndarray) -> np.ndarray:
        """v for forces u (N, n_input) where fz > 0 (ratios 0 where a foot carries nothing)."""
        u = u.reshape(len(u), self.n_feet, self.per_foot)
        v = np.zeros_like(u)
        fz = u[..., 2]
        safe = np.where(fz > 1e-9, fz, 1.0)
        v[..., 2] = fz / self.weight
        v[..., 0] = np.where(fz > 1e-9, u[..., 0] / safe, 0.0)
        v[..., 1] = np.where(fz > 1e-9, u[..., 1] / safe, 0.0)
        if self.per_foot == 6:
            c, s = np.cos(yaw), np.sin(yaw)
            mx_sole = c * u[..., 3] + s * u[..., 4]
            my_sole = -s * u[..., 3] + c * u[..., 4]
            v[..., 3] = np.where(fz > 1e-9, mx_sole / safe, 0.0)
            v[..., 4] = np.where(fz > 1e-9, my_sole / safe, 0.0)
            v[..., 5] = np.where(fz > 1e-9, u[..., 5] / safe, 0.0)
        return v.reshape(len(u), -1)


@dataclass(frozen=True)
class PlanFunctions:
    """A robot's model, its box inputs and the plan's node functions (compiled where possible), with
    w the controls and x the state iLQG sees:
    - node(x, w, feet, yaw[, land], dt) -> (x+, A, B);
    - inputs(w, yaw) -> (u, du/dw), the foot forces;
    - closed(x^, x, w, k, K, lower, upper, feet, yaw[, land], alpha, dt, x_ref+, u_ref, ratio, q, r)
      -> (x^+, w^, cost): one node of the clamped closed-loop forward pass, and its cost
      q |x^+ - x_ref+|^2 + r |u(w^) - u_ref|^2 + ratio |w^|^2 (CentroidalTrajectory.cost per node);
    - force_cost(w, yaw, u_ref, ratio, r) -> (l_w, l_ww): that cost's Gauss-Newton derivatives in w;
    - step(x, w, u, feet, land, dt) -> x+ with the forces u of w given, symbolic (for the NLP, whose
      cost has them already: one expression for both keeps IPOPT's derivatives as they were).
    Without footholds, x is the 12 centroidal states and w the box coordinates v. With them, x also
    holds each foot's offset from the stack's foothold (2 per foot), w each foot's new offset delta
    (2 per foot), and `land` (1 where a foot lands at the node) selects which: a landing foot stands
    at its foothold plus delta, which the state keeps until its next landing."""

    model: CentroidalModel
    box: BoxInputs
    node: ca.Function
    inputs: ca.Function
    closed: ca.Function
    force_cost: ca.Function
    step: ca.Function
    n_state: int
    n_control: int
    footholds: bool
    structure: Structure  # what the backward pass can skip: A and B as the node's Jacobians, the cost's as quadratize's


@functools.lru_cache(maxsize=16)
def _functions(mass: float, inertia: tuple[float, ...], n_feet: int, flat: bool, codegen: bool,
               footholds: bool = False) -> PlanFunctions:
    """PlanFunctions per robot and process."""
    model = CentroidalModel(RigidBodyParams(mass, np.array(inertia).reshape(3, 3)), n_feet, wrench_feet=flat)
    box = BoxInputs(n_feet, model.per_foot, mass * GRAVITY)
    n = N_CENTROIDAL + (2 * n_feet if footholds else 0)
    m = box.n_input + (2 * n_feet if footholds else 0)
    x, xh = ca.SX.sym("x", n), ca.SX.sym("xh", n)
    v, k = ca.SX.sym("v", m), ca.SX.sym("k", m)
    gains = ca.SX.sym("K", m * n)
    lower, upper = ca.SX.sym("lower", m), ca.SX.sym("upper", m)
    feet, yaw = ca.SX.sym("feet", 3 * n_feet), ca.SX.sym("yaw", n_feet)
    land = ca.SX.sym("land", n_feet)
    dt, alpha = ca.SX.sym("dt"), ca.SX.sym("alpha")

    def step(x: ca.SX, w: ca.SX, u: ca.SX | None = None) -> ca.SX:
        """The node's step; u the forces of w, given where the caller has them already."""
        u = box.forces(w[: box.n_input], yaw) if u is None else u
        if not footholds:
            return model.step_fn(x, u, feet, dt)
        delta, kept = w[box.n_input :], x[N_CENTROIDAL:]
        offsets = [land[i] * delta[2 * i : 2 * i + 2] + (1 - land[i]) * kept[2 * i : 2 * i + 2] for i in range(n_feet)]
        moved = ca.vertcat(*[feet[3 * i : 3 * i + 3] + ca.vertcat(offsets[i], 0) for i in range(n_feet)])
        return ca.vertcat(model.step_fn(x[:N_CENTROIDAL], u, moved, dt), *offsets)

    params = [feet, yaw, land, dt] if footholds else [feet, yaw, dt]
    suffix = "_footholds" if footholds else ""  # one compiled library per variant
    x_next = step(x, v)
    node = ca.Function("ilqg_node" + suffix, [x, v, *params],
                       [x_next, ca.jacobian(x_next, x), ca.jacobian(x_next, v)])
    u = box.forces(v[: box.n_input], yaw)
    inputs = ca.Function("ilqg_inputs" + suffix, [v, yaw], [u, ca.jacobian(u, v)])
    # the cost's terms (CentroidalTrajectory.cost): state weights q, force weight r, the ratios' weights
    x_ref, u_ref = ca.SX.sym("x_ref", n), ca.SX.sym("u_ref", box.n_input)
    ratio, q, r = ca.SX.sym("ratio", m), ca.SX.sym("q", n), ca.SX.sym("r")
    vh = ca.fmin(ca.fmax(v + alpha * k + ca.reshape(gains, m, n) @ (xh - x), lower), upper)
    xh_next = step(xh, vh)
    cost = (ca.dot(q, (xh_next - x_ref) ** 2) + r * ca.sumsqr(box.forces(vh[: box.n_input], yaw) - u_ref)
            + ca.dot(ratio, vh**2))
    closed = ca.Function("ilqg_closed" + suffix, [xh, x, v, k, gains, lower, upper, *params[:-1], alpha, dt,
                                                  x_ref, u_ref, ratio, q, r], [xh_next, vh, cost])
    u_of_v = ca.jacobian(u, v)
    force_cost = ca.Function("ilqg_force_cost" + suffix, [v, yaw, u_ref, ratio, r],
                             [2.0 * r * (u_of_v.T @ (u - u_ref)) + 2.0 * ratio * v,
                              2.0 * r * (u_of_v.T @ u_of_v) + ca.diag(2.0 * ratio)])
    forces = ca.SX.sym("u", box.n_input)
    symbolic = ca.Function("ilqg_step", [x, v, forces, feet, land, dt], [step(x, v, forces)])
    structure = _cost_structure(node, inputs, n, m)
    if codegen:
        node, inputs, closed, force_cost = compiled(node), compiled(inputs), compiled(closed), compiled(force_cost)
    return PlanFunctions(model, box, node, inputs, closed, force_cost, symbolic, n, m, footholds, structure)


def _cost_structure(node: ca.Function, inputs: ca.Function, n: int, m: int) -> Structure:
    """Where the plan's derivatives can be nonzero: A and B where the node's Jacobians are
    (structurally), l_xx diagonal (the state weights), l_uu = 2 r g'g + diagonal (g = du/dw, one
    block per foot) and no l_ux (CentroidalTrajectory.quadratize)."""

    def pattern(sp: ca.Sparsity) -> np.ndarray:
        return np.array(ca.DM(sp, 1)) != 0

    g = pattern(inputs.sparsity_out(1)).astype(np.float64)
    return Structure.of(pattern(node.sparsity_out(1)), pattern(node.sparsity_out(2)), np.eye(n, dtype=bool),
                        ((g.T @ g) != 0) | np.eye(m, dtype=bool), np.zeros((m, n), dtype=bool))


class CentroidalTrajectory:
    """One plan's problem for ilqg(): the request's nodes, reference, heuristic and boxes, its
    functions evaluated over all nodes per call (TrajectoryProblem). With footholds, `land` (n_feet,
    N) marks each landing within the horizon (its offset delta free within the foothold box there,
    0 elsewhere), and the offsets' state has no reference and no weight (delta's cost is on w)."""

    def __init__(self, planner: ILQGPlanner, request: PlanRequest, contact: np.ndarray, u_ref: np.ndarray):
        cfg, n = planner.config, planner.horizon
        f = planner.functions
        self.p = planner
        self.feet = request.node_feet(n, cfg.stride_feet).reshape(n, -1).T  # (3 n_feet, N)
        self.yaw = np.tile(request.foot_yaw[:, None], (1, n))  # (n_feet, N)
        x_ref = np.vstack([request.x0[:N_CENTROIDAL], request.x_ref[:, :N_CENTROIDAL]])  # nodes 0..N
        self.u_ref = u_ref
        lower, upper = planner.box.bounds(contact, cfg.mu, cfg.fz_max, planner.sole, cfg.torsion_mu)
        ratio = np.tile(planner.ratio_mask, n).reshape(n, -1) * cfg.friction_centring
        self.dt = np.full(n, cfg.mpc_dt)
        self.params: tuple[np.ndarray, ...] = (self.feet, self.yaw)  # the node functions' parameters before dt
        self.land = np.zeros((n, planner.box.n_feet), dtype=bool)  # without footholds no landing moves
        if f.footholds:
            schedule = request.contact[:n]
            self.land[1:] = schedule[1:] & ~schedule[:-1]  # a landing at node k: its foot stands at feet + delta from k
            reach = np.repeat(np.where(self.land, cfg.foothold_box, 0.0), 2, axis=1)
            lower, upper = np.hstack([lower, -reach]), np.hstack([upper, reach])
            ratio = np.hstack([ratio, np.full((n, 2 * planner.box.n_feet), cfg.foothold_weight)])
            x_ref = np.hstack([x_ref, np.zeros((n + 1, f.n_state - N_CENTROIDAL))])
            self.params = (self.feet, self.yaw, self.land.T.astype(np.float64))
        self.x_ref, self.lower, self.upper, self.ratio = x_ref, lower, upper, ratio
        self.weights = planner.state_weights
        # the cost's per-node terms, as the compiled rollout and force cost take them (nodes as columns)
        self._cost_terms = (x_ref[1:].T, u_ref.T, ratio.T, np.tile(self.weights[:, None], (1, n)),
                            cfg.r_weight)
        self._rolled: tuple[np.ndarray, np.ndarray, float] | None = None  # the last rollout and its cost
        self.swinging = ~request.contact[0]
        self.fast_backward = planner.backward  # ilqg() tries it first; box QPs where a bound binds

    def inputs(self, vs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u (N, n_u), du/dw (N, n_u, m)) along vs (N, m): the foot forces and their Jacobian."""
        u, g = self.p.inputs(vs.T, self.yaw)
        n_u, m = len(u), vs.shape[1]
        return u.T, g.reshape(n_u, len(vs), m).transpose(1, 0, 2)

    def linearize(self, xs: np.ndarray, vs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        (n, m), nx = vs.shape, xs.shape[1]
        _, a, b = self.p.node(xs[:-1].T, vs.T, *self.params, self.dt)
        return a.reshape(nx, n, nx).transpose(1, 0, 2), b.reshape(nx, n, m).transpose(1, 0, 2)

    def quadratize(self, xs: np.ndarray, vs: np.ndarray) -> Quadratic:
        """The cost's derivatives: the state's from its weights, the forces' Gauss-Newton (compiled)."""
        (n, m), nx = vs.shape, xs.shape[1]
        _, u_ref, ratio, _, r = self._cost_terms
        lu, luu = self.p.force_cost(vs.T, self.yaw, u_ref, ratio, r)
        lx = 2.0 * self.weights * (xs - self.x_ref)
        lx[0] = 0.0  # x_0 is measured: its cost is a constant
        lxx = np.zeros((n + 1, nx, nx))
        lxx[1:] = np.diag(2.0 * self.weights)
        return Quadratic(lx, lxx, lu.T, luu.reshape(m, n, m).transpose(1, 0, 2), np.zeros((n, m, nx)))

    def cost(self, xs: np.ndarray, vs: np.ndarray) -> float:
        """q |x - x_ref|^2 + r |u - u_ref|^2 + ratio |w|^2 over the nodes: the rollout's own sum for
        the trajectory it just returned, else computed here."""
        if self._rolled is not None and xs is self._rolled[0] and vs is self._rolled[1]:
            return self._rolled[2]
        u, _ = self.inputs(vs)
        dx = xs[1:] - self.x_ref[1:]
        with np.errstate(over="ignore", invalid="ignore"):  # a diverged line-search trial: inf, and rejected
            return float(np.sum(self.weights * dx * dx) + self.p.config.r_weight * np.sum((u - self.u_ref) ** 2)
                         + np.sum(self.ratio * vs * vs))

    def rollout(self, x0: np.ndarray, xs: np.ndarray, vs: np.ndarray, k: np.ndarray, K: np.ndarray,
                alpha: float) -> tuple[np.ndarray, np.ndarray]:
        n, m = vs.shape
        gains = K.transpose(0, 2, 1).reshape(n, -1).T  # column-major K_t per node, as CasADi reshapes
        x_next, v, cost = self.p.closed(x0, xs[:-1].T, vs.T, k.T, gains, self.lower.T, self.upper.T, *self.params,
                                        np.full(n, alpha), self.dt, *self._cost_terms)
        new_xs, new_vs = np.vstack([x0, x_next.T]), v.T
        self._rolled = (new_xs, new_vs, float(cost.sum()))  # inf or NaN for a diverged trial: rejected
        return new_xs, new_vs

    def start(self, x0: np.ndarray) -> np.ndarray:
        """iLQG's x_0: the centroidal state, and (footholds) no offset yet."""
        return np.concatenate([x0[:N_CENTROIDAL], np.zeros(self.x_ref.shape[1] - N_CENTROIDAL)])

    def deltas(self, vs: np.ndarray) -> np.ndarray:
        """(N, n_feet, 2) the footholds' deltas of controls vs (footholds only)."""
        return vs[:, self.p.box.n_input :].reshape(len(vs), self.p.box.n_feet, 2)

    def offsets(self, vs: np.ndarray) -> np.ndarray:
        """(n_feet, 2) each swinging foot's delta at its first landing within the horizon (0 for the
        others, and without footholds)."""
        n_feet = self.p.box.n_feet
        out = np.zeros((n_feet, 2))
        if not self.p.functions.footholds:
            return out
        delta = self.deltas(vs)
        for i in range(n_feet):
            nodes = np.flatnonzero(self.land[:, i])
            if len(nodes) and self.swinging[i]:
                out[i] = delta[nodes[0], i]
        return out


class ILQGPlanner:
    """iLQG on the centroidal model (module docstring)."""

    name = "ilqg"

    def __init__(self, config: ILQGConfig, spec: RobotSpec):
        self.config = config
        self.period = self.step_dt = config.mpc_dt
        self.horizon = config.horizon
        params = RigidBodyParams.from_spec(spec)
        flat = spec.foot_type == "flat"
        f = self.functions = _functions(params.mass, tuple(params.inertia.ravel()), spec.n_legs, flat,
                                        config.codegen, config.footholds)
        self.model, self.box = f.model, f.box
        self.node = BufferedFunction(f.node.map(config.horizon))
        self.inputs = BufferedFunction(f.inputs.map(config.horizon))
        self.closed = BufferedFunction(f.closed.mapaccum(config.horizon))
        self.force_cost = BufferedFunction(f.force_cost.map(config.horizon))
        self.backward = CompiledBackwardPass(f.n_state, f.n_control, config.horizon, config.codegen,
                                             structure=f.structure)
        half = spec.foot_size[0] if flat else np.zeros(3)
        self.sole = (float(half[0]), float(half[1]))  # half length, half width
        per = self.box.per_foot
        self.ratio_mask = np.tile(np.array([1.0, 1.0, 0.0, 1.0, 1.0, 1.0][:per]), spec.n_legs)
        self.settings = ILQGSettings(max_iterations=config.max_iterations, tolerance=config.tolerance)

    def reset(self, context: PlannerContext) -> None:
        self.stats, self.spec = context.stats, context.spec
        self.weights = np.asarray(self.config.q_weights or context.profile.weights_for(self.name), dtype=np.float64)
        # iLQG's state: the centroidal one, and (footholds) the feet's offsets, which carry no weight
        self.state_weights = np.concatenate([self.weights, np.zeros(self.functions.n_state - N_CENTROIDAL)])
        self._solution: tuple[np.ndarray, float] | None = None  # v_0..v_{N-1} and its time
        self._mu: float | None = None
        self._nlp: CentroidalNLP | None = None  # built at the first plan with solver=ipopt
        self.last = None  # the last ILQGResult (for benchmarks and tests)
        self.backward.forget()

    # ---- the heuristic --------------------------------------------------------------------------
    def heuristic_forces(self, request: PlanRequest, contact: np.ndarray) -> np.ndarray:
        """(N, n_input) u_ref: vertical impulse scaling plus the commanded turn's centripetal force,
        per stance foot (module docstring)."""
        n_feet, per = self.box.n_feet, self.box.per_foot
        m = self.box.weight / GRAVITY
        share = 1.0 / (n_feet * request.gait_duty)  # T_p / (n_feet T_s)
        turn = request.command.yaw_rate
        centripetal = m * np.array([-turn * request.v_des[1], turn * request.v_des[0], GRAVITY])
        u = np.zeros((len(contact), n_feet, per))
        u[..., :3] = contact[..., None] * (share * centripetal)
        return u.reshape(len(contact), -1)

    def controls(self, v: np.ndarray) -> np.ndarray:
        """iLQG's controls (N, n_control) for box coordinates v (N, n_input): with footholds, each at
        the stack's (delta 0)."""
        extra = self.functions.n_control - self.box.n_input
        return np.hstack([v, np.zeros((len(v), extra))]) if extra else v

    def _first_guess(self, request: PlanRequest, u_ref: np.ndarray) -> np.ndarray:
        """The previous solution shifted by the nodes elapsed (its last node repeated); the heuristic
        for feet that carried nothing there. Footholds start at the stack's (delta 0), or shifted."""
        v_ref = self.controls(self.box.of_forces(u_ref, request.foot_yaw))
        if self._solution is None:
            self.backward.forget()
            return v_ref
        v_prev, t_prev = self._solution
        shift = int(round((request.state.time - t_prev) / self.step_dt))
        if not 0 <= shift < self.horizon:
            self.backward.forget()
            return v_ref
        self.backward.shift(shift)  # the active set moves with the controls
        v = v_prev[np.minimum(np.arange(self.horizon) + shift, self.horizon - 1)].copy()
        per, n_input = self.box.per_foot, self.box.n_input
        empty = np.repeat(v[:, :n_input].reshape(self.horizon, -1, per)[..., 2] <= 1e-9, per, axis=1)
        v[:, :n_input] = np.where(empty, v_ref[:, :n_input], v[:, :n_input])
        return v

    # ---- ForcePlanner -------------------------------------------------------------------------
    def trajectory(self, request: PlanRequest) -> CentroidalTrajectory:
        """The request's problem: its schedule (a foot still reaching for the ground carries nothing
        yet), the heuristic forces, the boxes."""
        contact = request.contact.copy()
        contact[0] &= request.landed
        return CentroidalTrajectory(self, request, contact, self.heuristic_forces(request, contact))

    def plan(self, request: PlanRequest) -> ForcePlan:
        t0 = time.perf_counter()
        cfg = self.config
        problem = self.trajectory(request)
        x0 = problem.start(request.x0)
        if cfg.solver == "ipopt":
            return self._plan_ipopt(request, problem, x0, t0)
        result = ilqg(problem, x0, self._first_guess(request, problem.u_ref), self.settings, mu=self._mu)
        self.last = result
        self.stats.solver_iterations.append(result.iterations)
        if result.failed or not (np.isfinite(result.cost) and np.isfinite(result.us).all()):
            self._solution, self._mu = None, None
            self.stats.solve_ms.append((time.perf_counter() - t0) * 1e3)
            raise PlanFailed(f"ilqg: no improving step (regularisation {result.mu:.3g}, cost {result.cost:.4g})")
        self._solution, self._mu = (result.us, request.state.time), result.mu
        u, g = problem.inputs(result.us)
        forces = u[0].reshape(self.box.n_feet, self.box.per_foot)
        plan = ForcePlan(forces, True, result.iterations)
        if self.functions.footholds:
            plan.foothold_offsets = problem.offsets(result.us)
        if cfg.feedback:
            # K_0 comes from the last backward pass, about the trajectory before its accepted step
            # (as in any iLQG policy); du/dv and x_pred are the new trajectory's. The feet's offsets
            # are 0 at x_0 and between plans: their columns act on nothing
            gains = np.zeros((self.box.n_input, N_CENTROIDAL + 1))  # the SRB state's 13th entry (gravity) is fixed
            gains[:, :N_CENTROIDAL] = (g[0] @ result.K[0])[:, :N_CENTROIDAL]
            plan.gains, plan.x_pred = gains, np.append(result.xs[1, :N_CENTROIDAL], -GRAVITY)
            plan.mu, plan.fz_max, plan.torsion_mu = cfg.mu, cfg.fz_max * self.box.weight, cfg.torsion_mu
        self.stats.solve_ms.append((time.perf_counter() - t0) * 1e3)
        return plan

    def _plan_ipopt(self, request: PlanRequest, problem: CentroidalTrajectory, x0: np.ndarray, t0: float) -> ForcePlan:
        """The same problem to convergence by IPOPT, from the same first guess; a zero-order hold."""
        cfg = self.config
        f = self.functions
        if self._nlp is None:
            self._nlp = CentroidalNLP(f.step, self.box.forces, self.box.n_feet, f.n_control, self.horizon,
                                      self.state_weights, cfg.r_weight)
        xs, vs = open_loop(problem, x0, self._first_guess(request, problem.u_ref))
        sol = self._nlp.solve(x0, problem.x_ref[1:], problem.u_ref, problem.feet, problem.yaw, problem.land.T,
                              problem.ratio, cfg.mpc_dt, problem.lower, problem.upper, (xs[1:], vs))
        self.last = sol
        self.stats.solver_iterations.append(sol.iterations)
        self.stats.solve_ms.append((time.perf_counter() - t0) * 1e3)
        if not (sol.ok and np.isfinite(sol.vs).all()):
            self._solution = None
            raise PlanFailed(f"ilqg (ipopt): {sol.status}")
        self._solution = (sol.vs, request.state.time)
        u, _ = problem.inputs(sol.vs)
        plan = ForcePlan(u[0].reshape(self.box.n_feet, self.box.per_foot), True, sol.iterations)
        if f.footholds:
            plan.foothold_offsets = problem.offsets(sol.vs)
        return plan


def ilqg_controller(spec: RobotSpec, config: ILQGConfig | None = None, stepping: SteppingConfig | None = None,
                    **options) -> SteppingStack:
    """iLQG on the stepping stack; options are either config's fields (or `profile`)."""
    return make_stepping_controller(spec, ILQGPlanner, ILQGConfig, options, "ilqg", stepping, config)
