"""`nmpc`: nonlinear MPC on single-rigid-body dynamics by real-time iteration (Rathod's seed).

A ForcePlanner on the stepping stack. The model is the CentroidalModel (controllers/centroidal.py):
12 states (Euler angles, CoM, angular velocity, CoM velocity, all world), the ground wrenches of
the feet as inputs, foot positions as parameters, one RK4 step per node (multiple shooting). The
cost is the seed's: tracking of the stack's reference and of the shared weight, plus (options)
a regulariser that keeps each force near the centre of its friction cone. Constraints: friction
pyramid, unilateral and bounded normal force, no force for a foot the gait has in the air, and
for flat feet the centre of pressure inside the sole (the same rows as convex MPC's QP).

Real-time iteration (Diehl et al. 2005): each call linearises the nonlinear dynamics once along
the previous solution shifted by one node (its first state replaced by the measured one), and
solves that one Gauss-Newton QP with OSQP (controllers/mpc_qp.py, with the affine terms
c_k = f(x_k, u_k) - A_k x_k - B_k u_k). The exact A_k, B_k and f come from CasADi, all nodes in
one call. `iterate()` repeats the step on one request to convergence (SQP): the seed's SQPOpt.
A failed QP is counted and answered by the stack's fallback; the next call starts again from
the reference.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import casadi as ca
import numpy as np
from locobench.controllers.centroidal import N_CENTROIDAL, CentroidalModel
from locobench.controllers.codegen import compiled
from locobench.controllers.mpc_qp import ForceQP, ForceQPSettings, QPResult
from locobench.controllers.srb import GRAVITY, RigidBodyParams
from locobench.controllers.stepping import (
    ForcePlan,
    PlannerContext,
    PlanRequest,
    SteppingConfig,
    SteppingStack,
    make_stepping_controller,
)
from locobench.envs.robots import RobotSpec


@dataclass(frozen=True)
class NMPCConfig(ForceQPSettings):
    """The nonlinear program and its RTI: ForceQPSettings' fields, convex MPC's where they mean the
    same, over 12 nodes (the issue's minimum)."""

    OWNER: ClassVar[str] = "nmpc"
    horizon: int = 12
    codegen: bool = True  # the model's Jacobians as compiled C (controllers/codegen.py); False: CasADi's VM


@dataclass
class RTIStep:
    """One Gauss-Newton QP along a trajectory: its solution and how far the step moved it."""

    qp: QPResult
    states: np.ndarray  # (N + 1, 12): x_0 .. x_N of the solution (x_0 the measured state)
    inputs: np.ndarray  # (N, n_input)
    step_norm: float  # max |change| of the trajectory (states and inputs, in SI units)


class NMPCPlanner:
    """RTI on the centroidal model (module docstring)."""

    name = "nmpc"

    def __init__(self, config: NMPCConfig, spec: RobotSpec):
        self.config = config
        self.period = self.step_dt = config.mpc_dt
        self.horizon = config.horizon
        # built here, not at reset: a first compile (controllers/codegen.py) takes seconds, not episode time
        self.model = CentroidalModel(RigidBodyParams.from_spec(spec), spec.n_legs, wrench_feet=spec.foot_type == "flat")
        step = compiled(self.model.step_jacobians_fn) if config.codegen else self.model.step_jacobians_fn
        self._jacobians = step.map(config.horizon)  # every node in one call

    def reset(self, context: PlannerContext) -> None:
        cfg, spec = self.config, context.spec
        self.stats, self.per_foot, self.n_feet = context.stats, context.srb.per_foot, spec.n_legs
        params = context.srb.params
        self.weight = params.mass * GRAVITY
        qp_cfg = cfg.qp_config(spec, params.mass, self.per_foot)
        fn = self.model.step_jacobians_fn
        pattern = (np.array(ca.DM(fn.sparsity_out(1), 1)) != 0, np.array(ca.DM(fn.sparsity_out(2), 1)) != 0)
        weights = cfg.q_weights or context.profile.weights_for(self.name)
        self._qp = ForceQP(qp_cfg, np.asarray(weights, dtype=np.float64), pattern=pattern)
        self._solution: tuple[np.ndarray, np.ndarray, float] | None = None  # x_0..x_N, u_0..u_{N-1}, time

    # ---- the RTI step -------------------------------------------------------------------------
    def _initial_guess(self, request: PlanRequest) -> tuple[np.ndarray, np.ndarray]:
        """The reference and the weight shared by the scheduled stance feet."""
        contact = request.contact
        u = np.zeros((self.horizon, self.n_feet, self.per_foot))
        u[:, :, 2] = contact * (self.weight / np.maximum(contact.sum(axis=1, keepdims=True), 1))
        return request.x_ref[:, :N_CENTROIDAL].copy(), u.reshape(self.horizon, -1)

    def _linearisation_point(self, request: PlanRequest) -> tuple[np.ndarray, np.ndarray]:
        """x_0 .. x_{N-1} (the measured state first) and u_0 .. u_{N-1} to linearise about: the
        previous solution shifted by the nodes elapsed since it (none for a re-plan at a touch-down
        between scheduled ones; the last node repeated), or the initial guess."""
        x0, n = request.x0[:N_CENTROIDAL], self.horizon
        shift = None
        if self._solution is not None:
            shift = int(round((request.state.time - self._solution[2]) / self.step_dt))
        if shift is None or not 0 <= shift < n:
            states, inputs = self._initial_guess(request)
            states = np.vstack([x0, states[:-1]])
        else:
            sol_x, sol_u, _ = self._solution
            states = sol_x[np.minimum(np.arange(n) + shift, n)]
            inputs = sol_u[np.minimum(np.arange(n) + shift, n - 1)]
            states[:, 2] += 2 * np.pi * np.round((x0[2] - states[0, 2]) / (2 * np.pi))  # same yaw branch
            states[0] = x0
        air = ~np.repeat(request.contact, self.per_foot, axis=1)
        inputs = np.where(air, 0.0, inputs)  # feet the gait has in the air carry nothing
        return states, inputs

    def rti_step(self, request: PlanRequest, around: tuple[np.ndarray, np.ndarray] | None = None) -> RTIStep:
        """One Gauss-Newton QP about `around` ((N, 12) states x_0.., (N, n_input) inputs), or about
        the shifted previous solution."""
        cfg = self.config
        xs, us = around if around is not None else self._linearisation_point(request)
        f, a, b = self._jacobians(xs.T, us.T, request.feet.ravel(), cfg.mpc_dt)  # feet, dt: the same at every node
        f = f.full().T  # (N, 12): x_{k+1} of the nonlinear step from each node
        a = a.full().reshape(N_CENTROIDAL, cfg.horizon, N_CENTROIDAL).transpose(1, 0, 2)
        b = b.full().reshape(N_CENTROIDAL, cfg.horizon, -1).transpose(1, 0, 2)
        affine = f - np.einsum("kij,kj->ki", a, xs) - np.einsum("kij,kj->ki", b, us)
        contact = request.contact.copy()
        contact[0] &= request.landed  # a foot still reaching for the ground carries nothing yet
        x0 = request.x0[:N_CENTROIDAL]
        result = self._qp.solve(a, b, x0, request.x_ref[:, :N_CENTROIDAL], contact, request.foot_yaw, affine)
        if not result.ok:
            return RTIStep(result, xs, us, np.inf)
        states = np.vstack([x0, result.states])
        inputs = result.plan_inputs.reshape(cfg.horizon, -1)
        moved = max(np.abs(states[1:-1] - xs[1:]).max(), np.abs(inputs - us).max())  # x_1..x_{N-1}, u
        return RTIStep(result, states, inputs, float(moved))

    def plan(self, request: PlanRequest) -> ForcePlan:
        t0 = time.perf_counter()
        step = self.rti_step(request)
        self.stats.solve_ms.append((time.perf_counter() - t0) * 1e3)  # linearisation + QP: the whole RTI step
        self.stats.solver_iterations.append(step.qp.iterations)
        if not step.qp.ok:
            self._solution = None  # start again from the reference
            return ForcePlan(step.qp.inputs, False, step.qp.iterations)
        self._solution = (step.states, step.inputs, request.state.time)
        return ForcePlan(step.qp.inputs, True, step.qp.iterations)

    def iterate(self, request: PlanRequest, max_steps: int = 50, tol: float = 1e-6) -> tuple[RTIStep, int]:
        """Gauss-Newton SQP on one request to convergence (no shift): the seed's SQPOpt. Returns
        the last step and how many were taken."""
        xs, us = self._linearisation_point(request)
        for k in range(1, max_steps + 1):
            step = self.rti_step(request, (xs, us))
            if not step.qp.ok or step.step_norm < tol:
                return step, k
            xs, us = step.states[:-1], step.inputs
        return step, max_steps


def nmpc(spec: RobotSpec, config: NMPCConfig | None = None, stepping: SteppingConfig | None = None,
         **options) -> SteppingStack:
    """NMPC on the stepping stack; options are either config's fields (or `profile`)."""
    return make_stepping_controller(spec, NMPCPlanner, NMPCConfig, options, "nmpc", stepping, config)
