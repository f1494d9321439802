"""`convex_mpc`: Di Carlo et al. (2018), MIT Cheetah 3 convex MPC, on any RobotSpec.

Every `iterations` leg-control ticks, a QP over the ground-reaction forces of the next `horizon`
MPC steps is solved (controllers/mpc_qp.py): yaw-linearised single-rigid-body dynamics, linearised
at each step along the reference (the moment arms move with the CoM) and discretised exactly, with
a friction pyramid and normal-force bounds per foot (no force for feet the gait has in the air).
Flat feet (the biped) get a 6-D wrench each, with the centre of pressure kept inside the sole.
OSQP's workspace is built once per episode and warm-started. A failed solve is counted and answered
by a static weight distribution over the stance feet.

Between solves the first force of the plan is applied through the legs (-J^T f) while swing feet
follow a trajectory to a Raibert/capture-point foothold (controllers/footstep.py, swing.py).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np
from locobench.controllers.base import ControllerStats
from locobench.controllers.footstep import FootstepConfig, plan_foothold, predicted_hip
from locobench.controllers.gait import Gait, GaitScheduler, make_gait
from locobench.controllers.leg_control import LegKinematics, SwingGains
from locobench.controllers.mpc_qp import ForceQP, ForceQPConfig
from locobench.controllers.options import check, check_each, configure
from locobench.controllers.srb import GRAVITY, N_STATE, RigidBodyParams, SingleRigidBody, rot_z, srb_state
from locobench.controllers.swing import swing_point
from locobench.envs.robots import RobotSpec
from locobench.envs.types import Command, JointCommand, RobotState

# Per-gait settings that differ from the gait table (found on the quadruped; options override them):
# pacing on one side needs quick steps with the feet under the body, bounding no flight phase; the
# quadruped's footsteps use MIT's 0.03 s velocity feedback (the capture-point gain, ~0.17 s here,
# made the trot sway: vel RMSE 0.10 -> 0.07 m/s at 0.5 m/s); the biped keeps the capture point.
GAIT_TUNING: dict[tuple[int, str], dict[str, float]] = {
    # trot above 0.5 m/s: quicker steps (0.5 s cycle up to 0.5 m/s, 0.35 s at 1 m/s) and integral
    # action on velocity (1 m/s: vel RMSE 0.156 -> 0.09 m/s); below, both off (stairs at 0.4 m/s)
    (4, "trot"): {"feedback_gain": 0.03, "period_per_speed": 0.3, "velocity_ki": 1.0},
    (4, "walk"): {"feedback_gain": 0.03},
    (4, "pace"): {"period": 0.3, "stance_width": 0.3, "feedback_gain": 0.03},
    (4, "bound"): {"period": 0.3, "duty": 0.5, "feedback_gain": 0.03},
    (4, "pronk"): {"period": 0.3, "duty": 0.6, "feedback_gain": 0.03},  # 0.4 duty (flights of 0.24 s) fell
    # biped walk: 0.6 s cycles and velocity integral action at every speed (0.3 m/s: vel RMSE
    # 0.116 -> 0.089 m/s over 30 s, and the 0.3 m/s sideways push is survived)
    # On the G1-class biped (0.3 m shank) 8 cm swings put the hip roll and knee on their speed
    # limits 5 % of the time and the vx 0.3 RMSE at 0.126; 5 cm swings: 0.087 and 0 % (measured)
    (2, "walk"): {"period": 0.6, "velocity_ki": 0.5, "quick_steps_above": 0.0, "swing_height": 0.05},
}


# Swing-foot gains per robot class where SwingGains' defaults (found on the quadruped) do not do:
# the biped's heavier legs (7.2 kg each) lagged their swing at 400 N/m and reached planned
# touch-down 2-4 cm in the air (measured); at 1500 N/m, 40 N s/m they land on time
SWING_GAINS: dict[int, SwingGains] = {2: SwingGains(kp=(1500.0, 1500.0, 1500.0), kd=(40.0, 40.0, 40.0))}
# MPC state weights per robot class: roll, pitch, yaw, x, y, z, wx, wy, wz, vx, vy, vz. The
# quadruped's are the Mini Cheetah's, with vx, vy 0.2 -> 0.5 and r 4e-5 -> 1e-5 (measured mean speed
# at 1 m/s 0.83 -> 0.89 m/s; r weights the deviation from the shared weight, not the force itself).
# The G1-class biped rolled 0.3 rad stepping out of a 0.3 m/s sideways push with roll weight 0.25
# and fell; at 1 it passes that push, 0.35 m/s and the walking cases (2 and 4 fail some, measured)
Q_WEIGHTS: dict[int, tuple[float, ...]] = {
    4: (0.25, 0.25, 10.0, 2.0, 2.0, 50.0, 0.0, 0.0, 0.3, 0.5, 0.5, 0.1),
    2: (1.0, 1.0, 10.0, 2.0, 2.0, 50.0, 0.0, 0.0, 0.3, 0.5, 0.5, 0.1),
}


@dataclass(frozen=True)
class ConvexMPCConfig:
    """Defaults follow the Mini Cheetah (REFERENCES.md), scaled to the robot where it matters."""

    gait: str | None = None  # None: trot (quadruped), walk (biped)
    gait_period: float | None = None  # s; None: the gait's own
    gait_duty: float | None = None  # stance fraction; None: the gait's own
    start_stand_s: float = 0.2  # all feet down this long before the gait starts
    stance_width: float | None = None  # scales the feet's lateral offset from the hips; None: per gait
    see_terrain: bool = True  # footholds at the terrain map's height (RobotState.terrain_height), if there is one
    horizon: int = 10
    mpc_dt: float = 0.03  # s per MPC step
    control_dt: float = 0.002  # s per leg-control tick (act() call)
    mu: float = 0.6  # friction coefficient the plan assumes (below the ground's, for margin)
    fz_max: float = 1.5  # max normal force per foot, in units of m g
    # state weights: roll, pitch, yaw, x, y, z, wx, wy, wz, vx, vy, vz
    q_weights: tuple[float, ...] | None = None  # None: per robot class (Q_WEIGHTS)
    r_weight: float = 1e-5  # per N^2 (and per (N m)^2 of foot moments)
    swing_height: float | None = None  # m above the higher end of the swing; None: per gait (0.08 unless tuned)
    touchdown_depth: float = 0.01  # m: swing targets end this far below the ground, so feet land on time
    # touch-down: a foot the gait has put in stance that has not touched down yet keeps reaching down
    # at this speed instead of pushing (full stance force on an airborne foot slammed it into the
    # ground at 2.9 m/s median, 26 mm penetration, on the Go1-mass legs); on contact its force ramps in
    reach_speed: float = 0.3  # m/s
    touchdown_ramp_s: float = 0.02  # s
    velocity_ki: float | None = None  # 1/s, integral gain on the heading-frame velocity error; None: per gait
    velocity_integral_max: float = 0.3  # m/s, clamp of that correction
    period_per_speed: float | None = None  # s per m/s: each cycle is this much shorter per commanded speed
    min_gait_period: float = 0.3  # s
    quick_steps_above: float | None = None  # m/s: above it the period shortens and velocity integral
    # action runs; None: per gait (0.5 unless tuned)
    footstep: FootstepConfig = field(default_factory=FootstepConfig)
    swing: SwingGains | None = None  # None: per robot (SWING_GAINS), else SwingGains' defaults
    qp_input_scale: float = 10.0  # N per QP unit: forces near 1 condition ADMM well (25 vs 125 iterations)
    eps_abs: float = 1e-4
    eps_rel: float = 1e-4
    max_iter: int = 4000

    def __post_init__(self) -> None:
        o = "convex_mpc"
        if self.gait is not None and not isinstance(self.gait, str):
            raise ValueError(f"{o}: gait must be a gait name, got {self.gait!r}")
        check(o, "gait_period", self.gait_period, 0.05, 5.0, optional=True)
        check(o, "gait_duty", self.gait_duty, 0.0, 1.0, low_open=True, optional=True)
        check(o, "start_stand_s", self.start_stand_s, 0.0, 10.0)
        check(o, "stance_width", self.stance_width, 0.0, 3.0, low_open=True, optional=True)
        check(o, "horizon", self.horizon, 1, 200, whole=True)
        check(o, "mpc_dt", self.mpc_dt, 0.0, 0.5, low_open=True)
        check(o, "control_dt", self.control_dt, 0.0, 0.1, low_open=True)
        check(o, "mu", self.mu, 0.0, 2.0, low_open=True)
        check(o, "fz_max", self.fz_max, 0.0, 10.0, low_open=True)
        if self.q_weights is not None:
            check_each(o, "q_weights", self.q_weights, 12, 0.0)
        check(o, "r_weight", self.r_weight, 0.0)
        check(o, "swing_height", self.swing_height, 0.0, 0.5, optional=True)
        check(o, "touchdown_depth", self.touchdown_depth, 0.0, 0.1)
        check(o, "reach_speed", self.reach_speed, 0.0, 5.0)
        check(o, "touchdown_ramp_s", self.touchdown_ramp_s, 0.0, 1.0)
        check(o, "velocity_ki", self.velocity_ki, 0.0, 100.0, optional=True)
        check(o, "velocity_integral_max", self.velocity_integral_max, 0.0, 5.0)
        check(o, "period_per_speed", self.period_per_speed, 0.0, 5.0, optional=True)
        check(o, "min_gait_period", self.min_gait_period, 0.0, 5.0, low_open=True)
        check(o, "quick_steps_above", self.quick_steps_above, 0.0, optional=True)
        check(o, "qp_input_scale", self.qp_input_scale, 0.0, low_open=True)
        check(o, "eps_abs", self.eps_abs, 0.0, 1.0, low_open=True)
        check(o, "eps_rel", self.eps_rel, 0.0, 1.0, low_open=True)
        check(o, "max_iter", self.max_iter, 1, whole=True)

    @property
    def iterations(self) -> int:
        """Leg-control ticks per MPC solve."""
        return max(1, round(self.mpc_dt / self.control_dt))


class ConvexMPC:
    name = "convex_mpc"

    def __init__(self, spec: RobotSpec, config: ConvexMPCConfig | None = None, **options):
        cfg = configure(self.name, ConvexMPCConfig, config, options)
        self.config = cfg
        self.control_dt = cfg.control_dt
        self.spec = spec
        self.stats = ControllerStats()
        self.flat_feet = spec.foot_type == "flat"
        self.srb = SingleRigidBody(RigidBodyParams.from_spec(spec), spec.n_legs, wrench_feet=self.flat_feet)
        self.per_foot = self.srb.per_foot
        self._use_gait(cfg.gait or ("trot" if spec.n_legs == 4 else "walk"))  # an unknown gait is named here
        self._swing = cfg.swing or SWING_GAINS.get(spec.n_legs, SwingGains())

    @property
    def uses_terrain_map(self) -> bool:
        """Footholds at the map's height (see_terrain); records are labelled with it."""
        return self.config.see_terrain

    def _use_gait(self, name: str) -> None:
        """The gait and its tuning (GAIT_TUNING), each setting overridden by the config where given."""
        cfg, spec = self.config, self.spec
        tuned = GAIT_TUNING.get((spec.n_legs, name), {})

        def pick(value: float | None, key: str, default: float | None) -> float | None:
            return value if value is not None else tuned.get(key, default)

        self.gait = make_gait(name, spec.n_legs, period=pick(cfg.gait_period, "period", None),
                              duty=pick(cfg.gait_duty, "duty", None))
        self._stance_width = pick(cfg.stance_width, "stance_width", 1.0)
        self._velocity_ki = pick(cfg.velocity_ki, "velocity_ki", 0.0)
        self._period_per_speed = pick(cfg.period_per_speed, "period_per_speed", 0.0)
        self._quick_above = pick(cfg.quick_steps_above, "quick_steps_above", 0.5)
        self._swing_height = pick(cfg.swing_height, "swing_height", 0.08)
        gain = pick(cfg.footstep.feedback_gain, "feedback_gain", None)
        self._footstep = replace(cfg.footstep, feedback_gain=gain)

    def _build_qp(self) -> None:
        cfg, spec = self.config, self.spec
        half = spec.foot_size[0] if self.flat_feet else np.zeros(3)
        qp_cfg = ForceQPConfig(horizon=cfg.horizon, n_feet=spec.n_legs, per_foot=self.per_foot, mu=cfg.mu,
                               fz_max=cfg.fz_max * self.srb.params.mass * GRAVITY, sole_half_length=float(half[0]),
                               sole_half_width=float(half[1]), r_weight=cfg.r_weight,
                               weight=self.srb.params.mass * GRAVITY,
                               input_scale=cfg.qp_input_scale, eps_abs=cfg.eps_abs,
                               eps_rel=cfg.eps_rel, max_iter=cfg.max_iter)
        weights = cfg.q_weights or Q_WEIGHTS.get(spec.n_legs, Q_WEIGHTS[4])
        self._qp = ForceQP(qp_cfg, np.asarray(tuple(weights) + (0.0,), dtype=np.float64),
                           pattern=self.srb.discrete_pattern())

    # ---- Controller protocol ------------------------------------------------------------------
    def reset(self, spec: RobotSpec, state: RobotState) -> None:
        if spec is not self.spec and spec.name != self.spec.name:
            raise ValueError(f"convex_mpc was built for {self.spec.name!r}, reset with {spec.name!r}")
        self.kin = LegKinematics(self.spec)
        # start from a short all-feet-down phase, then the gait (lifting feet at t = 0 tips the robot)
        stand = make_gait("stand", self.spec.n_legs, period=self.config.start_stand_s)
        self.scheduler = GaitScheduler(stand, t0=state.time)
        self.scheduler.switch(self.gait)
        self._tick = 0
        self._v_integral = np.zeros(2)
        self._queued_for: float | None = None
        self._forces = self._static_forces(np.ones(self.spec.n_legs, dtype=bool))
        self._liftoff = state.foot_pos.copy()
        self._was_stance = np.ones(self.spec.n_legs, dtype=bool)
        self._landed_at = np.full(self.spec.n_legs, state.time - 1.0)  # time of touch-down; NaN: not yet
        self._ground_z = float(np.mean(state.foot_pos[:, 2] - self._foot_site_height()))
        self._build_qp()  # a fresh OSQP workspace per episode
        self.stats.clear()

    def act(self, state: RobotState, command: Command) -> JointCommand:
        t0 = time.perf_counter()
        self._adapt_period(state.time, command)
        stance, progress = self.scheduler.phases(state.time)
        touched = self._track_landing(state, stance)
        self._track_liftoff(state, stance)
        self.kin.update(state)  # Jacobians, bias forces and the CoM, once per tick
        footholds = self._footholds(state, command, stance)
        # a foot that touches down between solves has no force in the plan: plan again at once
        scheduled = self._tick % self.config.iterations == 0
        solving = scheduled or bool(touched.any())
        if scheduled:
            self._update_velocity_integral(state, command)
        if solving:
            self._solve(state, command, footholds)
        self._tick += 1
        out = self._leg_commands(state, stance, progress, footholds)
        ms = (time.perf_counter() - t0) * 1e3
        self.stats.act_ms.append(ms)
        if solving:
            self.stats.solve_tick_act_ms.append(ms)
        return out

    def set_gait(self, name: str) -> None:
        """Switch gait while walking (with that gait's tuning); it starts when the current cycle ends."""
        self._use_gait(name)
        self.scheduler.switch(self.gait)
        self._queued_for = None

    # ---- pieces ---------------------------------------------------------------------------------
    def _adapt_period(self, t: float, command: Command) -> None:
        """Once per cycle, queue the next cycle's period for the commanded speed (quicker steps
        when faster); the scheduler applies it when the current cycle ends."""
        if not self._period_per_speed or self.scheduler.cycle_start == self._queued_for:
            return
        self.scheduler.advance(t)
        if self.scheduler.cycle_start == self._queued_for or self.scheduler.gait.name != self.gait.name:
            return
        speed = float(np.hypot(command.vx, command.vy))
        faster = max(0.0, speed - self._quick_above)
        period = max(self.config.min_gait_period, self.gait.period - self._period_per_speed * faster)
        self.scheduler.switch(Gait(self.gait.name, period, self.gait.offsets, self.gait.duty))
        self._queued_for = self.scheduler.cycle_start

    def _foot_site_height(self) -> np.ndarray:
        """Height of each foot site above the ground it stands on (sphere radius, or 0 for soles)."""
        return np.zeros(self.spec.n_legs) if self.flat_feet else self.spec.foot_size[:, 0].copy()

    def _track_landing(self, state: RobotState, stance: np.ndarray) -> np.ndarray:
        """Note when each planned-stance foot first touches the ground (swing feet: not yet); the
        feet that touched down at this tick."""
        self._landed_at[~stance] = np.nan
        hit = stance & np.isnan(self._landed_at) & state.foot_contact
        self._landed_at[hit] = state.time
        return hit

    def _landed(self) -> np.ndarray:
        return ~np.isnan(self._landed_at)

    def _track_liftoff(self, state: RobotState, stance: np.ndarray) -> None:
        lifted = self._was_stance & ~stance
        self._liftoff[lifted] = state.foot_pos[lifted]
        if stance.any():
            z = state.foot_pos[stance, 2] - self._foot_site_height()[stance]
            self._ground_z = float(np.mean(z))
        self._was_stance = stance

    def _desired(self, state: RobotState, command: Command) -> tuple[float, np.ndarray]:
        """Heading and the velocity the plan aims for (world): the command plus integral action on
        the heading-frame velocity error (unmodelled drag makes a pure MPC trail the command)."""
        yaw = state.yaw
        v_cmd = np.array([command.vx, command.vy])
        return yaw, rot_z(yaw) @ np.array([*(v_cmd + self._v_integral), 0.0])

    def _update_velocity_integral(self, state: RobotState, command: Command) -> None:
        cfg = self.config
        yaw = state.yaw
        c, s = np.cos(yaw), np.sin(yaw)
        v = state.base_lin_vel_world
        v_heading = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])
        err = np.array([command.vx, command.vy]) - v_heading
        if np.hypot(command.vx, command.vy) <= self._quick_above:  # a fast-trot aid only (below,
            self._v_integral[:] = 0.0  # it cost the stairs climb its balance)
            return
        self._v_integral = np.clip(self._v_integral + self._velocity_ki * cfg.mpc_dt * err,
                                   -cfg.velocity_integral_max, cfg.velocity_integral_max)

    def _footholds(self, state: RobotState, command: Command, stance: np.ndarray) -> np.ndarray:
        """Planned touch-down point (world) of every leg; stance legs keep their current one."""
        spec, cfg, g = self.spec, self.config, self.scheduler.gait
        yaw, v_des = self._desired(state, command)
        left = self.scheduler.time_left(state.time)
        height = state.base_pos[2] - self._ground_z
        out = state.foot_pos.copy()
        for i in np.flatnonzero(~stance):
            hip = predicted_hip(spec.hip_pos[i] * np.array([1.0, 1.0, 0.0]) + self._stance_offset(i), state.base_pos,
                                yaw, v_des, command.yaw_rate, left[i], g.stance_s)
            out[i, :2] = plan_foothold(hip, state.base_lin_vel_world, v_des, command.yaw_rate, height, g.stance_s,
                                       self._footstep)
            ground = (float(state.terrain_height(out[i, 0], out[i, 1])) if cfg.see_terrain and state.terrain_height
                      else self._ground_z)
            out[i, 2] = ground + self._foot_site_height()[i]
        return out

    def _stance_offset(self, leg: int) -> np.ndarray:
        """Foot position under the hip at home, relative to the hip (base frame, xy): e.g. the
        quadruped's thigh offset that puts the feet outside the hips."""
        off = self.spec.foot_pos_home[leg] - self.spec.hip_pos[leg]
        return np.array([off[0], off[1] * self._stance_width, 0.0])

    def _static_forces(self, stance: np.ndarray) -> np.ndarray:
        """Fallback plan: the weight shared by the stance feet, straight up."""
        u = np.zeros((self.spec.n_legs, self.per_foot))
        n = max(int(stance.sum()), 1)
        u[stance, 2] = self.srb.params.mass * GRAVITY / n
        return u

    def _solve(self, state: RobotState, command: Command, feet: np.ndarray) -> None:
        cfg, spec = self.config, self.spec
        rot = state.base_rot
        com = self.kin.com()  # the whole robot's CoM now (legs included), not the home offset
        omega_w = rot @ state.base_ang_vel_body
        v_com = state.base_lin_vel_world + np.cross(omega_w, com - state.base_pos)
        x0 = srb_state(rot, com, omega_w, v_com)
        yaw, v_des = self._desired(state, command)
        n, h = N_STATE, cfg.horizon
        # reference: commanded velocity and yaw rate from the current pose, height over the ground
        x_ref = np.zeros((h, n))
        steps = np.arange(1, h + 1) * cfg.mpc_dt
        yaw_ref = yaw + command.yaw_rate * steps
        x_ref[:, 2] = yaw_ref
        x_ref[:, 3] = com[0] + v_des[0] * steps
        x_ref[:, 4] = com[1] + v_des[1] * steps
        x_ref[:, 5] = self._ground_z + spec.nominal_height + spec.com_offset_home[2]
        x_ref[:, 8] = command.yaw_rate
        c, s = np.cos(yaw_ref - yaw), np.sin(yaw_ref - yaw)
        x_ref[:, 9] = c * v_des[0] - s * v_des[1]
        x_ref[:, 10] = s * v_des[0] + c * v_des[1]
        x_ref[:, 12] = -GRAVITY
        # one model per step, linearised along the reference: at speed the feet fall behind the CoM
        # over the horizon, and moment arms frozen at the current CoM mis-predict the pitch torque
        a_d, b_d = np.empty((h, n, n)), np.empty((h, n, self.srb.n_input))
        for k in range(h):
            com_k = com if k == 0 else x_ref[k - 1, 3:6]
            yaw_k = yaw if k == 0 else x_ref[k - 1, 2]
            a_d[k], b_d[k] = self.srb.discretize_exact(*self.srb.linear_continuous(yaw_k, com_k, feet), cfg.mpc_dt)
        table = self.scheduler.contact_table(state.time, cfg.mpc_dt, h)
        table[0] &= self._landed()  # a foot still reaching for the ground carries nothing yet
        foot_yaw = np.array([np.arctan2(r[1, 0], r[0, 0]) for r in state.foot_rot])
        t_qp = time.perf_counter()
        result = self._qp.solve(a_d, b_d, x0, x_ref, table, foot_yaw)
        self.stats.solve_ms.append((time.perf_counter() - t_qp) * 1e3)  # the QP: OSQP update + solve
        self.stats.solver_iterations.append(result.iterations)
        if result.ok:
            self._forces = result.inputs
        else:  # counted, and answered by the weight shared over the feet on the ground
            self.stats.solver_failures += 1
            self._forces = self._static_forces(table[0])

    def _leg_commands(self, state: RobotState, stance: np.ndarray, progress: np.ndarray,
                      footholds: np.ndarray) -> JointCommand:
        spec, cfg, g = self.spec, self.config, self.scheduler.gait
        tau = np.zeros(spec.n_joints)
        landed = self._landed()
        for i, joints in enumerate(spec.leg_joint_slices):
            if stance[i] and landed[i]:
                since = state.time - self._landed_at[i]
                ramp = 1.0 if cfg.touchdown_ramp_s <= 0 else min(1.0, since / cfg.touchdown_ramp_s)
                tau[joints] = self.kin.stance_torque(i, ramp * self._forces[i])
            elif stance[i]:  # late: keep reaching down over the foothold, slowly
                p = np.array([footholds[i, 0], footholds[i, 1], state.foot_pos[i, 2] - 0.02])
                tau[joints] = self.kin.swing_torque(i, state, p, np.array([0.0, 0.0, -cfg.reach_speed]), self._swing)
            else:
                t = progress[i] * g.swing_s
                target = footholds[i] - np.array([0.0, 0.0, cfg.touchdown_depth])
                p, v, a = swing_point(self._liftoff[i], target, self._swing_height, g.swing_s, t)
                tau[joints] = self.kin.swing_torque(i, state, p, v, self._swing, a_des=a)
        zeros = np.zeros(spec.n_joints)
        return JointCommand(state.q.copy(), zeros, zeros, zeros, tau)
