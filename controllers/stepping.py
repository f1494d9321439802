"""The stepping stack: what every model-based stepping controller does the same way, once.

A `SteppingStack` is the Controller. Every leg-control tick it runs the gait schedule (with
quicker steps when fast), tracks lift-off and touch-down, plans footholds (Raibert + capture point,
at the terrain map's height where allowed), and maps ground forces to joint torques: stance legs
-J^T f, swing legs a Cartesian PD along a swing trajectory, a planned-stance foot still in the air
reaching down slowly with its force ramped in on contact. At its planner's rate (and at once when
a foot touches down) it builds a `PlanRequest` - the SRB state now, a reference from the command,
the contact schedule over the planner's horizon, footholds - and asks its `ForcePlanner` for the
forces. A failed plan is counted in `solver_failures` and answered by the weight shared over the
stance feet. A plan may carry feedback gains: between plans the forces are then
u = u_plan + K (x - x_pred), x_pred the planned state interpolated to now, instead of a zero-order
hold.

Planners: convex MPC (controllers/convex_mpc.py), NMPC (controllers/nmpc.py), the quadruped's
two-stage LIP/ZMP scheme (controllers/lip_zmp.py). Tuning that differs per robot comes from its ControllerProfile
(controllers/profiles.py).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any, Protocol

import numpy as np
from locobench.controllers.base import ControllerStats
from locobench.controllers.footstep import FootstepConfig, plan_foothold, predicted_hip
from locobench.controllers.gait import Gait, GaitScheduler, make_gait
from locobench.controllers.leg_control import LegKinematics, SwingGains
from locobench.controllers.mpc_qp import shared_weight
from locobench.controllers.options import check, configure
from locobench.controllers.profiles import ControllerProfile, profile_for
from locobench.controllers.srb import GRAVITY, N_STATE, RigidBodyParams, SingleRigidBody, cross3, rot_z, srb_state
from locobench.controllers.swing import swing_point
from locobench.envs.robots import RobotSpec
from locobench.envs.types import Command, JointCommand, RobotState


@dataclass(frozen=True)
class SteppingConfig:
    """Gait, footholds, swing and touch-down: the settings every stepping controller shares. A
    None takes the robot's profile (per gait) or the default named beside it."""

    gait: str | None = None  # None: the profile's default gait
    gait_period: float | None = None  # s; None: the profile's, else the gait's own
    gait_duty: float | None = None  # stance fraction; None: the profile's, else the gait's own
    start_stand_s: float = 0.2  # all feet down this long before the gait starts
    stance_width: float | None = None  # scales the feet's lateral offset from the hips; None: per gait (1)
    see_terrain: bool = True  # footholds at the terrain map's height (RobotState.terrain_height), if there is one
    control_dt: float = 0.002  # s per leg-control tick (act() call)
    swing_height: float | None = None  # m above the higher end of the swing; None: per gait (0.08 unless tuned)
    touchdown_depth: float = 0.01  # m: swing targets end this far below the ground, so feet land on time
    # touch-down: a foot the gait has put in stance that has not touched down yet keeps reaching down
    # at this speed instead of pushing (full stance force on an airborne foot slammed it into the
    # ground at 2.9 m/s median, 26 mm penetration, on the Go1-mass legs); on contact its force ramps in
    reach_speed: float = 0.3  # m/s
    touchdown_ramp_s: float = 0.02  # s
    velocity_ki: float | None = None  # 1/s, integral gain on the heading-frame velocity error; None: per gait (0)
    velocity_integral_max: float = 0.3  # m/s, clamp of that correction
    # ... and below quick_steps_above, clamped to this fraction of the commanded speed: with none there,
    # the trot trailed slow commands by 5-10 % (nmpc 0.45 m/s at 0.5); with the full clamp it wound up
    # while climbing stairs and cost the climb its balance
    slow_integral_fraction: float = 0.25
    period_per_speed: float | None = None  # s per m/s: each cycle is this much shorter per commanded speed
    min_gait_period: float = 0.3  # s
    quick_steps_above: float | None = None  # m/s: above it the period shortens and velocity integral
    # action runs; None: per gait (0.5 unless tuned)
    footstep: FootstepConfig = field(default_factory=FootstepConfig)
    swing: SwingGains | None = None  # None: the profile's

    def __post_init__(self) -> None:
        o = "stepping"
        if self.gait is not None and not isinstance(self.gait, str):
            raise ValueError(f"{o}: gait must be a gait name, got {self.gait!r}")
        check(o, "gait_period", self.gait_period, 0.05, 5.0, optional=True)
        check(o, "gait_duty", self.gait_duty, 0.0, 1.0, low_open=True, optional=True)
        check(o, "start_stand_s", self.start_stand_s, 0.0, 10.0)
        check(o, "stance_width", self.stance_width, 0.0, 3.0, low_open=True, optional=True)
        check(o, "control_dt", self.control_dt, 0.0, 0.1, low_open=True)
        check(o, "swing_height", self.swing_height, 0.0, 0.5, optional=True)
        check(o, "touchdown_depth", self.touchdown_depth, 0.0, 0.1)
        check(o, "reach_speed", self.reach_speed, 0.0, 5.0)
        check(o, "touchdown_ramp_s", self.touchdown_ramp_s, 0.0, 1.0)
        check(o, "velocity_ki", self.velocity_ki, 0.0, 100.0, optional=True)
        check(o, "velocity_integral_max", self.velocity_integral_max, 0.0, 5.0)
        check(o, "slow_integral_fraction", self.slow_integral_fraction, 0.0, 1.0)
        check(o, "period_per_speed", self.period_per_speed, 0.0, 5.0, optional=True)
        check(o, "min_gait_period", self.min_gait_period, 0.0, 5.0, low_open=True)
        check(o, "quick_steps_above", self.quick_steps_above, 0.0, optional=True)


