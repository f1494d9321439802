"""`convex_mpc`: Di Carlo et al. (2018), MIT Cheetah 3 convex MPC, on any RobotSpec.

A ForcePlanner on the stepping stack (controllers/stepping.py): every `mpc_dt`, a QP over the
ground-reaction forces of the next `horizon` MPC steps is solved (controllers/mpc_qp.py):
yaw-linearised single-rigid-body dynamics, linearised at each step along the reference (the
moment arms move with the CoM) and discretised exactly, with a friction pyramid and normal-force
bounds per foot (no force for feet the gait has in the air, nor for a scheduled foot not yet down).
Flat feet (the biped) get a 6-D wrench each, with the centre of pressure kept inside the sole.
OSQP's workspace is built once per episode and warm-started. A failed solve is counted and answered
by the stack's static weight distribution over the stance feet.

Between solves the stack applies the plan's first force through the legs (-J^T f) while swing feet
follow a trajectory to a Raibert/capture-point foothold.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from locobench.controllers.mpc_qp import ForceQP, ForceQPSettings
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
class ConvexMPCConfig(ForceQPSettings):
    """The force QP (ForceQPSettings' fields). Defaults follow the Mini Cheetah (REFERENCES.md),
    scaled to the robot where it matters; gait, footholds and swing are the stack's (SteppingConfig)."""

    OWNER: ClassVar[str] = "convex_mpc"


class ConvexMPCPlanner:
    """The convex MPC force QP as a ForcePlanner."""

    name = "convex_mpc"

    def __init__(self, config: ConvexMPCConfig, spec: RobotSpec):
        self.config = config
        self.period = self.step_dt = config.mpc_dt
        self.horizon = config.horizon

    def reset(self, context: PlannerContext) -> None:
        """A fresh OSQP workspace per episode."""
        cfg, spec = self.config, context.spec
        self.srb, self.stats = context.srb, context.stats
        qp_cfg = cfg.qp_config(spec, self.srb.params.mass, self.srb.per_foot)
        weights = cfg.q_weights or context.profile.weights_for(self.name)
        self._qp = ForceQP(qp_cfg, np.asarray(tuple(weights) + (0.0,), dtype=np.float64),
                           pattern=self.srb.discrete_pattern())

    def plan(self, request: PlanRequest) -> ForcePlan:
        cfg, h, x_ref = self.config, self.config.horizon, request.x_ref
        n = len(request.x0)
        # one model per step, linearised along the reference: at speed the feet fall behind the CoM
        # over the horizon, and moment arms frozen at the current CoM mis-predict the pitch torque
        a_d, b_d = np.empty((h, n, n)), np.empty((h, n, self.srb.n_input))
        for k in range(h):
            com_k = request.x0[3:6] if k == 0 else x_ref[k - 1, 3:6]
            yaw_k = request.yaw if k == 0 else x_ref[k - 1, 2]
            a_d[k], b_d[k] = self.srb.discretize_exact(*self.srb.linear_continuous(yaw_k, com_k, request.feet),
                                                       cfg.mpc_dt)
        table = request.contact.copy()
        table[0] &= request.landed  # a foot still reaching for the ground carries nothing yet
        t_qp = time.perf_counter()
        result = self._qp.solve(a_d, b_d, request.x0, x_ref, table, request.foot_yaw)
        self.stats.solve_ms.append((time.perf_counter() - t_qp) * 1e3)  # the QP: OSQP update + solve
        self.stats.solver_iterations.append(result.iterations)
        return ForcePlan(result.inputs, result.ok, result.iterations)


def convex_mpc(spec: RobotSpec, config: ConvexMPCConfig | None = None, stepping: SteppingConfig | None = None,
               **options) -> SteppingStack:
    """Convex MPC on the stepping stack; options are either config's fields (or `profile`)."""
    return make_stepping_controller(spec, ConvexMPCPlanner, ConvexMPCConfig, options, "convex_mpc", stepping, config)
