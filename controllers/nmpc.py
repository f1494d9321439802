"""`nmpc`: nonlinear MPC on single-rigid-body dynamics by real-time iteration (Rathod's seed).

A ForcePlanner on the stepping stack. The model is the CentroidalModel (controllers/centroidal.py):
12 states (Euler angles, CoM, angular velocity, CoM velocity, all world), the ground wrenches of
the feet as inputs, foot positions as parameters, one RK4 step per node (multiple shooting). The
cost is the seed's: tracking of the stack's reference and of the shared weight, plus (options)
a regulariser that keeps each force near the centre of its friction cone. Constraints: friction
pyramid, unilateral and bounded normal force, no force for a foot the gait has in the air, and
for flat feet the centre of pressure inside the sole (the same rows as convex MPC's QP).

Real-time iteration (Diehl et al. 2005): each call linearises the nonlinear dynamics once along
the previous solution shifted by the nodes elapsed since it (its first state replaced by the
measured one), and
solves that one Gauss-Newton QP with OSQP (controllers/mpc_qp.py, with the affine terms
c_k = f(x_k, u_k) - A_k x_k - B_k u_k). The exact A_k, B_k and f come from CasADi, all nodes in
one call. `iterate()` repeats the step on one request to convergence (SQP): the seed's SQPOpt.
A failed QP is counted and answered by the stack's fallback; the next call starts again from
the reference.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, replace
from typing import ClassVar

import casadi as ca
import numpy as np
from locobench.controllers.centroidal import N_CENTROIDAL, CentroidalModel, rot_zyx
from locobench.controllers.codegen import BufferedFunction, compiled
from locobench.controllers.lip import ZmpPlanner, ZmpPlannerConfig, lip_omega
from locobench.controllers.lip_zmp import plan_lip
from locobench.controllers.mpc_qp import ForceQP, ForceQPSettings, QPResult, shared_weight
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

REFERENCES = ("heuristic", "lip")


@dataclass(frozen=True)
class NMPCConfig(ForceQPSettings):
    """The nonlinear program and its RTI: ForceQPSettings' fields, convex MPC's where they mean the
    same, over 12 nodes (the fewest that hold a whole trot cycle and a stride ahead)."""

    OWNER: ClassVar[str] = "nmpc"
    horizon: int = 12
    codegen: bool = True  # the model's Jacobians as compiled C (controllers/codegen.py); False: CasADi's VM
    # a foot that lands again within the horizon lands a stride (v_des x gait period) on from where it
    # was, instead of back on its old spot (the seed's foot locations per node); False: feet fixed
    stride_feet: bool = True
    # "lip": the two-stage scheme of the seed - the CoM plan of the LIP/ZMP planner (controllers/lip.py,
    # as the quadruped's lip_dcm makes it) replaces the heuristic reference's x, y and their velocities
    reference: str = "heuristic"
    lip: ZmpPlannerConfig = ZmpPlannerConfig()
    # per m^2, the seed's mobility cost: each stance foot's offset from the CoM in the body frame
    # against its offset at home (the hip-to-foot vector, with its reference the home pose's); 0: off
    mobility: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        check(self.OWNER, "mobility", self.mobility, 0.0)
        if self.reference not in REFERENCES:
            raise ValueError(f"nmpc: reference must be one of {', '.join(REFERENCES)}, got {self.reference!r}")


@dataclass
class RTIStep:
    """One Gauss-Newton QP along a trajectory: its solution and how far the step moved it."""

    qp: QPResult
    states: np.ndarray  # (N + 1, 12): x_0 .. x_N of the solution (x_0 the measured state)
    inputs: np.ndarray  # (N, n_input)
    step_norm: float  # max |change| of the trajectory: states in SI units, inputs per robot weight


class NMPCPlanner:
    """RTI on the centroidal model (module docstring)."""

    name = "nmpc"

    def __init__(self, config: NMPCConfig, spec: RobotSpec):
        self.config = config
        self.period = self.step_dt = config.mpc_dt
        self.horizon = config.horizon
        # built here, not at reset: a first compile (controllers/codegen.py) takes seconds, not episode time
        params = RigidBodyParams.from_spec(spec)
        self.model, step = _centroidal(params.mass, tuple(params.inertia.ravel()), spec.n_legs,
                                       spec.foot_type == "flat", config.codegen)
        self._jacobians = BufferedFunction(step.map(config.horizon))  # every node in one call
        self._mobility = mobility_residual(spec).map(config.horizon) if config.mobility > 0 else None

    def reset(self, context: PlannerContext) -> None:
        cfg, spec = self.config, context.spec
        self.stats, self.per_foot, self.n_feet = context.stats, context.srb.per_foot, spec.n_legs
        params = context.srb.params
        self.weight = params.mass * GRAVITY
        qp_cfg = cfg.qp_config(spec, params.mass, self.per_foot)
        fn = self.model.step_jacobians_fn
        pattern = (np.array(ca.DM(fn.sparsity_out(1), 1)) != 0, np.array(ca.DM(fn.sparsity_out(2), 1)) != 0)
        weights = cfg.q_weights or context.profile.weights_for(self.name)
        block = np.arange(6) if self._mobility is not None else None  # the mobility term couples rpy and the CoM
        self._qp = ForceQP(qp_cfg, np.asarray(weights, dtype=np.float64), pattern=pattern, block=block)
        self._solution: tuple[np.ndarray, np.ndarray, float] | None = None  # x_0..x_N, u_0..u_{N-1}, time
        self._shift = 1
        com_height = spec.nominal_height + float(spec.com_offset_home[2])
        self._lip = ZmpPlanner(cfg.lip, spec.n_legs, lip_omega(com_height)) if cfg.reference == "lip" else None

    # ---- the RTI step -------------------------------------------------------------------------
    def _initial_guess(self, request: PlanRequest) -> tuple[np.ndarray, np.ndarray]:
        """The reference and the weight shared by the scheduled stance feet."""
        inputs = shared_weight(request.contact, self.weight, self.per_foot).reshape(self.horizon, -1)
        return request.x_ref[:, :N_CENTROIDAL].copy(), inputs

    def _linearisation_point(self, request: PlanRequest) -> tuple[np.ndarray, np.ndarray]:
        """x_0 .. x_{N-1} (the measured state first) and u_0 .. u_{N-1} to linearise about: the
        previous solution shifted by the nodes elapsed since it (none for a re-plan at a touch-down
        between scheduled ones; the last node repeated), or the initial guess."""
        x0, n = request.x0[:N_CENTROIDAL], self.horizon
        shift = None
        if self._solution is not None:
            shift = int(round((request.state.time - self._solution[2]) / self.step_dt))
        self._shift = 1 if shift is None else min(max(shift, 0), n)  # the QP's warm start moves as much
        if shift is None or not 0 <= shift < n:
            states, inputs = self.reference_point(request)
        else:
            sol_x, sol_u, _ = self._solution
            states = sol_x[np.minimum(np.arange(n) + shift, n)]
            inputs = sol_u[np.minimum(np.arange(n) + shift, n - 1)]
            states[:, 2] += 2 * np.pi * np.round((x0[2] - states[0, 2]) / (2 * np.pi))  # same yaw branch
            states[0] = x0
        air = ~np.repeat(request.contact, self.per_foot, axis=1)
        inputs = np.where(air, 0.0, inputs)  # feet the gait has in the air carry nothing
        return states, inputs

    def node_feet(self, request: PlanRequest) -> np.ndarray:
        """(N, n_feet, 3) foot positions at each node (PlanRequest.node_feet, strides per the config)."""
        return request.node_feet(self.horizon, self.config.stride_feet)

    def rti_step(self, request: PlanRequest, around: tuple[np.ndarray, np.ndarray] | None = None) -> RTIStep:
        """One Gauss-Newton QP about `around` ((N, 12) states x_0.., (N, n_input) inputs), or about
        the shifted previous solution."""
        cfg = self.config
        if around is None:
            xs, us = self._linearisation_point(request)
            warm_shift = self._shift
        else:  # another iterate of the same problem (SQP), or a given point: no shift
            (xs, us), warm_shift = around, 0
        feet = self.node_feet(request).reshape(cfg.horizon, -1).T  # (3 n_feet, N)
        f, a, b = self._jacobians(xs.T, us.T, feet, cfg.mpc_dt)
        f = f.T  # (N, 12): x_{k+1} of the nonlinear step from each node
        a = a.reshape(N_CENTROIDAL, cfg.horizon, N_CENTROIDAL).transpose(1, 0, 2)
        b = b.reshape(N_CENTROIDAL, cfg.horizon, -1).transpose(1, 0, 2)
        if not (np.isfinite(f).all() and np.isfinite(a).all() and np.isfinite(b).all()):
            raise PlanFailed("nmpc: the linearisation is not finite (the state or plan diverged)")
        affine = f - np.einsum("kij,kj->ki", a, xs) - np.einsum("kij,kj->ki", b, us)
        contact = request.contact.copy()
        contact[0] &= request.landed  # a foot still reaching for the ground carries nothing yet
        x0 = request.x0[:N_CENTROIDAL]
        x_lin = np.vstack([xs[1:], f[-1:]])  # x_1 .. x_N: x_N is the model's step from the last node
        state_cost = self._mobility_cost(x_lin, feet, contact) if self._mobility is not None else None
        result = self._qp.solve(a, b, x0, request.x_ref[:, :N_CENTROIDAL], contact, request.foot_yaw, affine,
                                state_cost, warm_shift, guess=None if around is None else (x_lin, us))
        if not result.ok:
            return RTIStep(result, xs, us, np.inf)
        states = np.vstack([x0, result.states])
        inputs = result.plan_inputs.reshape(cfg.horizon, -1)
        # x_1..x_N in SI units, inputs per robot weight (OSQP's accuracy on forces is ~1e-4 N)
        moved = max(np.abs(states[1:] - x_lin).max(), np.abs(inputs - us).max() / self.weight)
        return RTIStep(result, states, inputs, float(moved))

    def lip_reference(self, request: PlanRequest) -> np.ndarray:
        """The request's reference with the LIP/ZMP planner's CoM plan for x, y, vx, vy (the seed's
        two-stage scheme), interpolated to the nodes (beyond its horizon: on at the commanded
        velocity). A failed LIP plan is counted and leaves the heuristic reference."""
        pc = self.config.lip
        com, com_vel = request.x0[3:6], request.kin.com_velocity()
        _, lip, ok = plan_lip(self._lip, request, request.schedule(pc.dt, pc.horizon), com, com_vel)
        if not ok:
            self.stats.solver_failures += 1
            return request.x_ref
        t_lip = np.arange(pc.horizon + 1) * pc.dt
        lip = np.vstack([[com[0], com[1], com_vel[0], com_vel[1]], lip])
        t = np.arange(1, self.horizon + 1) * request.dt
        beyond = np.maximum(t - t_lip[-1], 0.0)
        x_ref = request.x_ref.copy()
        for col, j in ((3, 0), (4, 1), (9, 2), (10, 3)):
            x_ref[:, col] = np.interp(t, t_lip, lip[:, j])
        x_ref[:, 3] += beyond * request.v_des[0]
        x_ref[:, 4] += beyond * request.v_des[1]
        return x_ref

    def _mobility_cost(self, x_lin: np.ndarray, feet: np.ndarray, contact: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
        """The mobility term, Gauss-Newton about x_lin (x_1..x_N), as ForceQP's state_cost on
        x_1..x_N: w |r + J (x - x_lin)|^2 over the feet on the ground at each node (x_N takes the
        last node's feet and contact)."""
        h, w = self.horizon, self.config.mobility
        feet_k = np.hstack([feet[:, 1:], feet[:, -1:]])
        r, jac = self._mobility(x_lin.T, feet_k)
        r = r.full().T  # (N, 3 n_feet)
        jac = jac.full().reshape(3 * self.n_feet, h, N_CENTROIDAL).transpose(1, 0, 2)[:, :, :6]  # rpy, CoM only
        down = np.repeat(np.vstack([contact[1:], contact[-1:]]), 3, axis=1) * w  # (N, 3 n_feet)
        hess = 2 * np.einsum("kri,kr,krj->kij", jac, down, jac)
        g = np.zeros((h, N_CENTROIDAL))
        g[:, :6] = 2 * np.einsum("kri,kr->ki", jac, down * (r - np.einsum("kri,ki->kr", jac, x_lin[:, :6])))
        return hess, g

    def plan(self, request: PlanRequest) -> ForcePlan:
        t0 = time.perf_counter()
        if self._lip is not None:
            request = replace(request, x_ref=self.lip_reference(request))
        try:
            step = self.rti_step(request)
        except PlanFailed:
            self._solution = None  # start again from the reference
            raise
        self.stats.solve_ms.append((time.perf_counter() - t0) * 1e3)  # linearisation + QP: the whole RTI step
        self.stats.solver_iterations.append(step.qp.iterations)
        if not step.qp.ok:
            self._solution = None  # start again from the reference
            return ForcePlan(step.qp.inputs, False, step.qp.iterations)
        self._solution = (step.states, step.inputs, request.state.time)
        return ForcePlan(step.qp.inputs, True, step.qp.iterations)

    def reference_point(self, request: PlanRequest) -> tuple[np.ndarray, np.ndarray]:
        """The reference as a linearisation point: x_0 (measured), the reference's x_1 .. x_{N-1},
        and the weight shared by the scheduled stance feet (the seed's LTVOpt linearises here)."""
        states, inputs = self._initial_guess(request)
        return np.vstack([request.x0[:N_CENTROIDAL], states[:-1]]), inputs

    def defect(self, request: PlanRequest, step: RTIStep) -> float:
        """The solution's dynamic infeasibility: the largest gap between its next states and the
        nonlinear model's RK4 step from each node."""
        feet = self.node_feet(request).reshape(self.horizon, -1).T
        f = self._jacobians(step.states[:-1].T, step.inputs.T, feet, self.config.mpc_dt)[0].T
        return float(np.abs(f - step.states[1:]).max())

    def iterate(self, request: PlanRequest, max_steps: int = 50, tol: float | None = None,
                around: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[RTIStep, int, bool]:
        """Gauss-Newton SQP on one request to convergence (no shift), from `around` or the shifted
        previous solution: the seed's SQPOpt. Converged: a step moved the trajectory less than
        `tol` (default 10x the QP's tolerance, below which a step is OSQP's noise, and at least
        1e-5). Returns the last step, how many were taken, and whether it converged."""
        tol = max(1e-5, 10 * max(self.config.eps_abs, self.config.eps_rel)) if tol is None else tol
        xs, us = around if around is not None else self._linearisation_point(request)
        for k in range(1, max_steps + 1):
            step = self.rti_step(request, (xs, us))
            if not step.qp.ok:
                return step, k, False
            if step.step_norm < tol:
                return step, k, True
            xs, us = step.states[:-1], step.inputs
        return step, max_steps, False


@functools.lru_cache(maxsize=16)
def _centroidal(mass: float, inertia: tuple[float, ...], n_feet: int, wrench_feet: bool,
                codegen: bool) -> tuple[CentroidalModel, ca.Function]:
    """One centroidal model and its (compiled) step Jacobians per robot and process: building the
    model takes 0.06 s and generating its C source (to find the cached library) 0.14 s, and a sweep
    makes a controller per episode. Both are immutable, so planners share them."""
    model = CentroidalModel(RigidBodyParams(mass, np.array(inertia).reshape(3, 3)), n_feet, wrench_feet=wrench_feet)
    return model, compiled(model.step_jacobians_fn) if codegen else model.step_jacobians_fn


def mobility_residual(spec: RobotSpec) -> ca.Function:
    """(x (12), feet (3 n_feet)) -> (r, dr/dx): each foot's offset from the CoM in the body frame,
    R(rpy)^T (p_i - c), minus that offset at home."""
    x = ca.SX.sym("x", N_CENTROIDAL)
    feet = ca.SX.sym("feet", 3 * spec.n_legs)
    rot = rot_zyx(x[0:3])
    home = spec.foot_pos_home - spec.com_offset_home  # (n_feet, 3), base frame
    r = ca.vertcat(*[rot.T @ (feet[3 * i : 3 * i + 3] - x[3:6]) - ca.DM(home[i]) for i in range(spec.n_legs)])
    return ca.Function("mobility_residual", [x, feet], [r, ca.jacobian(r, x)], ["x", "feet"], ["r", "J"])


def nmpc(spec: RobotSpec, config: NMPCConfig | None = None, stepping: SteppingConfig | None = None,
         **options) -> SteppingStack:
    """NMPC on the stepping stack; options are either config's fields (or `profile`)."""
    return make_stepping_controller(spec, NMPCPlanner, NMPCConfig, options, "nmpc", stepping, config)