@dataclass
class PlanRequest:
    """What a planner is asked: the state now, where to go and when each foot is down, where.
    `kin` and `schedule` are live (the stack's own model and gait clock): valid during plan() only."""

    state: RobotState
    command: Command
    dt: float  # s per step of the horizon (the planner's step_dt)
    x0: np.ndarray  # (13,) SRB state: roll, pitch, yaw, CoM, angular velocity (world), CoM velocity, -g
    x_ref: np.ndarray  # (N, 13) the heuristic reference at steps 1..N: command from the pose now, height over ground
    contact: np.ndarray  # (N, n_feet) bool: the gait's schedule at steps 0..N-1
    landed: np.ndarray  # (n_feet,) bool: scheduled stance feet that have touched down (the others carry nothing yet)
    stance: np.ndarray  # (n_feet,) bool: this tick's schedule
    feet: np.ndarray  # (n_feet, 3) world: stance feet where they are, swing feet at their footholds
    foot_yaw: np.ndarray  # (n_feet,) rad: each sole's yaw (flat feet's centre-of-pressure rows)
    yaw: float  # heading now
    v_des: np.ndarray  # (3,) world: the velocity to aim for (command plus the velocity integral)
    kin: LegKinematics  # the whole-body model at this state (CoM velocity, Jacobians), for planners needing more
    ground_z: float  # height of the ground under the stance feet
    gait_period: float  # s
    gait_duty: float  # stance fraction of the gait in force now
    schedule: Callable[[float, int], np.ndarray]  # (dt, n) -> (n, n_feet) contact table from now, at other steps

    def node_feet(self, horizon: int, stride: bool = True) -> np.ndarray:
        """(horizon, n_feet, 3) foot positions at steps 0..horizon-1: stance feet where they are,
        swing feet at their footholds, and (`stride`) each later landing within the horizon a
        stride (v_des x gait period) on from the one before, not back on its old spot."""
        n_feet = len(self.feet)
        feet = np.broadcast_to(self.feet, (horizon, n_feet, 3)).copy()
        if not stride:
            return feet
        table = self.contact[:horizon]
        step = self.v_des * self.gait_period
        for i in range(n_feet):
            landings = np.flatnonzero(table[1:, i] & ~table[:-1, i]) + 1
            if not table[0, i]:
                landings = landings[1:]  # the first is at its planned foothold
            for k in landings:
                feet[k:, i] += step
        return feet


