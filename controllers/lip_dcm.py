"""`lip_dcm` on the biped: DCM walking with online step adjustment (Khadiv / Englsberger style).

Each step starts when a foot touches down; that foot is the support u0 and the other one swings
after a short double support. Every tick:

1. the measured DCM xi = c + c'/w gives, through the step-adjustment QP (controllers/lip.py),
   where the swing foot lands and when the step ends, so that the DCM ends the step at the nominal
   offset from the new foot; a push moves the footstep in the push direction;
2. the ZMP stays at the support foot, nudged toward the DCM error (ankle strategy) inside the sole;
   the LIP turns it into the CoM acceleration w^2 (c - p);
3. the whole-body layer (controllers/whole_body_qp.py): one inverse-dynamics QP on the full model
   meets the LIP's CoM acceleration (plus a height PD), a torso PD to level at the heading, the
   swing sole's trajectory (controllers/swing.py, with an acceleration PD) and still stance soles,
   with each sole's wrench inside its friction pyramid and CoP limits and every torque inside the
   motors' torque-speed envelope. The walk is 6 cm below home's CoM height: bent knees keep the
   swing leg off its straight-knee singularity.

Over 10 seeds of each of its seven biped acceptance cases (walking, pushes, the hidden step), 56/70
episodes succeeded against 22/70 for the layer it replaced (the wrench QP for the soles, a
Cartesian J^T PD for the swing sole, home height, 0.14 m steps); that older torque layer on these
footsteps and height gave 49/70. CHANGELOG.md "Biped LIP/DCM on the whole-body QP" has the figures.

The quadruped's `lip_dcm` is the two-stage scheme of controllers/lip_zmp.py; `make_lip_dcm` picks
by the number of legs.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from locobench.controllers.base import ControllerStats
from locobench.controllers.leg_control import LegKinematics, SwingGains, scale_into_limits
from locobench.controllers.lip import StepAdjustment, StepAdjustmentConfig, dcm, lip_omega, nominal_dcm_offset
from locobench.controllers.mpc_qp import ForceQPConfig
from locobench.controllers.options import check, configure
from locobench.controllers.srb import GRAVITY, rot_z, rotation_error
from locobench.controllers.swing import swing_point
from locobench.controllers.whole_body_qp import WholeBodyQP, WholeBodyTasks, WholeBodyWeights
from locobench.envs.robots import RobotSpec
from locobench.envs.types import Command, JointCommand, RobotState

LEFT, RIGHT = 0, 1


@dataclass(frozen=True)
class LipDcmConfig:
    # 0.3 s steps with the feet 0.11 m apart (home: 0.236): the lateral sway of the DCM walk is most
    # of the velocity error (vx 0.3 over 5 seeds: vel_rmse 0.126 at 0.14 m, 0.101-0.104 at 0.12 m,
    # 0.082-0.088 at 0.11 m with width_min 0.09; measured)
    step_time: float = 0.3  # s, nominal, touch-down to touch-down
    step_width: float | None = 0.11  # m between the feet, sideways; None: as they stand at home
    double_support: float = 0.06  # s at the start of each step with both feet down
    start_s: float = 0.6  # s of double support before the first step, moving the DCM over the first support foot
    step_adjustment: bool = True  # False: nominal footsteps and timing (ankle strategy only)
    # width_min 0.09: 3 cm between the 6 cm soles, below the nominal width (0.12 made the nominal step infeasible)
    adjustment: StepAdjustmentConfig = field(default_factory=lambda: StepAdjustmentConfig(width_min=0.09))
    freeze_before_touchdown: float = 0.1  # s: the footstep stops moving this long before touch-down
    velocity_ki: float = 3.0  # 1/s, integral action on the heading-frame velocity error (steps and DCM offsets)
    velocity_integral_max: float = 0.4  # m/s (vx 0.3: mean deficit 0.061 -> 0.008 m/s with 3.0 / 0.4)
    velocity_integral_window: float = 0.25  # m/s: errors beyond it (a push, a stumble) are not integrated
    dcm_gain: float = 2.0  # k of the DCM tracking law p = xi_d - xi_d'/w + k (xi - xi_d) (start phase)
    # k of p = u0 + k (xi - xi_ref) in single support: k > 1 makes the DCM error decay at (k - 1) w
    ankle_gain: float = 2.0
    sole_margin: float = 0.01  # m, kept between the planned ZMP and the sole's edge
    # m: the walking CoM is this far below home's. At home height the stance knee straightened to
    # 0-0.1 rad walking at 0.3 m/s, the torso rolled 8 degrees and the robot fell; 0.06 keeps the knees
    # at 1.1 rad (0.03: 0.5-0.9 rad, vel_rmse 0.16; measured on seed 0)
    com_lowering: float = 0.06
    height_kp: float = 100.0  # 1/s^2, CoM height
    height_kd: float = 20.0
    torso_kp: float = 100.0  # 1/s^2
    torso_kd: float = 20.0
    swing_height: float = 0.06  # m
    touchdown_depth: float = 0.01  # m below the ground: feet land on time
    early_touchdown: float = 0.8  # a swing foot in contact after this fraction of its swing has landed
    mu: float = 0.6
    fz_max: float = 2.0  # per foot, in units of m g
    whole_body: WholeBodyWeights = field(default_factory=WholeBodyWeights)
    # the swing sole's acceleration PD (1/s^2, 1/s): critically damped at 20 rad/s
    swing_accel_kp: float = 400.0
    swing_accel_kd: float = 40.0
    swing_rot_kp: float = 400.0
    swing_rot_kd: float = 40.0
    posture_kp: float = 100.0  # 1/s^2, the joint-acceleration regulariser toward home
    posture_kd: float = 20.0
    # the fallback's Cartesian swing PD (N/m, N s/m) when the whole-body QP fails: about 0.7 damping
    # on the ~5 kg a biped leg weighs at the foot
    swing: SwingGains = field(default_factory=lambda: SwingGains(kp=(1500.0, 1500.0, 800.0), kd=(80.0, 80.0, 50.0),
                                                                 kp_rot=60.0, kd_rot=3.0))
    control_dt: float = 0.002

    def __post_init__(self) -> None:
        o = "lip_dcm"
        check(o, "step_time", self.step_time, 0.05, 5.0)
        check(o, "step_width", self.step_width, 0.0, 2.0, low_open=True, optional=True)
        check(o, "double_support", self.double_support, 0.0, self.step_time, high_open=True)
        check(o, "start_s", self.start_s, 0.0, 10.0)
        check(o, "freeze_before_touchdown", self.freeze_before_touchdown, 0.0, self.step_time)
        for name in ("velocity_ki", "velocity_integral_max", "velocity_integral_window", "dcm_gain", "ankle_gain",
                     "height_kp", "height_kd", "torso_kp", "torso_kd", "swing_accel_kp", "swing_accel_kd",
                     "swing_rot_kp", "swing_rot_kd", "posture_kp", "posture_kd"):
            check(o, name, getattr(self, name), 0.0)
        check(o, "sole_margin", self.sole_margin, 0.0, 0.1)
        check(o, "com_lowering", self.com_lowering, 0.0, 0.3)
        check(o, "swing_height", self.swing_height, 0.0, 0.5)
        check(o, "touchdown_depth", self.touchdown_depth, 0.0, 0.1)
        check(o, "early_touchdown", self.early_touchdown, 0.0, 1.0, low_open=True)
        check(o, "mu", self.mu, 0.0, 2.0, low_open=True)
        check(o, "fz_max", self.fz_max, 0.0, 10.0, low_open=True)
        check(o, "control_dt", self.control_dt, 0.0, 0.1, low_open=True)


class LipDcmBiped:
    name = "lip_dcm"

    def __init__(self, spec: RobotSpec, config: LipDcmConfig | None = None, **options):
        if spec.n_legs != 2 or spec.foot_type != "flat":
            raise ValueError(f"LipDcmBiped needs a biped with flat feet, got {spec.name!r}")
        self.config = cfg = configure(self.name, LipDcmConfig, config, options)
        self.spec = spec
        self.control_dt = cfg.control_dt
        self.stats = ControllerStats()
        self.mass = spec.total_mass
        self.com_height = spec.nominal_height + float(spec.com_offset_home[2]) - cfg.com_lowering
        self.omega = lip_omega(self.com_height)
        feet = spec.foot_pos_home
        self.step_width = cfg.step_width or float(feet[LEFT, 1] - feet[RIGHT, 1])
        self.half_sole = spec.foot_size[0][:2] - cfg.sole_margin
        self.adjust = StepAdjustment(cfg.adjustment, self.omega)

    # ---- Controller protocol ------------------------------------------------------------------
    def reset(self, spec: RobotSpec, state: RobotState) -> None:
        if spec.name != self.spec.name:
            raise ValueError(f"lip_dcm was built for {self.spec.name!r}, reset with {spec.name!r}")
        cfg = self.config
        self.kin = LegKinematics(self.spec)
        half = self.spec.foot_size[0]
        qp_cfg = ForceQPConfig(horizon=1, n_feet=2, per_foot=6, mu=cfg.mu, fz_max=cfg.fz_max * self.mass * GRAVITY,
                               sole_half_length=float(half[0]), sole_half_width=float(half[1]),
                               weight=self.mass * GRAVITY, input_scale=10.0)
        self.wbc = WholeBodyQP(self.kin, qp_cfg, cfg.whole_body)
        self.support = RIGHT  # the first step stands on the right foot and swings the left
        self.step_start = state.time + cfg.start_s  # the start phase ends where a step would begin
        self.step_duration = cfg.step_time
        self.starting = True
        self.footstep = state.foot_pos[LEFT, :2].copy()
        self.liftoff = state.foot_pos.copy()
        self.ground_z = float(np.mean(state.foot_pos[:, 2]))
        self.heading = state.yaw
        self.t_start = state.time
        self.xi0 = None
        self.last_plan = None
        self.v_integral = np.zeros(2)
        self.stats.clear()

    def act(self, state: RobotState, command: Command) -> JointCommand:
        t0 = time.perf_counter()
        self.kin.update(state)
        com, com_vel = self.kin.com(), self.kin.com_velocity()
        xi = dcm(com[:2], com_vel[:2], self.omega)
        self.heading += command.yaw_rate * self.control_dt
        self._integrate_velocity_error(state, command)
        stance = self._stance(state)
        if state.foot_contact.any():  # the ground under the feet that touch it (a hidden step included)
            self.ground_z = float(np.mean(state.foot_pos[state.foot_contact, 2]))
        zmp = self._zmp(state, command, xi, stance)
        out = self._whole_body(state, com, com_vel, zmp, stance)
        self.stats.act_ms.append((time.perf_counter() - t0) * 1e3)
        return out

    def _integrate_velocity_error(self, state: RobotState, command: Command) -> None:
        """The LIP plan walks slower than commanded when the real CoP sits ahead of the planned
        ZMP (torso moments, swing-leg reactions); integral action on the velocity closes the gap."""
        cfg = self.config
        if self.starting:
            return
        rot = rot_z(state.yaw)[:2, :2]
        v = rot.T @ state.base_lin_vel_world[:2]
        err = np.array([command.vx, command.vy]) - v
        if np.abs(err).max() > cfg.velocity_integral_window:
            return
        self.v_integral = np.clip(self.v_integral + cfg.velocity_ki * self.control_dt * err,
                                  -cfg.velocity_integral_max, cfg.velocity_integral_max)

    # ---- stepping -----------------------------------------------------------------------------
    @property
    def swing_leg(self) -> int:
        return 1 - self.support

    def _stance(self, state: RobotState) -> np.ndarray:
        """Which feet carry load now; switches the support at touch-down (planned or early contact)."""
        cfg = self.config
        if self.starting:
            if state.time < self.step_start:
                return np.ones(2, dtype=bool)
            self.starting = False
            self.liftoff[self.swing_leg] = state.foot_pos[self.swing_leg]
        elapsed = state.time - self.step_start
        swing_s = self.step_duration - cfg.double_support
        in_swing = elapsed - cfg.double_support
        sw = self.swing_leg
        landed = elapsed >= self.step_duration or (
            in_swing > cfg.early_touchdown * swing_s and bool(state.foot_contact[sw]))
        if landed:  # the swing foot is the new support; the old one lifts after the double support
            self.support = sw
            self.step_start = state.time
            self.step_duration = cfg.step_time
            self.liftoff[self.swing_leg] = state.foot_pos[self.swing_leg]
            return np.ones(2, dtype=bool)
        if elapsed < cfg.double_support:
            return np.ones(2, dtype=bool)
        stance = np.zeros(2, dtype=bool)
        stance[self.support] = True
        return stance

    def _nominal(self, command: Command, u0: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """Nominal next footstep (world xy), DCM offset (world) and side (+1: the left foot steps)."""
        side = 1.0 if self.swing_leg == LEFT else -1.0
        step = (np.array([command.vx, command.vy]) + self.v_integral) * self.config.step_time
        yaw = self.heading + command.yaw_rate * self.config.step_time
        u_nom = u0 + rot_z(yaw)[:2, :2] @ np.array([step[0], side * self.step_width + step[1]])
        return u_nom, self._dcm_offset(step, side, yaw), side

    def _dcm_offset(self, step: np.ndarray, side: float, yaw: float) -> np.ndarray:
        """The nominal end-of-step DCM offset (world) for a step (heading frame) toward `side`."""
        tau = math.exp(self.omega * self.config.step_time)
        return rot_z(yaw)[:2, :2] @ nominal_dcm_offset(step, self.step_width, tau, side)

    def _zmp(self, state: RobotState, command: Command, xi: np.ndarray, stance: np.ndarray) -> np.ndarray:
        """The desired ZMP (world xy); updates the next footstep and step time on the way."""
        cfg = self.config
        u0 = state.foot_pos[self.support, :2]
        u_nom, b_nom, side = self._nominal(command, u0)
        if self.starting:  # move the DCM to where a periodic step onto the support foot starts
            if self.xi0 is None:
                self.xi0 = xi.copy()
            step = np.array([command.vx, command.vy]) * cfg.step_time
            target = u0 + self._dcm_offset(step, -side, self.heading)  # where the step onto u0 ends
            u = min(1.0, (state.time - self.t_start) / cfg.start_s)
            s, ds = 3 * u**2 - 2 * u**3, (6 * u - 6 * u**2) / cfg.start_s
            xi_d, xi_d_rate = self.xi0 + s * (target - self.xi0), ds * (target - self.xi0)
            zmp = xi_d - xi_d_rate / self.omega + cfg.dcm_gain * (xi - xi_d)
            self.footstep = u_nom
            return self._clamp_to_support(state, zmp, stance)
        elapsed = state.time - self.step_start
        left = self.step_duration - elapsed
        if cfg.step_adjustment and left > cfg.freeze_before_touchdown:
            plan = self.adjust.solve(xi, u0, elapsed, u_nom, cfg.step_time, b_nom, self.heading, side)
            self.last_plan = plan
            if plan.ok:
                self.footstep = plan.footstep
                self.step_duration = max(plan.step_time, elapsed + cfg.freeze_before_touchdown)
            else:
                self.stats.solver_failures += 1
                self.footstep = u_nom
        elif not cfg.step_adjustment:
            self.footstep = u_nom
        # the DCM the nominal plan expects now; the ZMP leans toward the error, inside the sole
        xi_ref = u0 + (self.footstep + b_nom - u0) * math.exp(self.omega * (elapsed - self.step_duration))
        zmp = u0 + cfg.ankle_gain * (xi - xi_ref)
        return self._clamp_to_support(state, zmp, stance)

    def _clamp_to_support(self, state: RobotState, zmp: np.ndarray, stance: np.ndarray) -> np.ndarray:
        """zmp clamped (in the heading frame) to the support sole, or in double support to the box
        spanning both soles; with staggered feet that box reaches beyond their hull, where the
        whole-body QP's CoP rows keep the forces feasible."""
        feet = [i for i in range(2) if stance[i]]
        rot = rot_z(self.heading)[:2, :2]
        if len(feet) == 1:
            foot = state.foot_pos[feet[0], :2]
            return foot + rot @ np.clip(rot.T @ (zmp - foot), -self.half_sole, self.half_sole)
        pts = np.array([rot.T @ state.foot_pos[i, :2] for i in feet])
        lo, hi = pts.min(axis=0) - self.half_sole, pts.max(axis=0) + self.half_sole
        return rot @ np.clip(rot.T @ zmp, lo, hi)

    # ---- whole-body layer ---------------------------------------------------------------------
    def _whole_body(self, state: RobotState, com: np.ndarray, com_vel: np.ndarray, zmp: np.ndarray,
                    stance: np.ndarray) -> JointCommand:
        """The whole-body QP's torques for the LIP's CoM acceleration toward `zmp`, a level torso at
        the heading, the swing sole on its trajectory and the stance soles still; on a solver
        failure (counted) the fallback's."""
        cfg, spec = self.config, self.spec
        com_acc = np.zeros(3)
        com_acc[:2] = self.omega**2 * (com[:2] - zmp)
        z_ref = self.ground_z + self.com_height
        com_acc[2] = cfg.height_kp * (z_ref - com[2]) - cfg.height_kd * com_vel[2]
        torso = (cfg.torso_kp * rotation_error(state.base_rot, rot_z(self.heading))
                 - cfg.torso_kd * state.base_ang_vel_world)
        feet = np.zeros((2, 6))
        for leg in np.flatnonzero(~stance):
            p, v, a = self._swing_target(state, leg)
            feet[leg, :3] = (a + cfg.swing_accel_kp * (p - state.foot_pos[leg])
                             + cfg.swing_accel_kd * (v - state.foot_vel[leg]))
            foot_omega = self.kin.foot_jacobian(leg)[3:] @ self.kin.data.qvel
            feet[leg, 3:] = (cfg.swing_rot_kp * rotation_error(state.foot_rot[leg], rot_z(self.heading))
                             - cfg.swing_rot_kd * foot_omega)
        posture = cfg.posture_kp * (spec.q_home - state.q) - cfg.posture_kd * state.dq
        low, high = spec.torque_envelope(state.dq)
        t_qp = time.perf_counter()
        result = self.wbc.solve(state, WholeBodyTasks(stance, com_acc, torso, feet, posture), low, high)
        self.stats.solve_ms.append((time.perf_counter() - t_qp) * 1e3)
        self.stats.solver_iterations.append(result.iterations)
        tau = result.tau if result.ok else self._fallback_torques(state, stance, low, high)
        if not result.ok:
            self.stats.solver_failures += 1
        zeros = np.zeros(spec.n_joints)
        return JointCommand(state.q.copy(), zeros, zeros, zeros, tau)

    def _fallback_torques(self, state: RobotState, stance: np.ndarray, low: np.ndarray,
                          high: np.ndarray) -> np.ndarray:
        """The weight shared by the stance soles (CoP centred) through -J^T w + bias, and a Cartesian
        PD on the swing sole scaled as a whole into the envelope: one tick without the QP."""
        tau = np.zeros(self.spec.n_joints)
        for leg, joints in enumerate(self.spec.leg_joint_slices):
            if stance[leg]:
                wrench = np.zeros(6)
                wrench[2] = self.mass * GRAVITY / stance.sum()
                tau[joints] = np.clip(self.kin.stance_torque(leg, wrench), low[joints], high[joints])
            else:
                p, v, _ = self._swing_target(state, leg)
                swing = self.kin.swing_torque(leg, state, p, v, self.config.swing, rot_des=rot_z(self.heading))
                tau[joints] = scale_into_limits(swing, low[joints], high[joints])
        return tau

    def _swing_target(self, state: RobotState, leg: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration (world) of the swing sole's trajectory now."""
        cfg = self.config
        swing_s = max(self.step_duration - cfg.double_support, 1e-3)
        t = min(state.time - self.step_start - cfg.double_support, swing_s)
        ground = (float(state.terrain_height(*self.footstep)) if state.terrain_height is not None
                  else self.ground_z)
        target = np.array([self.footstep[0], self.footstep[1], ground - cfg.touchdown_depth])
        return swing_point(self.liftoff[leg], target, cfg.swing_height, swing_s, t)


def make_lip_dcm(spec: RobotSpec, **options) -> object:
    """What `lip_dcm` is on this robot (its profile's lip_scheme): the DCM walker of bipeds, or the
    two-stage LIP/ZMP planner on the stepping stack."""
    from locobench.controllers.profiles import profile_for

    if profile_for(spec, options.get("profile")).lip_scheme == "dcm":
        options.pop("profile", None)  # it chose the scheme; the DCM walker's tuning is its own config
        return LipDcmBiped(spec, **options)
    from locobench.controllers.lip_zmp import lip_zmp

    return lip_zmp(spec, **options)
