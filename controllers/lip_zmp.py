"""The quadruped's `lip_dcm`: the two-stage scheme of Rathod's seed (a LIP/ZMP reference, then a QP
that maps it to ground-reaction forces), a ForcePlanner on the stepping stack.

Stage 1 (controllers/lip.py, ZmpPlanner): every `replan_ticks` the CoM over the next gait cycle is
planned on the LIP with the ZMP of each step a convex combination of that step's stance feet, so
it stays on the trot's diagonal line (or inside a crawl's triangle); the cost tracks the commanded
velocity. Stage 2 (controllers/wrench_qp.py): every tick, the planned ZMP gives the horizontal CoM
acceleration w^2 (c - p); with height and orientation PD it makes the desired net wrench, which the
QP spreads over the stance feet inside their friction pyramids. Gait timing, footholds, swing
trajectories and leg torques are the stack's (controllers/stepping.py), as convex MPC has them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from locobench.controllers.lip import ZmpPlanner, ZmpPlannerConfig, lip_omega
from locobench.controllers.mpc_qp import ForceQPConfig
from locobench.controllers.options import check, check_each
from locobench.controllers.srb import GRAVITY, rot_z
from locobench.controllers.stepping import (
    ForcePlan,
    PlannerContext,
    PlanRequest,
    SteppingConfig,
    SteppingStack,
    make_stepping_controller,
)
from locobench.controllers.wrench_qp import WrenchQP, torso_moment
from locobench.envs.robots import RobotSpec


@dataclass(frozen=True)
class LipZmpConfig:
    """The LIP stage and the whole-body gains; gait, footholds and swing are the stack's."""

    planner: ZmpPlannerConfig = ZmpPlannerConfig()
    mu: float = 0.6  # friction coefficient the wrench QP assumes
    fz_max: float = 1.5  # max normal force per foot, in units of m g
    height_kp: float = 200.0  # 1/s^2
    height_kd: float = 25.0
    torso_kp: float = 300.0  # 1/s^2
    torso_kd: float = 30.0
    wrench_weights: tuple[float, ...] = (1.0, 1.0, 1.0, 10.0, 10.0, 5.0)
    r_weight: float = 1e-4
    wrench_period: float = 0.002  # s between wrench QPs: every leg-control tick
    replan_ticks: int = 10  # wrench QPs between LIP plans (0.02 s)

    def __post_init__(self) -> None:
        o = "lip_dcm"
        check(o, "mu", self.mu, 0.0, 2.0, low_open=True)
        check(o, "fz_max", self.fz_max, 0.0, 10.0, low_open=True)
        for name in ("height_kp", "height_kd", "torso_kp", "torso_kd", "r_weight"):
            check(o, name, getattr(self, name), 0.0)
        check_each(o, "wrench_weights", self.wrench_weights, 6, 0.0, low_open=True)
        check(o, "wrench_period", self.wrench_period, 0.0, 0.1, low_open=True)
        check(o, "replan_ticks", self.replan_ticks, 1, 10_000, whole=True)