@dataclass
class ForcePlan:
    """A planner's answer. forces: (n_feet, per_foot) to apply now (ground on robot). With `gains`
    (n_feet * per_foot, 13) and `x_pred` (13,), the state the plan predicts one step (`dt`) ahead,
    the stack applies forces + K (x - x_pred(t)) between plans, x_pred(t) interpolated from the
    request's x0; `mu` then bounds the corrected forces' tangential components (the friction
    pyramid of the planners' constraint rows) and `fz_max` (N) their normal one; a sole's corrected
    moments are put back inside the sole (centre of pressure), and their torsion within
    `torsion_mu` (m) x fz if given. `foothold_offsets` (n_feet, 2), world xy: a planner that chose
    footholds moves the stack's foothold of each foot in swing by this much, until the next plan."""

    forces: np.ndarray
    ok: bool
    iterations: int = 0
    gains: np.ndarray | None = None
    x_pred: np.ndarray | None = None
    mu: float | None = None
    fz_max: float | None = None
    torsion_mu: float | None = None
    foothold_offsets: np.ndarray | None = None


def _finite(command: JointCommand) -> bool:
    return bool(np.isfinite(command.flat()).all())


class PlanFailed(RuntimeError):
    """Raised by a planner whose solver diverged: the stack counts it like a plan that is not ok
    and answers with its fallback. Any other exception from a planner is a bug and propagates."""


@dataclass
class PlannerContext:
    """What a planner gets at reset: the robot, its rigid-body model, the stats it reports into."""

    spec: RobotSpec
    srb: SingleRigidBody
    stats: ControllerStats
    profile: ControllerProfile


class ForcePlanner(Protocol):
    """Ground forces from a PlanRequest. `period`: s between scheduled plans; `horizon` steps of
    `step_dt` s are what the request's reference and contact schedule cover. A planner appends its
    own solve times (`stats.solve_ms`) and iterations; the stack counts a plan that is not ok."""

    name: str
    period: float
    step_dt: float
    horizon: int

    def reset(self, context: PlannerContext) -> None: ...

    def plan(self, request: PlanRequest) -> ForcePlan: ...

def lateral_partners(spec: RobotSpec) -> list[tuple[int, int, float]]:
    """(leg, its partner across the body, +1 if the leg is the left one else -1): legs whose hips
    are side by side (within a tenth of the hip spacing fore and aft) on opposite sides."""
    hips = spec.hip_pos
    out = []
    for i in range(spec.n_legs):
        for j in range(spec.n_legs):
            wide = abs(hips[i, 1] - hips[j, 1])
            if i != j and hips[i, 1] * hips[j, 1] < 0 and abs(hips[i, 0] - hips[j, 0]) <= 0.1 * wide:
                out.append((i, j, 1.0 if hips[i, 1] > 0 else -1.0))
    return out



