"""`lip_dcm` on the biped: DCM walking with online step adjustment (Khadiv / Englsberger style).

Each step starts when a foot touches down; that foot is the support u0 and the other one swings
after a short double support. Every tick:

1. the measured DCM xi = c + c'/w gives, through the step-adjustment QP (controllers/lip.py),
   where the swing foot lands and when the step ends, so that the DCM ends the step at the nominal
   offset from the new foot; a push moves the footstep in the push direction;
2. the ZMP stays at the support foot, nudged toward the DCM error (ankle strategy) inside the sole;
   the LIP turns it into the CoM acceleration w^2 (c - p);
3. the whole-body layer: height PD and torso-orientation PD give the net wrench about the CoM, the
   wrench QP (controllers/wrench_qp.py) spreads it over the stance soles (CoP inside each sole), and
   the legs apply it with -J^T w + bias; the swing foot follows controllers/swing.py with
   Cartesian PD + gravity compensation, scaled as a whole into the torque limits.

The quadruped's `lip_dcm` is the two-stage scheme of controllers/lip_zmp.py; `make_lip_dcm` picks
by the number of legs.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np
from locobench.controllers.base import ControllerStats
from locobench.controllers.leg_control import LegKinematics, SwingGains, scale_into_limits
from locobench.controllers.lip import StepAdjustment, StepAdjustmentConfig, dcm, lip_omega, nominal_dcm_offset
from locobench.controllers.mpc_qp import ForceQPConfig
from locobench.controllers.options import check, check_each, configure
from locobench.controllers.srb import GRAVITY, rot_z, rotation_error
from locobench.controllers.swing import swing_point
from locobench.controllers.wrench_qp import WrenchQP, torso_moment
from locobench.envs.robots import RobotSpec
from locobench.envs.types import Command, JointCommand, RobotState

LEFT, RIGHT = 0, 1


@dataclass(frozen=True)
class LipDcmConfig:
    # 0.3 s steps with the feet 0.14 m apart (home: 0.20): the lateral sway of the DCM walk is most
    # of the velocity error (vx 0.3: lateral RMS 0.117 -> 0.079 m/s with 0.3 s and 0.15 m; with
    # 0.14 m the scenario's vel_rmse is 0.098, measured)
    step_time: float = 0.3  # s, nominal, touch-down to touch-down
    step_width: float | None = 0.14  # m between the feet, sideways; None: as they stand at home
    double_support: float = 0.06  # s at the start of each step with both feet down
    start_s: float = 0.6  # s of double support before the first step, moving the DCM over the first support foot
    step_adjustment: bool = True  # False: nominal footsteps and timing (ankle strategy only)
    adjustment: StepAdjustmentConfig = field(default_factory=StepAdjustmentConfig)
    freeze_before_touchdown: float = 0.1  # s: the footstep stops moving this long before touch-down
    velocity_ki: float = 3.0  # 1/s, integral action on the heading-frame velocity error (steps and DCM offsets)
    velocity_integral_max: float = 0.4  # m/s (vx 0.3: mean deficit 0.061 -> 0.008 m/s with 3.0 / 0.4)
    velocity_integral_window: float = 0.25  # m/s: errors beyond it (a push, a stumble) are not integrated
    dcm_gain: float = 2.0  # k of the DCM tracking law p = xi_d - xi_d'/w + k (xi - xi_d) (start phase)
    # k of p = u0 + k (xi - xi_ref) in single support: k > 1 makes the DCM error decay at (k - 1) w
    ankle_gain: float = 2.0
    sole_margin: float = 0.01  # m, kept between the planned ZMP and the sole's edge
    height_kp: float = 100.0  # 1/s^2, CoM height
    height_kd: float = 20.0
    torso_kp: float = 100.0  # 1/s^2
    torso_kd: float = 20.0
    swing_height: float = 0.06  # m
    touchdown_depth: float = 0.01  # m below the ground: feet land on time
    early_touchdown: float = 0.8  # a swing foot in contact after this fraction of its swing has landed
    mu: float = 0.6
    fz_max: float = 2.0  # per foot, in units of m g
    # force rows before moment rows: the CoM moves by the net force alone, so a torso-moment demand
    # that the soles cannot also meet must not take force from the LIP. With (1, 1, 1, 2, 2, 1) the
    # DCM outran every 0.4 m/s push; the biped's push and hidden-step results over the force weight w
    # (moments 1) are in the LIP/DCM issue note: 20 passes all, its neighbours fail one or two
    wrench_weights: tuple[float, ...] = (20.0, 20.0, 20.0, 1.0, 1.0, 1.0)
    r_weight: float = 1e-4
    # a biped leg is ~5 kg at the foot: the quadruped's (700, 7) is near undamped there and lands
    # the foot centimetres off target; these give about 0.7 damping
    swing: SwingGains = field(default_factory=lambda: SwingGains(kp=(1500.0, 1500.0, 800.0), kd=(80.0, 80.0, 50.0),
                                                                 kp_rot=60.0, kd_rot=3.0))
    # the swing sole held level by the hip-yaw and ankle joints alone: as a Cartesian foot moment
    # through J^T (every leg joint) the G1-shaped leg's moment-to-force coupling drove the lifting
    # foot down (a 5-8 N m pitch moment cost ~30 m/s^2 of its lift, measured) and it scuffed.
    # vx 0.3: vel_rmse 0.107 -> 0.097, touch-down speed 0.50 -> 0.33 m/s, envelope 0.005 -> 0.001
    swing_orientation_joints: bool = True
    # per axis, the share of the swing trajectory's acceleration fed forward through the leg's
    # (base-held) inertia. Off: on this robot the heavy leg's reaction pitches and rolls the torso,
    # which the 0.17 x 0.06 m sole cannot hold (vx 0.3 with (1, 1, 1): torso rate RMS 0.2 -> 1.5
    # rad/s, envelope 0.27, vel_rmse 0.45; (0, 0, 0.5) alone: vel_rmse 0.15; measured)
    swing_feedforward: tuple[float, float, float] = (0.0, 0.0, 0.0)
    control_dt: float = 0.002

    def __post_init__(self) -> None:
        o = "lip_dcm"
        check(o, "step_time", self.step_time, 0.05, 5.0)
        check(o, "step_width", self.step_width, 0.0, 2.0, low_open=True, optional=True)
        check(o, "double_support", self.double_support, 0.0, self.step_time, high_open=True)
        check(o, "start_s", self.start_s, 0.0, 10.0)
        check(o, "freeze_before_touchdown", self.freeze_before_touchdown, 0.0, self.step_time)
        for name in ("velocity_ki", "velocity_integral_max", "velocity_integral_window", "dcm_gain", "ankle_gain",
                     "height_kp", "height_kd", "torso_kp", "torso_kd", "r_weight"):
            check(o, name, getattr(self, name), 0.0)
        check(o, "sole_margin", self.sole_margin, 0.0, 0.1)
        check(o, "swing_height", self.swing_height, 0.0, 0.5)
        check(o, "touchdown_depth", self.touchdown_depth, 0.0, 0.1)
        check(o, "early_touchdown", self.early_touchdown, 0.0, 1.0, low_open=True)
        check(o, "mu", self.mu, 0.0, 2.0, low_open=True)
        check(o, "fz_max", self.fz_max, 0.0, 10.0, low_open=True)
        check_each(o, "wrench_weights", self.wrench_weights, 6, 0.0, low_open=True)
        check_each(o, "swing_feedforward", self.swing_feedforward, 3, 0.0, 1.0)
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
        self.com_height = spec.nominal_height + float(spec.com_offset_home[2])
        self.omega = lip_omega(self.com_height)
        feet = spec.foot_pos_home
        self.step_width = cfg.step_width or float(feet[LEFT, 1] - feet[RIGHT, 1])
        self.half_sole = spec.foot_size[0][:2] - cfg.sole_margin
        self.adjust = StepAdjustment(cfg.adjustment, self.omega)
        self._swing_position_gains = dataclasses.replace(cfg.swing, kp_rot=0.0, kd_rot=0.0)
        names = [n.split("_", 1)[1] for n in spec.joint_names[spec.leg_joint_slices[LEFT]]]
        self._orientation_joints = [i for i, n in enumerate(names) if n in ("hip_yaw", "ankle_pitch", "ankle_roll")]

    # ---- Controller protocol ------------------------------------------------------------------
    def reset(self, spec: RobotSpec, state: RobotState) -> None:
        if spec.name != self.spec.name:
            raise ValueError(f"lip_dcm was built for {self.spec.name!r}, reset with {spec.name!r}")
        cfg = self.config
        self.kin = LegKinematics(self.spec)
        half = self.spec.foot_size[0]
        qp_cfg = ForceQPConfig(horizon=1, n_feet=2, per_foot=6, mu=cfg.mu, fz_max=cfg.fz_max * self.mass * GRAVITY,
                               sole_half_length=float(half[0]), sole_half_width=float(half[1]),
                               r_weight=cfg.r_weight, weight=self.mass * GRAVITY, input_scale=10.0)
        self.qp = WrenchQP(qp_cfg, np.asarray(cfg.wrench_weights))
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
        spanning both soles; with staggered feet that box reaches beyond their hull, where the wrench
        QP's CoP rows keep the forces feasible."""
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
        cfg, spec = self.config, self.spec
        acc = np.zeros(3)
        acc[:2] = self.omega**2 * (com[:2] - zmp)
        z_ref = self.ground_z + self.com_height
        acc[2] = cfg.height_kp * (z_ref - com[2]) - cfg.height_kd * com_vel[2]
        rot = state.base_rot
        inertia = rot @ spec.composite_inertia_home @ rot.T
        moment = torso_moment(inertia, rot, rot_z(self.heading), rot @ state.base_ang_vel_body, cfg.torso_kp,
                              cfg.torso_kd)
        wrench = np.concatenate([self.mass * (acc + np.array([0.0, 0.0, GRAVITY])), moment])
        foot_yaw = np.array([np.arctan2(r[1, 0], r[0, 0]) for r in state.foot_rot])
        t_qp = time.perf_counter()
        result = self.qp.solve(com, state.foot_pos, stance, foot_yaw, wrench)
        self.stats.solve_ms.append((time.perf_counter() - t_qp) * 1e3)
        self.stats.solver_iterations.append(result.iterations)
        forces = result.inputs
        if not result.ok:  # counted, and answered by the weight over the stance feet, CoP centred
            self.stats.solver_failures += 1
            forces = np.zeros((2, 6))
            forces[stance, 2] = self.mass * GRAVITY / stance.sum()
        tau = np.zeros(spec.n_joints)
        for i, joints in enumerate(spec.leg_joint_slices):
            if stance[i]:
                tau[joints] = self.kin.stance_torque(i, forces[i])
            else:
                tau[joints] = self._swing_torque(state, i)
        zeros = np.zeros(spec.n_joints)
        return JointCommand(state.q.copy(), zeros, zeros, zeros, tau)

    def _swing_torque(self, state: RobotState, leg: int) -> np.ndarray:
        cfg = self.config
        swing_s = max(self.step_duration - cfg.double_support, 1e-3)
        t = min(state.time - self.step_start - cfg.double_support, swing_s)
        ground = (float(state.terrain_height(*self.footstep)) if state.terrain_height is not None
                  else self.ground_z)
        target = np.array([self.footstep[0], self.footstep[1], ground - cfg.touchdown_depth])
        p, v, a = swing_point(self.liftoff[leg], target, cfg.swing_height, swing_s, t)
        if cfg.swing_orientation_joints:
            tau = self.kin.swing_torque(leg, state, p, v, self._swing_position_gains)
            jac = self.kin.leg_jacobian(leg)[3:]
            omega = state.base_ang_vel_world + jac @ state.dq[self.spec.leg_joint_slices[leg]]
            moment = (cfg.swing.kp_rot * rotation_error(state.foot_rot[leg], rot_z(self.heading))
                      - cfg.swing.kd_rot * omega)
            own = self._orientation_joints
            tau[own] += jac[:, own].T @ moment
        else:
            tau = self.kin.swing_torque(leg, state, p, v, cfg.swing, rot_des=rot_z(self.heading))
        if any(cfg.swing_feedforward):
            wrench = self.kin.foot_inertia(leg) @ np.concatenate([np.asarray(cfg.swing_feedforward) * a, np.zeros(3)])
            tau = tau + self.kin.leg_jacobian(leg).T @ wrench
        # inside the envelope at the joints' speeds, not the torque limit at rest: scaled to the static
        # limits, joints near their rated speed were still clipped one by one, the lift went with the
        # travel and the recovery steps after 0.35-0.45 m/s backward pushes scuffed (all three fell;
        # now all survive, measured)
        low, high = self.spec.torque_envelope(state.dq)
        joints = self.spec.leg_joint_slices[leg]
        return scale_into_limits(tau, low[joints], high[joints])


def make_lip_dcm(spec: RobotSpec, **options) -> object:
    """The biped DCM walker, or the quadruped's LIP/ZMP two-stage controller."""
    if spec.n_legs == 2:
        return LipDcmBiped(spec, **options)
    from locobench.controllers.lip_zmp import LipZmpQuadruped

    return LipZmpQuadruped(spec, **options)