class LipZmpPlanner:
    """Stage 1 at its own rate, stage 2 every call (module docstring)."""

    name = "lip_dcm"

    def __init__(self, config: LipZmpConfig, spec: RobotSpec):
        if spec.foot_type != "point":
            raise ValueError(f"lip_dcm: the LIP/ZMP planner spreads 3-D forces over point feet; robot {spec.name!r} "
                             f"has {spec.foot_type} feet (its profile should name the 'dcm' scheme)")
        self.config = config
        self.period = config.wrench_period
        # the stack's request covers this tick only (every tick, 500 Hz); stage 1 asks the schedule
        # for its own horizon when it plans
        self.step_dt, self.horizon = config.planner.dt, 1
        self.com_height = spec.nominal_height + float(spec.com_offset_home[2])
        self.omega = lip_omega(self.com_height)

    def reset(self, context: PlannerContext) -> None:
        cfg, spec = self.config, context.spec
        self.spec, self.stats = spec, context.stats
        self.mass = context.srb.params.mass
        qp_cfg = ForceQPConfig(horizon=1, n_feet=spec.n_legs, per_foot=3, mu=cfg.mu,
                               fz_max=cfg.fz_max * self.mass * GRAVITY, r_weight=cfg.r_weight,
                               weight=self.mass * GRAVITY, input_scale=10.0)
        self._wrench_qp = WrenchQP(qp_cfg, np.asarray(cfg.wrench_weights))
        self._zmp_planner = ZmpPlanner(cfg.planner, spec.n_legs, self.omega)
        self._zmp: np.ndarray | None = None
        self._calls = 0

    def plan(self, request: PlanRequest) -> ForcePlan:
        cfg, state = self.config, request.state
        com, com_vel = request.x0[3:6], request.kin.com_velocity()
        t0 = time.perf_counter()
        if self._calls % cfg.replan_ticks == 0 or self._zmp is None:
            self._zmp = self._plan_zmp(request, com, com_vel)
        self._calls += 1
        acc = np.zeros(3)
        acc[:2] = self.omega**2 * (com[:2] - self._zmp)
        z_ref = request.ground_z + self.com_height
        acc[2] = cfg.height_kp * (z_ref - com[2]) - cfg.height_kd * com_vel[2]
        rot = state.base_rot
        inertia = rot @ self.spec.composite_inertia_home @ rot.T
        omega_w = rot @ state.base_ang_vel_body
        w_des = np.array([0.0, 0.0, request.command.yaw_rate])
        moment = torso_moment(inertia, rot, rot_z(request.yaw), omega_w - w_des, cfg.torso_kp, cfg.torso_kd)
        wrench = np.concatenate([self.mass * (acc + np.array([0.0, 0.0, GRAVITY])), moment])
        result = self._wrench_qp.solve(com, state.foot_pos, request.stance, np.zeros(self.spec.n_legs), wrench)
        self.stats.solve_ms.append((time.perf_counter() - t0) * 1e3)
        self.stats.solver_iterations.append(result.iterations)
        return ForcePlan(result.inputs, result.ok, result.iterations)

    def _plan_zmp(self, request: PlanRequest, com: np.ndarray, com_vel: np.ndarray) -> np.ndarray:
        """The ZMP for now from the LIP plan over the support polygons ahead (stage 1)."""
        pc, feet = self.config.planner, request.feet
        table = request.schedule(pc.dt, pc.horizon)
        zmp, _, ok = plan_lip(self._zmp_planner, request, table, com, com_vel)
        if not ok:  # counted; the ZMP falls back to the centre of the stance feet
            self.stats.solver_failures += 1
            return feet[table[0], :2].mean(axis=0) if table[0].any() else com[:2]
        return zmp[0]


def plan_lip(planner: ZmpPlanner, request: PlanRequest, table: np.ndarray, com: np.ndarray,
             com_vel: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Stage 1 over `table` (the contact schedule at the ZMP planner's steps): ZmpPlanner.solve
    with the feet over the horizon - stance feet where they are, swing feet at their footholds, and
    a stance foot that lifts and lands again within the horizon a cycle's travel further on."""
    feet, v_des = request.feet, request.v_des
    positions = np.broadcast_to(feet[:, :2], (len(table), len(feet), 2)).copy()
    for i in np.flatnonzero(table[0]):
        lifted = np.flatnonzero(~table[:, i])
        if lifted.size:
            positions[lifted[0]:, i] += v_des[:2] * request.gait_period
    return planner.solve(com[:2], com_vel[:2], v_des[:2], positions, table)


def lip_zmp(spec: RobotSpec, config: LipZmpConfig | None = None, stepping: SteppingConfig | None = None,
            **options) -> SteppingStack:
    """The two-stage LIP/ZMP planner on the stepping stack; options are either config's fields."""
    return make_stepping_controller(spec, LipZmpPlanner, LipZmpConfig, options, "lip_dcm", stepping, config)