class SteppingStack:
    """The Controller of every stepping planner (module docstring)."""

    def __init__(self, spec: RobotSpec, planner: ForcePlanner, config: SteppingConfig | None = None,
                 profile: str | ControllerProfile | None = None):
        self.config = cfg = config or SteppingConfig()
        self.spec = spec
        self.planner = planner
        self.name = planner.name
        self.control_dt = cfg.control_dt
        self.stats = ControllerStats()
        self.profile = profile_for(spec, profile)
        self.flat_feet = spec.foot_type == "flat"
        # each foot site's height above the ground it stands on: the sphere's radius, or 0 for soles
        self._site_height = np.zeros(spec.n_legs) if self.flat_feet else spec.foot_size[:, 0].copy()
        self._sole_half = [(float(h[0]), float(h[1])) for h in spec.foot_size]  # per foot: half length, half width
        self.srb = SingleRigidBody(RigidBodyParams.from_spec(spec), spec.n_legs, wrench_feet=self.flat_feet)
        self.per_foot = self.srb.per_foot
        self._use_gait(cfg.gait or self.profile.default_gait)  # an unknown gait is named here
        self._swing = cfg.swing or self.profile.swing
        self._partners = lateral_partners(spec)
        widths = 2.0 * (spec.foot_size[:, 1] if self.flat_feet else spec.foot_size[:, 0])
        self._crossing_gap = float(widths.max()) + self.profile.crossing_margin

    @property
    def uses_terrain_map(self) -> bool:
        """Footholds at the map's height (see_terrain); records are labelled with it."""
        return self.config.see_terrain

    @property
    def plan_ticks(self) -> int:
        """Leg-control ticks between scheduled plans."""
        return max(1, round(self.planner.period / self.control_dt))

    def _use_gait(self, name: str) -> None:
        """The gait and its profile settings, each overridden by the config where given."""
        cfg, spec = self.config, self.spec
        tuned = self.profile.gait_settings(name)

        def pick(value: float | None, key: str, default: float | None) -> float | None:
            return value if value is not None else tuned.get(key, default)

        profile = self.profile
        self.gait = make_gait(name, profile.gait_table, period=pick(cfg.gait_period, "period", None),
                              duty=pick(cfg.gait_duty, "duty", None))
        self._stance_width = pick(cfg.stance_width, "stance_width", 1.0)
        # each foot's nominal place relative to the base (xy, base frame): the hip plus its offset
        self._hip_body = [spec.hip_pos[i] * np.array([1.0, 1.0, 0.0]) + self._stance_offset(i)
                          for i in range(spec.n_legs)]
        self._velocity_ki = pick(cfg.velocity_ki, "velocity_ki", 0.0)
        self._period_per_speed = pick(cfg.period_per_speed, "period_per_speed", 0.0)
        self._quick_above = pick(cfg.quick_steps_above, "quick_steps_above", profile.quick_steps_above)
        self._swing_height = pick(cfg.swing_height, "swing_height", profile.swing_height)
        gain = pick(cfg.footstep.feedback_gain, "feedback_gain", None)
        limit = profile.foothold_limit if cfg.footstep.max_offset is None else cfg.footstep.max_offset
        self._footstep = replace(cfg.footstep, feedback_gain=gain, max_offset=limit)

    # ---- Controller protocol ------------------------------------------------------------------
    def reset(self, spec: RobotSpec, state: RobotState) -> None:
        if spec is not self.spec and spec.name != self.spec.name:
            raise ValueError(f"{self.name} was built for {self.spec.name!r}, reset with {spec.name!r}")
        self.kin = LegKinematics(self.spec)
        # start from a short all-feet-down phase, then the gait (lifting feet at t = 0 tips the robot)
        stand = make_gait("stand", self.profile.gait_table, period=self.config.start_stand_s)
        self.scheduler = GaitScheduler(stand, t0=state.time)
        self.scheduler.switch(self.gait)
        self._tick = 0
        self._v_integral = np.zeros(2)
        self._queued_for: float | None = None
        self._forces = self._static_forces(np.ones(self.spec.n_legs, dtype=bool))
        # (gains, x0, x_pred - x0, plan time, node dt, mu, fz_max, torsion_mu) of the last plan with gains
        self._feedback: tuple[np.ndarray, np.ndarray, np.ndarray, float, float, float | None, float | None,
                              float | None] | None = None
        self._foothold_offsets: np.ndarray | None = None  # the last plan's, for the feet in swing
        self._liftoff = state.foot_pos.copy()
        self._was_stance = np.ones(self.spec.n_legs, dtype=bool)
        self._landed_at = np.full(self.spec.n_legs, state.time - 1.0)  # time of touch-down; NaN: not yet
        self._ground_z = float(np.mean(state.foot_pos[:, 2] - self._site_height))
        self.stats.clear()
        self.planner.reset(PlannerContext(self.spec, self.srb, self.stats, self.profile))  # fresh solver state

    def act(self, state: RobotState, command: Command) -> JointCommand:
        t0 = time.perf_counter()
        self._adapt_period(state.time, command)
        stance, progress = self.scheduler.phases(state.time)
        touched = self._track_landing(state, stance)
        self._track_liftoff(state, stance)
        self.kin.update(state)  # Jacobians, bias forces and the CoM, once per tick
        footholds = self._footholds(state, command, stance, progress)
        # a foot that touches down between plans has no force in the plan: plan again at once
        scheduled = self._tick % self.plan_ticks == 0
        planning = scheduled or bool(touched.any())
        if scheduled:
            self._update_velocity_integral(state, command)
        if planning:
            self._plan(state, command, footholds, stance)
        self._tick += 1
        planned = footholds
        if self._foothold_offsets is not None:  # the planner's choice, about the stack's own footholds
            footholds = self._moved_footholds(state, footholds, stance)
        out = self._leg_commands(state, stance, progress, footholds)
        if not _finite(out):
            out = self._without_plan_extras(state, stance, progress, planned)
        ms = (time.perf_counter() - t0) * 1e3
        self.stats.act_ms.append(ms)
        if planning:
            self.stats.solve_tick_act_ms.append(ms)
        return out

    def _without_plan_extras(self, state: RobotState, stance: np.ndarray, progress: np.ndarray,
                             footholds: np.ndarray) -> JointCommand:
        """A plan that passed its checks can still make the commands non-finite through its feedback
        gains or moved footholds (an overflow between plans): that plan is counted as failed and
        answered by the weight shared, on the stack's own footholds. Non-finite commands without
        either are a bug, and raise."""
        if self._feedback is None and self._foothold_offsets is None:
            raise RuntimeError(f"{self.name}: non-finite leg commands at t={state.time:.3f} s without a plan's "
                               "feedback or footholds")
        self.stats.solver_failures += 1
        self._forces = self._static_forces(stance & self._landed())
        self._feedback = self._foothold_offsets = None
        out = self._leg_commands(state, stance, progress, footholds)
        if not _finite(out):
            raise RuntimeError(f"{self.name}: non-finite leg commands at t={state.time:.3f} s with the weight shared")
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
            z = state.foot_pos[stance, 2] - self._site_height[stance]
            self._ground_z = float(z.sum() / z.shape[0])  # np.mean's sum and division, without its overhead
        self._was_stance = stance

    def desired(self, state: RobotState, command: Command) -> tuple[float, np.ndarray]:
        """Heading and the velocity the plan aims for (world): the command plus integral action on
        the heading-frame velocity error (unmodelled drag makes a pure MPC trail the command)."""
        yaw = state.yaw
        integral_x, integral_y = self._v_integral.tolist()
        return yaw, rot_z(yaw) @ np.array([command.vx + integral_x, command.vy + integral_y, 0.0])

    def _update_velocity_integral(self, state: RobotState, command: Command) -> None:
        cfg = self.config
        yaw = state.yaw
        c, s = np.cos(yaw), np.sin(yaw)
        v = state.base_lin_vel_world
        v_heading = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1]])
        err = np.array([command.vx, command.vy]) - v_heading
        speed = float(np.hypot(command.vx, command.vy))
        limit = cfg.velocity_integral_max if speed > self._quick_above else \
            min(cfg.velocity_integral_max, cfg.slow_integral_fraction * speed)
        self._v_integral = np.clip(self._v_integral + self._velocity_ki * self.planner.period * err, -limit, limit)

    def _footholds(self, state: RobotState, command: Command, stance: np.ndarray,
                   progress: np.ndarray) -> np.ndarray:
        """Planned touch-down point (world) of every leg; stance legs keep their current one."""
        g = self.scheduler.gait
        yaw, v_des = self.desired(state, command)
        left = self.scheduler.time_left(state.time, (stance, progress))
        height = state.base_pos[2] - self._ground_z
        out = state.foot_pos.copy()
        for i in np.flatnonzero(~stance):
            hip = predicted_hip(self._hip_body[i], state.base_pos,
                                yaw, v_des, command.yaw_rate, left[i], g.stance_s)
            out[i, :2] = plan_foothold(hip, state.base_lin_vel_world, v_des, command.yaw_rate, height, g.stance_s,
                                       self._footstep)
        self._keep_sides(state.yaw, out, stance)
        for i in np.flatnonzero(~stance):
            out[i, 2] = self._site_z(state, out[i], i)
        return out

    def _keep_sides(self, yaw: float, footholds: np.ndarray, stance: np.ndarray) -> None:
        """Keep each swing foot's foothold on its own side of its lateral partner's foot, at least
        `crossing_gap` apart across the heading (in place): the legs collide, and a capture step
        across the other leg would trip over it (the biped after a sideways push)."""
        c, s = math.cos(yaw), math.sin(yaw)
        for i, j, side in self._partners:
            if stance[i]:
                continue
            across = -s * (footholds[i, 0] - footholds[j, 0]) + c * (footholds[i, 1] - footholds[j, 1])
            short = self._crossing_gap - side * across
            if short > 0.0:  # move it along the heading's left axis (-sin yaw, cos yaw)
                footholds[i, 0] -= s * side * short
                footholds[i, 1] += c * side * short

    def _site_z(self, state: RobotState, foothold: np.ndarray, leg: int) -> float:
        """The foot site's height standing at the foothold's xy: on the terrain map where allowed,
        else on the ground the stance feet stand on."""
        ground = (float(state.terrain_height(foothold[0], foothold[1])) if self.config.see_terrain
                  and state.terrain_height else self._ground_z)
        return ground + self._site_height[leg]

    def _moved_footholds(self, state: RobotState, footholds: np.ndarray, stance: np.ndarray) -> np.ndarray:
        """The feet in swing at their footholds plus the plan's offsets, at the ground's height there
        (the terrain map's, where allowed)."""
        out = footholds.copy()
        for i in np.flatnonzero(~stance):
            out[i, :2] += self._foothold_offsets[i]
        self._keep_sides(state.yaw, out, stance)
        for i in np.flatnonzero(~stance):
            out[i, 2] = self._site_z(state, out[i], i)
        return out

    def _stance_offset(self, leg: int) -> np.ndarray:
        """Foot position under the hip at home, relative to the hip (base frame, xy): e.g. the
        quadruped's thigh offset that puts the feet outside the hips."""
        off = self.spec.foot_pos_home[leg] - self.spec.hip_pos[leg]
        return np.array([off[0], off[1] * self._stance_width, 0.0])

    def _static_forces(self, stance: np.ndarray) -> np.ndarray:
        """Fallback plan: the weight shared by the stance feet, straight up."""
        return shared_weight(stance, self.srb.params.mass * GRAVITY, self.per_foot)

    def srb_now(self, state: RobotState) -> np.ndarray:
        """The SRB state of the whole robot now: its CoM (legs included), not the base's."""
        rot = state.base_rot
        com = self.kin.com()
        omega_w = rot @ state.base_ang_vel_body
        v_com = state.base_lin_vel_world + cross3(omega_w, com - state.base_pos)
        return srb_state(rot, com, omega_w, v_com)

    def _request(self, state: RobotState, command: Command, feet: np.ndarray, stance: np.ndarray) -> PlanRequest:
        spec, planner = self.spec, self.planner
        x0 = self.srb_now(state)
        com = x0[3:6]
        yaw, v_des = self.desired(state, command)
        h, dt = planner.horizon, planner.step_dt
        # reference: commanded velocity and yaw rate from the current pose, height over the ground
        x_ref = np.zeros((h, N_STATE))
        steps = np.arange(1, h + 1) * dt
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
        contact = self.scheduler.contact_table(state.time, dt, h)
        foot_yaw = np.array([np.arctan2(r[1, 0], r[0, 0]) for r in state.foot_rot])
        return PlanRequest(state=state, command=command, dt=dt, x0=x0, x_ref=x_ref, contact=contact,
                           landed=self._landed(), stance=stance, feet=feet, foot_yaw=foot_yaw, yaw=yaw,
                           v_des=v_des, kin=self.kin, ground_z=self._ground_z,
                           gait_period=self.scheduler.gait.period, gait_duty=self.scheduler.gait.duty,
                           schedule=lambda step, n: self.scheduler.contact_table(state.time, step, n))

    def _plan(self, state: RobotState, command: Command, feet: np.ndarray, stance: np.ndarray) -> None:
        request = self._request(state, command, feet, stance)
        try:
            plan = self.planner.plan(request)
            ok = plan.ok and bool(np.all(np.isfinite(plan.forces)))
            if plan.foothold_offsets is not None:
                if np.shape(plan.foothold_offsets) != (self.spec.n_legs, 2):
                    raise ValueError(f"{self.name}: foothold_offsets must have shape ({self.spec.n_legs}, 2), "
                                     f"got {np.shape(plan.foothold_offsets)}")
                ok = ok and bool(np.all(np.isfinite(plan.foothold_offsets)))  # a NaN target is a failed plan
            if plan.gains is not None and plan.x_pred is not None:
                ok = ok and bool(np.all(np.isfinite(plan.gains)) and np.all(np.isfinite(plan.x_pred)))
        except PlanFailed:  # a planner's own word that it diverged; any other exception is a bug and propagates
            plan, ok = None, False
        if ok:
            self._forces = plan.forces
            self._foothold_offsets = plan.foothold_offsets
            if plan.gains is not None and plan.x_pred is not None:
                self._feedback = (plan.gains, request.x0, plan.x_pred - request.x0, state.time, request.dt, plan.mu,
                                  plan.fz_max, plan.torsion_mu)
            else:
                self._feedback = None
        else:  # counted, and answered by the weight shared over the feet on the ground
            self.stats.solver_failures += 1
            self._forces = self._static_forces(request.contact[0] & request.landed)
            self._feedback = None
            self._foothold_offsets = None

    def _forces_now(self, state: RobotState, stance: np.ndarray) -> np.ndarray:
        """The plan's forces, corrected by its feedback gains where it has them, and bounded again:
        normal force within [0, fz_max], the friction pyramid |f_x|, |f_y| <= mu fz, and (flat feet)
        the sole's moments (_bound_sole_moments). Per foot in floats: min/max on floats give
        np.minimum/np.maximum's values for finite ones (not NaN's: Python's keep the first
        argument), at a fraction of their cost every tick."""
        if self._feedback is None:
            return self._forces
        gains, x0, x_step, t_plan, dt, mu, fz_max, torsion_mu = self._feedback
        frac = min(1.0, (state.time - t_plan) / dt)
        error = self.srb_now(state) - (x0 + frac * x_step)
        error[2] = (error[2] + np.pi) % (2 * np.pi) - np.pi  # yaw: the short way round
        rows = (self._forces + (gains @ error).reshape(self._forces.shape)).tolist()
        per = len(rows[0])
        for i, row in enumerate(rows):
            if not stance[i]:
                rows[i] = [0.0] * per
                continue
            fz = max(row[2], 0.0)
            row[2] = fz = fz if fz_max is None else min(fz, fz_max)
            if mu is not None:
                limit = mu * fz
                row[0] = min(max(row[0], -limit), limit)
                row[1] = min(max(row[1], -limit), limit)
        if per == 6:
            self._bound_sole_moments(state, rows, torsion_mu)
        return np.array(rows)

    def _bound_sole_moments(self, state: RobotState, wrenches: list[list[float]], torsion_mu: float | None) -> None:
        """Corrected sole moments back inside the sole, in place: the centre of pressure within its
        half length and width (sole frame, at its yaw now), and the torsion within torsion_mu fz if
        given (a foot in the air, fz = 0, gets none)."""
        yaw = np.arctan2(state.foot_rot[:, 1, 0], state.foot_rot[:, 0, 0])
        cos, sin = np.cos(yaw).tolist(), np.sin(yaw).tolist()
        for w, (half_length, half_width), c, s in zip(wrenches, self._sole_half, cos, sin, strict=True):
            fz, mx, my = w[2], w[3], w[4]
            width, length = half_width * fz, half_length * fz
            roll = min(max(c * mx + s * my, -width), width)  # about the sole's x: the CoP's y
            pitch = min(max(-s * mx + c * my, -length), length)
            w[3], w[4] = c * roll - s * pitch, s * roll + c * pitch
            if torsion_mu is not None:
                torsion = torsion_mu * fz
                w[5] = min(max(w[5], -torsion), torsion)

    def _leg_commands(self, state: RobotState, stance: np.ndarray, progress: np.ndarray,
                      footholds: np.ndarray) -> JointCommand:
        spec, cfg, g = self.spec, self.config, self.scheduler.gait
        tau = np.zeros(spec.n_joints)
        landed = self._landed()
        forces = self._forces_now(state, stance)
        for i, joints in enumerate(spec.leg_joint_slices):
            if stance[i] and landed[i]:
                since = state.time - self._landed_at[i]
                ramp = 1.0 if cfg.touchdown_ramp_s <= 0 else min(1.0, since / cfg.touchdown_ramp_s)
                tau[joints] = self.kin.stance_torque(i, ramp * forces[i])
            elif stance[i]:  # late: keep reaching down over the foothold, slowly
                p = np.array([footholds[i, 0], footholds[i, 1], state.foot_pos[i, 2] - self.profile.late_reach])
                tau[joints] = self.kin.swing_torque(i, state, p, np.array([0.0, 0.0, -cfg.reach_speed]), self._swing)
            else:
                t = progress[i] * g.swing_s
                target = footholds[i].copy()
                target[2] -= cfg.touchdown_depth
                p, v, a = swing_point(self._liftoff[i], target, self._swing_height, g.swing_s, t)
                tau[joints] = self.kin.swing_torque(i, state, p, v, self._swing, a_des=a)
        zeros = np.zeros(spec.n_joints)
        return JointCommand(state.q.copy(), zeros, zeros, zeros, tau)


def make_stepping_controller(spec: RobotSpec, planner_factory: Any, config_class: type, options: dict[str, Any],
                             name: str, stepping: SteppingConfig | None = None,
                             planner_config: Any | None = None) -> SteppingStack:
    """A SteppingStack for `planner_factory(config, spec)`, with the flat options of a controller
    string split between the planner's config (`config_class`, on `planner_config`) and the stepping
    config (on `stepping`), and `profile`; an option neither has is named with both lists."""
    own = {f.name for f in dataclasses.fields(config_class)}
    shared = {f.name for f in dataclasses.fields(SteppingConfig)}
    options = dict(options)
    profile = options.pop("profile", None)
    unknown = sorted(set(options) - own - shared)
    if unknown:
        raise ValueError(f"{name}: unknown option(s) {unknown}; expected some of: {', '.join(sorted(own))} (planner), "
                         f"{', '.join(sorted(shared))} (stepping), profile")
    pcfg = configure(name, config_class, planner_config, {k: v for k, v in options.items() if k in own})
    try:
        scfg = configure(name, SteppingConfig, stepping, {k: v for k, v in options.items() if k in shared})
    except ValueError as exc:  # SteppingConfig's range checks name "stepping"; say which controller too
        if str(exc).startswith(f"{name}:"):
            raise
        raise ValueError(f"{name}: {exc}") from exc
    return SteppingStack(spec, planner_factory(pcfg, spec), scfg, profile)
