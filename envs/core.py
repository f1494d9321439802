"""The batched simulation core: N independent episodes of one robot, stepped in one process.

Each env slot owns an MjModel (its terrain, friction and motor gains live there) and an MjData.
The JointCommand motor law runs in MuJoCo's own `dcmotor` actuator: its inputs are (q_des, dq_des,
tau_ff), its controller gains are kp and kd, and its voltage limit bounds the torque to the motor's
torque-speed envelope, so `mj_step(m, d, k)` applies the command at every physics step without a
Python round trip (README "Robots", envs/motors.py).
Observations, rewards and terminations are computed with numpy over the whole batch. The
single-env `LocomotionEnv` is this core with N = 1, so both give the same trajectories.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field, fields, replace

import mujoco
import numpy as np
from locobench.envs.gait_clock import GaitClock
from locobench.envs.metering import ContactMeter
from locobench.envs.motors import INPUTS, KD, KP, flat_torque_to
from locobench.envs.observations import (
    ObservationConfig,
    actor_obs,
    actor_scales,
    actor_size,
    privileged_obs,
    privileged_size,
)
from locobench.envs.rewards import RewardConfig, reward_terms, total_reward
from locobench.envs.robots import RobotSpec, load_robot
from locobench.envs.tasks import CommandConfig, CommandState, PushConfig, PushSchedule, ScheduledPush
from locobench.envs.terrain import SEEDED_TERRAINS, Terrain, TerrainConfig, generate_terrain
from locobench.envs.types import Command, RobotState

TASKS = ("flat", "push", "terrain")
ACTION_MODES = ("position", "motor")
TERRAIN_INFO = ("map", "blind")  # what robot_state() carries of the terrain
MAX_FRICTION_JITTER = 0.5
MAX_COMMAND_LATENCY_S = 1.0
MAX_MOTOR_FLAT_TO = 0.9  # of the no-load speed: a steeper fall than a tenth of it is no motor's
STUMBLE_NORMAL_Z = 0.5  # a foot contact whose normal is within 60 deg of horizontal: the foot hit a riser
FALL_HEIGHT_FRACTION = 0.5  # a fall: base height above the terrain under 50 % of nominal
FALL_TILT_RAD = math.radians(60.0)  # ... or roll or pitch beyond 60 degrees
_SITE = mujoco.mjtObj.mjOBJ_SITE  # looked up once: robot_state() passes it for every foot
_SIN_TILT, _TAN_TILT = math.sin(FALL_TILT_RAD), math.tan(FALL_TILT_RAD)
_BADQPOS, _BADQVEL, _BADQACC = (int(w) for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                                                  mujoco.mjtWarning.mjWARN_BADQACC))


def task_defaults(task: str) -> tuple[CommandConfig, PushConfig | None, TerrainConfig]:
    """Command, push and terrain of each task when the caller gives none (RL-friendly defaults)."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of: {', '.join(TASKS)}")
    command = CommandConfig(sample=True)
    if task == "flat":
        return command, None, TerrainConfig(type="flat")
    if task == "push":
        return command, PushConfig(random=True), TerrainConfig(type="flat")
    return command, None, TerrainConfig(type="rough", level=1, patch_start=0.5, patch_length=6.0, width=6.0)


@dataclass(frozen=True)
class EnvConfig:
    """Everything that defines an episode distribution. None fields take the task's default."""

    robot: str | RobotSpec = "quadruped"
    task: str = "flat"
    control_dt: float = 0.02
    action_mode: str = "position"
    command: CommandConfig | None = None
    push: PushConfig | None = None
    terrain: TerrainConfig | None = None
    max_episode_s: float = 20.0
    friction: float | tuple[float, float] | None = None  # ground friction per episode (range: sampled)
    added_mass: float | tuple[float, float] | None = None  # kg on the torso per episode (range: sampled)
    motor_strength: float | tuple[float, float] | None = None  # scale of every motor's torque per episode
    init_joint_noise: float = 0.0  # rad, uniform noise on the home joint angles at reset
    # relative: the ground's friction is the terrain's times U(1 - j, 1 + j) per episode, where
    # `friction` is not given (an evaluation seed varies it as a real trial's floor would)
    friction_jitter: float = 0.0
    command_latency_s: float = 0.0  # s: an action acts this long after step() (rounded up to physics steps)
    # the motors' torque-speed shape: full torque up to this fraction of the no-load speed, then the
    # line down to zero at it (0: the MJCF's line from the stall torque; envs/motors.py flat_torque_to)
    motor_flat_to: float = 0.0
    terrain_info: str = "map"  # robot_state(): "map" carries the known terrain map, "blind" none
    reward: RewardConfig | None = field(default_factory=RewardConfig)  # None: reward 0, not computed
    observation: ObservationConfig = field(default_factory=ObservationConfig)
    privileged_obs: bool = False  # observations as {"policy": actor, "critic": privileged}
    measure_energy: bool = False  # integrate sum_j |tau_j dq_j| at every physics step (cost of transport)
    gait_clock: GaitClock | None = None  # a contact schedule the actor sees (sin, cos of phase) and is rewarded for
    physics_dt: float | None = None  # None: the robot model's timestep (0.002 s); training may use a coarser one

    def resolved(self) -> EnvConfig:
        """The config with task defaults filled in and every value checked."""
        command, push, terrain = task_defaults(self.task)
        cfg = replace(
            self,
            command=_as(CommandConfig, self.command, command),
            push=_as(PushConfig, self.push, push),
            terrain=_as(TerrainConfig, self.terrain, terrain),
            gait_clock=_as(GaitClock, self.gait_clock, None),
            reward=_as(RewardConfig, self.reward, None),
            observation=_as(ObservationConfig, self.observation, ObservationConfig()),
        )
        if cfg.action_mode not in ACTION_MODES:
            raise ValueError(f"unknown action_mode {cfg.action_mode!r}; expected one of: {', '.join(ACTION_MODES)}")
        if not (math.isfinite(cfg.max_episode_s) and cfg.max_episode_s > 0):
            raise ValueError(f"max_episode_s must be positive, got {cfg.max_episode_s!r}")
        if not (math.isfinite(cfg.control_dt) and cfg.control_dt > 0):
            raise ValueError(f"control_dt must be positive, got {cfg.control_dt!r}")
        if cfg.physics_dt is not None and not (math.isfinite(cfg.physics_dt) and cfg.physics_dt > 0):
            raise ValueError(f"physics_dt must be positive, got {cfg.physics_dt!r}")
        if not (math.isfinite(cfg.friction_jitter) and 0 <= cfg.friction_jitter <= MAX_FRICTION_JITTER):
            raise ValueError(f"friction_jitter must be in [0, {MAX_FRICTION_JITTER}], got {cfg.friction_jitter!r}")
        if not (math.isfinite(cfg.command_latency_s) and 0 <= cfg.command_latency_s <= MAX_COMMAND_LATENCY_S):
            raise ValueError(f"command_latency_s must be in [0, {MAX_COMMAND_LATENCY_S}] s, "
                             f"got {cfg.command_latency_s!r}")
        if not (math.isfinite(cfg.motor_flat_to) and 0 <= cfg.motor_flat_to <= MAX_MOTOR_FLAT_TO):
            raise ValueError(f"motor_flat_to must be in [0, {MAX_MOTOR_FLAT_TO}] of the no-load speed, "
                             f"got {cfg.motor_flat_to!r}")
        if cfg.terrain_info not in TERRAIN_INFO:
            raise ValueError(f"unknown terrain_info {cfg.terrain_info!r}; expected one of: {', '.join(TERRAIN_INFO)}")
        added_mass = _episode_value("added_mass", cfg.added_mass, allow_negative=True)
        if added_mass is not None:
            spec = load_robot(cfg.robot)
            torso = float(spec.model.body_mass[spec.torso_id])
            if min(added_mass if isinstance(added_mass, tuple) else (added_mass,)) <= -torso:
                raise ValueError(f"added_mass {cfg.added_mass!r} kg would leave the robot's torso {spec.torso_body!r} "
                                 f"({torso:.2f} kg) with no mass; it must stay above {-torso:.2f} kg")
        return replace(cfg, friction=_episode_value("friction", cfg.friction), added_mass=added_mass,
                       motor_strength=_episode_value("motor_strength", cfg.motor_strength))


def _episode_value(name: str, value: object, allow_negative: bool = False) -> float | tuple[float, float] | None:
    """None, a number, or a (low, high) range sampled per episode (domain randomisation), checked."""
    if value is None:
        return None
    values = tuple(value) if isinstance(value, (list, tuple)) else (value,)
    ok = len(values) in (1, 2) and all(isinstance(v, (int, float)) and math.isfinite(v) for v in values)
    ok = ok and values == tuple(sorted(values)) and (allow_negative or min(values) > 0)
    if not ok:
        kind = "a number" if allow_negative else "a positive number"
        raise ValueError(f"{name} must be {kind} or a (low, high) range, got {value!r}")
    return float(values[0]) if len(values) == 1 else (float(values[0]), float(values[1]))


def _draw(value: float | tuple[float, float] | None, default: float, rng: np.random.Generator) -> float:
    if value is None:
        return default
    return float(rng.uniform(*value)) if isinstance(value, tuple) else float(value)


def _as(cls: type, value: object, default: object) -> object:
    """Accept a config dataclass, a dict of its fields (gym.make kwargs), or None (default)."""
    if value is None:
        return default
    if isinstance(value, dict):
        unknown = sorted(set(value) - {f.name for f in fields(cls)})
        if unknown:
            raise ValueError(f"{cls.__name__}: unknown field(s) {unknown}; expected some of: "
                             f"{', '.join(f.name for f in fields(cls))}")
        return cls(**value)
    if not isinstance(value, cls):
        raise TypeError(f"expected {cls.__name__} or dict, got {type(value).__name__}")
    return value


@dataclass
class ModelIndex:
    """Ids in one compiled model (terrain geoms are added to the world body, so geom ids shift)."""

    is_terrain: np.ndarray  # (ngeom,) bool
    foot_of_geom: np.ndarray  # (ngeom,) int, -1 if not a foot
    forbidden: np.ndarray  # (ngeom,) bool: robot geoms whose terrain contact is a fall
    ground_geoms: np.ndarray  # terrain geoms at the ground friction (friction randomisation)

    def __post_init__(self) -> None:  # plain lists: per-contact lookups in the step loop are scalar
        self.terrain_list = self.is_terrain.tolist()
        self.foot_list = self.foot_of_geom.tolist()
        self.forbidden_list = [int(b) for b in self.forbidden]


def _index(model: mujoco.MjModel, spec: RobotSpec, terrain: Terrain) -> ModelIndex:
    geom_body = model.geom_bodyid
    is_terrain = geom_body == 0
    foot = np.full(model.ngeom, -1)
    for k, name in enumerate(spec.foot_geoms):
        foot[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)] = k
    ok_bodies = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in spec.contact_ok_bodies}
    ok_bodies |= {int(geom_body[g]) for g in np.flatnonzero(foot >= 0)}
    robot = ~is_terrain
    forbidden = robot & ~np.isin(geom_body, list(ok_bodies))
    ground = np.flatnonzero(is_terrain & np.isclose(model.geom_friction[:, 0], terrain.config.friction))
    return ModelIndex(is_terrain, foot, forbidden, ground)


@dataclass(frozen=True)
class PendingCommand:
    """One env's action as the motors will take it; kp is None in position mode (only q_des is set)."""

    q_des: np.ndarray
    dq_des: np.ndarray | None = None
    kp: np.ndarray | None = None
    kd: np.ndarray | None = None
    tau_ff: np.ndarray | None = None


@dataclass
class Slot:
    """One env of the batch: its model, data, terrain and episode state."""

    model: mujoco.MjModel
    data: mujoco.MjData
    index: ModelIndex
    terrain: Terrain
    terrain_key: tuple
    rng: np.random.Generator
    command: CommandState
    pushes: PushSchedule
    friction: float = 0.9
    step: int = 0  # physics steps since reset
    energy: float = 0.0  # J, integral of |tau . dq| (when measured)
    push_force: np.ndarray = field(default_factory=lambda: np.zeros(3))
    pushing: bool = False
    total_mass: float = 0.0  # kg, this episode's (with any added torso mass)
    motor_strength: float = 1.0
    meter: ContactMeter | None = None  # evaluation envs (measure_energy): contact and motor metrics
    # commands not acting yet (latency, realtime timing): (physics step it acts from, command), in order
    pending: list[tuple[int, PendingCommand]] = field(default_factory=list)

    def bind(self) -> None:
        """Cache views into the model/data (each attribute access of the bindings builds a new array)."""
        m, d = self.model, self.data
        self.qpos, self.qvel, self.actuator_force = d.qpos, d.qvel, d.actuator_force
        self.ctrl = d.ctrl.reshape(m.nu // INPUTS, INPUTS)  # per actuator: q_des, dq_des, tau_ff
        self.kp, self.kd = m.actuator_gainprm[:, KP], m.actuator_gainprm[:, KD]
        self.terrain_floor = self.terrain.floor_z if self.terrain.config.type == "flat" else None

    # copy.deepcopy, pickle and spawned workers copy the model and data: the cached views must be
    # made again on the copies, or writes to them (the motor commands) would never reach MuJoCo
    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in _SLOT_VIEWS}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self.bind()


_SLOT_VIEWS = ("qpos", "qvel", "ctrl", "actuator_force", "kp", "kd")


class LocomotionCore:
    """N episodes of one robot. `reset(i)` and `step(actions)` are all the env classes need."""

    def __init__(self, config: EnvConfig, num_envs: int = 1):
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.config = cfg = config.resolved()
        self.spec = spec = load_robot(cfg.robot)
        self.num_envs = n = num_envs
        self.physics_dt = float(cfg.physics_dt or spec.model.opt.timestep)
        self.n_substeps = round(cfg.control_dt / self.physics_dt)
        self.latency_steps = self.delay_steps(cfg.command_latency_s)
        if self.n_substeps < 1 or abs(self.n_substeps * self.physics_dt - cfg.control_dt) > 1e-9:
            raise ValueError(f"control_dt {cfg.control_dt} must be a multiple of the physics step {self.physics_dt}")
        self.control_dt = self.n_substeps * self.physics_dt
        self.max_steps = math.ceil(cfg.max_episode_s / self.control_dt - 1e-9)  # never short of max_episode_s
        nj, nf = spec.n_joints, spec.n_legs
        self.n_action = nj if cfg.action_mode == "position" else 5 * nj
        clock = cfg.gait_clock
        if clock is not None and len(clock.offsets) != nf:
            raise ValueError(f"gait_clock has {len(clock.offsets)} offsets, robot {spec.name!r} has {nf} legs")
        self.actor_dim = actor_size(nj, nj, clock is not None)
        self.privileged_dim = privileged_size(nf, cfg.observation)
        self._mg = spec.total_mass * float(np.linalg.norm(spec.model.opt.gravity))
        self._scan = cfg.observation.scan_points()
        self._fall_height = FALL_HEIGHT_FRACTION * spec.nominal_height
        self._reward_weights = cfg.reward.weights() if cfg.reward is not None else None
        self._kp, self._kd = np.array(spec.kp), np.array(spec.kd)
        # index arrays as slices where contiguous (as in both shipped robots): much cheaper in the step
        self._qi, self._vi = _fast_index(spec.qpos_idx), _fast_index(spec.dof_idx)
        self._ai = _fast_index(spec.actuator_idx)
        self._compiled: dict[tuple, tuple[mujoco.MjModel, Terrain, ModelIndex]] = {}
        ranges = self._command_ranges(cfg.command)
        self.slots: list[Slot] = []
        for _ in range(n):
            model, terrain, index, key = self._model_for(cfg.terrain, 0)
            slot = Slot(model, mujoco.MjData(model), index, terrain, key, np.random.default_rng(),
                        CommandState(cfg.command, ranges), PushSchedule(cfg.push or PushConfig(), self.physics_dt))
            slot.bind()
            self.slots.append(slot)
        # batch buffers, refreshed by _gather()
        self.qpos = np.zeros((n, spec.model.nq))
        self.qvel = np.zeros((n, spec.model.nv))
        self.rot = np.zeros((n, 3, 3))
        self._rot_flat = self.rot.reshape(n, 9)  # views: mju_quat2Mat writes into self.rot
        self.tau = np.zeros((n, nj))
        self.foot_contact = np.zeros((n, nf), dtype=bool)
        self.n_forbidden = np.zeros(n, dtype=np.int64)
        self.n_collisions = np.zeros(n, dtype=np.int64)
        # the simulation blew up (MuJoCo found a NaN, an Inf or a huge qpos, qvel or qacc and reset the
        # data, or a state is not finite): the episode ends as terminated, and its numbers mean nothing
        self.diverged = np.zeros(n, dtype=bool)
        self.base_terrain_height = np.zeros(n)
        self.command = np.zeros((n, 3))
        self.v_heading = np.zeros((n, 3))
        self.last_action = np.zeros((n, self.n_action))
        self.prev_action = np.zeros((n, self.n_action))
        self.dq_prev = np.zeros((n, nj))
        self.air_time = np.zeros((n, nf))
        self.episode_steps = np.zeros(n, dtype=np.int64)
        self.foot_z = np.zeros((n, nf))  # foot site heights (world), one physics step behind qpos
        self.foot_stumble = np.zeros((n, nf), dtype=bool)  # feet touching a near-vertical face (when tracked)
        self._track_stumble = cfg.reward is not None and cfg.reward.feet_stumble != 0.0
        self._foot_sites = list(spec.foot_site_ids)
        self._gather_foot_z = clock is not None and cfg.reward is not None  # only the clock's rewards read it
        self._obs_scales = actor_scales(cfg.observation, nj, nj, clock is not None)
        self.reward_terms = np.zeros((n, 0))  # (N, n_terms) of the last step; names: rewards.term_dict

    def delay_steps(self, delay_s: float) -> int:
        """Physics steps that cover delay_s (a command cannot act between steps)."""
        return math.ceil(delay_s / self.physics_dt - 1e-9)

    # ---- copies (deepcopy, pickle, spawn) -----------------------------------------------------
    def __getstate__(self) -> dict:
        """Views into the batch arrays are not copied as views: they are made again on the copy."""
        return {k: v for k, v in self.__dict__.items() if k not in ("_rot_flat", "w_body")}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._rot_flat = self.rot.reshape(self.num_envs, 9)
        if hasattr(self, "heading_cs"):  # derived quantities existed: recompute them on this copy's arrays
            self.derive()

    def _command_ranges(self, command: CommandConfig) -> np.ndarray:
        return np.array(command.ranges or self.spec.command_ranges, dtype=np.float64)

    # ---- models -------------------------------------------------------------------------------
    def _model_for(self, terrain_cfg: TerrainConfig, seed: int) -> tuple[mujoco.MjModel, Terrain, ModelIndex, tuple]:
        """A private robot + terrain model for one slot. Terrains that are the same for every seed
        are compiled once and copied; seeded ones (rough, stepping stones) are compiled per episode
        and not kept, so memory stays flat over any number of resets."""
        seeded = terrain_cfg.type in SEEDED_TERRAINS
        key = (terrain_cfg, seed if seeded else 0)
        if key in self._compiled:
            model, terrain, index = self._compiled[key]
            return copy.copy(model), terrain, index, key
        terrain = generate_terrain(terrain_cfg, key[1])
        mjspec = self.spec.mjspec()
        terrain.add_to_spec(mjspec)
        model = mjspec.compile()
        model.opt.timestep = self.physics_dt
        _install_motor_model(model, self.spec)
        flat_torque_to(model, self.spec.actuator_idx, self.config.motor_flat_to)
        index = _index(model, self.spec, terrain)
        if seeded:
            return model, terrain, index, key
        self._compiled[key] = (model, terrain, index)
        return copy.copy(model), terrain, index, key

    # ---- reset --------------------------------------------------------------------------------
    def seed(self, i: int, seed: int | None) -> None:
        self.slots[i].rng = np.random.default_rng(seed)

    def reset(self, i: int, terrain: TerrainConfig | None = None, command: CommandConfig | None = None) -> None:
        """Start a new episode in slot i, drawing everything random from the slot's generator.

        `terrain` and `command` replace the config's for this episode (an RL terrain curriculum
        sends its obstacle crossings forward)."""
        cfg, spec, slot = self.config, self.spec, self.slots[i]
        command = cfg.command if command is None else command
        if command is not slot.command.config:
            slot.command = CommandState(command, self._command_ranges(command))
        rng = slot.rng
        terrain = cfg.terrain if terrain is None else terrain
        terrain_seed = int(rng.integers(2**31))
        key = (terrain, terrain_seed if terrain.type in SEEDED_TERRAINS else 0)
        if key != slot.terrain_key:
            slot.model, slot.terrain, slot.index, slot.terrain_key = self._model_for(terrain, terrain_seed)
            slot.data = mujoco.MjData(slot.model)
            slot.bind()
        m, d = slot.model, slot.data
        slot.friction = self._set_friction(slot, rng)
        mujoco.mj_resetData(m, d)
        # domain randomisation: torso payload and motor strength (torque = strength * PD law)
        added = _draw(cfg.added_mass, 0.0, rng)
        m.body_mass[spec.torso_id] = spec.model.body_mass[spec.torso_id] + added
        slot.total_mass = spec.total_mass + added
        slot.motor_strength = _draw(cfg.motor_strength, 1.0, rng)
        # motor mode leaves the last command's gains in the model: start every episode holding home
        slot.kp[self._ai] = self._kp * slot.motor_strength
        slot.kd[self._ai] = self._kd * slot.motor_strength
        slot.ctrl[self._ai] = 0.0
        slot.ctrl[self._ai, 0] = spec.q_home
        d.qpos[:] = spec.home_qpos
        d.qpos[2] = spec.nominal_height + float(slot.terrain.height(0.0, 0.0, include_hidden=True))
        if cfg.init_joint_noise > 0:
            d.qpos[self._qi] += rng.uniform(-cfg.init_joint_noise, cfg.init_joint_noise, spec.n_joints)
            _lift_out_of_ground(m, d, slot.index.terrain_list)
        mujoco.mj_forward(m, d)
        slot.step, slot.energy = 0, 0.0
        if cfg.measure_energy:
            slot.meter = ContactMeter(m, slot.index.foot_list, slot.index.terrain_list, spec.foot_site_ids,
                                      spec.actuator_idx, self._vi, self.physics_dt,
                                      weight=slot.total_mass * float(-m.opt.gravity[2]))
        slot.push_force, slot.pushing = np.zeros(3), False
        slot.pending.clear()
        slot.command.reset(rng)
        slot.pushes.reset(rng)
        self.command[i] = slot.command.value
        self.last_action[i] = 0.0
        self.prev_action[i] = 0.0
        self.air_time[i] = 0.0
        self.episode_steps[i] = 0
        self._gather_one(i)
        self.dq_prev[i] = self.qvel[i, self._vi]

    def _set_friction(self, slot: Slot, rng: np.random.Generator) -> float:
        nominal, jitter = slot.terrain.config.friction, self.config.friction_jitter
        if self.config.friction is None and jitter == 0:
            return nominal
        if self.config.friction is None:
            mu = nominal * float(rng.uniform(1.0 - jitter, 1.0 + jitter))
        else:
            mu = _draw(self.config.friction, nominal, rng)
        slot.model.geom_friction[slot.index.ground_geoms, 0] = mu
        return mu

    # ---- step ---------------------------------------------------------------------------------
    def check_actions(self, actions: np.ndarray) -> np.ndarray:
        """(N, n_action) float64 actions; a wrong shape, NaN/inf or negative gain is named."""
        a = np.asarray(actions, dtype=np.float64)
        if a.shape != (self.num_envs, self.n_action):
            raise ValueError(f"action has shape {a.shape}, expected {(self.num_envs, self.n_action)} "
                             f"({self.config.action_mode} mode)")
        if not math.isfinite(a.sum()):  # one reduction; the slow search runs only on a bad action
            bad = np.argwhere(~np.isfinite(a))[0]
            where = tuple(int(b) for b in bad)
            raise ValueError(f"action contains a non-finite value {a[where]!r} at index {where}")
        if self.config.action_mode == "motor":
            nj = self.spec.n_joints
            gains = a[:, 2 * nj : 4 * nj]
            if gains.min() < 0:
                k = int(np.argmin(gains.min(axis=0)))
                name = "kp" if k < nj else "kd"
                joint = self.spec.joint_names[k % nj]
                raise ValueError(f"{name} must be >= 0, got {gains.min()!r} for joint {joint!r}")
        return a

    def step(self, actions: np.ndarray, active: np.ndarray | None = None, delay_steps: int = 0) -> None:
        """Apply one control step (n_substeps physics steps) to every active env, then refresh the
        batch state and the commands.

        The actions act after `command_latency_s` plus `delay_steps` physics steps (the runner's
        realtime timing passes the controller's compute time); until then the previous ones do."""
        actions = self.check_actions(actions)
        ai, nj = self._ai, self.spec.n_joints
        motor = self.config.action_mode == "motor"
        if not motor:
            q_des = self.spec.q_home + self.spec.action_scale * np.clip(actions, -1.0, 1.0)
        else:
            q_des, dq_des = actions[:, :nj], actions[:, nj : 2 * nj]
            kp, kd, tau_ff = actions[:, 2 * nj : 3 * nj], actions[:, 3 * nj : 4 * nj], actions[:, 4 * nj :]
        envs = range(self.num_envs) if active is None else np.flatnonzero(active).tolist()
        self.dq_prev[:] = self.qvel[:, self._vi]
        self.prev_action[:] = self.last_action
        delay = self.latency_steps + int(delay_steps)
        for i in envs:
            slot = self.slots[i]
            if delay == 0 and not slot.pending:
                ctrl = slot.ctrl
                if motor:  # motor strength scales the commanded torque: the gains and the feed-forward
                    strength = slot.motor_strength
                    slot.kp[ai] = kp[i] * strength
                    slot.kd[ai] = kd[i] * strength
                    ctrl[ai, 1] = dq_des[i]
                    ctrl[ai, 2] = tau_ff[i] * strength
                ctrl[ai, 0] = q_des[i]
            else:
                command = (PendingCommand(q_des[i].copy(), dq_des[i].copy(), kp[i].copy(), kd[i].copy(),
                                          tau_ff[i].copy()) if motor else PendingCommand(q_des[i].copy()))
                due = max(slot.step + delay, slot.pending[-1][0] if slot.pending else 0)  # never overtakes
                slot.pending.append((due, command))
            self._advance_one(i)
        if active is None:
            self.episode_steps += 1
            self.last_action[:] = actions
        else:
            self.episode_steps[active] += 1
            self.last_action[active] = actions[active]

    def hold(self) -> None:
        """One control step of every env with no new action: the motors keep the last command (and
        take any still pending when its time comes). The realtime runner's tick while a controller
        is still computing."""
        self.dq_prev[:] = self.qvel[:, self._vi]
        for i in range(self.num_envs):
            self._advance_one(i)
        self.episode_steps += 1

    def _advance_one(self, i: int) -> None:
        slot = self.slots[i]
        self._advance(slot)
        slot.pushes.advance(slot.step, slot.rng)
        self._gather_one(i)
        self.command[i] = slot.command.update(slot.step * self.physics_dt, self.rot[i], slot.rng)

    def _advance(self, slot: Slot) -> None:
        """n_substeps physics steps; split where a push starts or ends, single steps for energy."""
        m, d, k = slot.model, slot.data, self.n_substeps
        push = slot.pushes.current(slot.step)
        end = slot.step + k
        if (not self.config.measure_energy and not slot.pushing and not slot.pending
                and (push is None or push.start_step >= end)):
            mujoco.mj_step(m, d, k)
            slot.step = end
            return
        while slot.step < end:
            self._apply_due_commands(slot)
            push = slot.pushes.current(slot.step)
            if push is not None and push.start_step <= slot.step:
                self._apply_push(slot, push)
                stop = min(end, push.end_step)
            else:
                self._clear_push(slot)
                stop = end if push is None else min(end, push.start_step)
            if slot.pending:
                stop = min(stop, slot.pending[0][0])
            n = stop - slot.step
            if self.config.measure_energy:
                meter = slot.meter
                for _ in range(n):
                    mujoco.mj_step(m, d)
                    slot.energy += float(np.abs(d.actuator_force[self._ai] * d.qvel[self._vi]).sum()) * self.physics_dt
                    meter.step(d)
            else:
                mujoco.mj_step(m, d, n)
            slot.step += n
        push = slot.pushes.current(slot.step)
        if push is None or push.start_step > slot.step:
            self._clear_push(slot)

    def _apply_due_commands(self, slot: Slot) -> None:
        """Hand the motors every pending command whose time has come, in order."""
        ai = self._ai
        while slot.pending and slot.pending[0][0] <= slot.step:
            command = slot.pending.pop(0)[1]
            if command.kp is not None:
                strength = slot.motor_strength
                slot.kp[ai] = command.kp * strength
                slot.kd[ai] = command.kd * strength
                slot.ctrl[ai, 1] = command.dq_des
                slot.ctrl[ai, 2] = command.tau_ff * strength
            slot.ctrl[ai, 0] = command.q_des

    def _apply_push(self, slot: Slot, push: ScheduledPush) -> None:
        if push.force is None:  # direction fixed in the heading frame at push start
            w, x, y, z = slot.qpos[3:7]
            heading = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
            ang = heading + math.radians(push.dir_deg)
            mag = slot.total_mass * push.dv / (push.n_steps * self.physics_dt)
            push.force = np.array([mag * math.cos(ang), mag * math.sin(ang), 0.0])
        slot.data.xfrc_applied[self.spec.torso_id, :3] = push.force
        slot.push_force, slot.pushing = push.force, True

    def _clear_push(self, slot: Slot) -> None:
        if slot.pushing:
            slot.data.xfrc_applied[self.spec.torso_id, :3] = 0.0
            slot.push_force, slot.pushing = np.zeros(3), False

    # ---- batch state --------------------------------------------------------------------------
    def _gather_one(self, i: int) -> None:
        """Copy env i's state into the batch arrays; classify its contacts with plain lists."""
        slot = self.slots[i]
        d, idx = slot.data, slot.index
        self.qpos[i] = slot.qpos
        self.qvel[i] = slot.qvel
        warning = d.warning
        self.diverged[i] = bool(warning[_BADQPOS].number or warning[_BADQVEL].number or warning[_BADQACC].number
                                or not math.isfinite(float(slot.qpos.sum() + slot.qvel.sum())))
        mujoco.mju_quat2Mat(self._rot_flat[i], slot.qpos[3:7])  # xmat lags qpos by one mj_step
        self.tau[i] = slot.actuator_force[self._ai]
        flags = [False] * self.spec.n_legs
        walls = [False] * self.spec.n_legs if self._track_stumble else None
        forbidden = collisions = 0
        if d.ncon:
            normal_z = d.contact.frame[:, 2].tolist() if walls is not None else None
            terrain = idx.terrain_list
            for k, (g1, g2) in enumerate(d.contact.geom.tolist()):
                if not (terrain[g1] or terrain[g2]):  # two legs touching: no ground contact, no fall
                    continue
                robot = g2 if terrain[g1] else g1
                foot = idx.foot_list[robot]
                if foot >= 0:
                    flags[foot] = True
                    if normal_z is not None and abs(normal_z[k]) < STUMBLE_NORMAL_Z:
                        walls[foot] = True
                else:
                    collisions += 1
                    forbidden += idx.forbidden_list[robot]
        self.foot_contact[i] = flags
        if walls is not None:
            self.foot_stumble[i] = walls
        if self._gather_foot_z:
            self.foot_z[i] = d.site_xpos[self._foot_sites, 2]
        self.n_forbidden[i], self.n_collisions[i] = forbidden, collisions
        floor = slot.terrain_floor
        self.base_terrain_height[i] = (floor if floor is not None
                                       else slot.terrain.height(slot.qpos[0], slot.qpos[1], include_hidden=True))

    def derive(self) -> None:
        """Batch quantities that observations, rewards and terminations share."""
        rot, v = self.rot, self.qvel[:, 0:3]
        self.w_body = self.qvel[:, 3:6]
        self.gravity_body = -rot[:, 2, :]
        # heading frame: rotate by -yaw, with cos/sin of yaw read off the first column of R
        cs = rot[:, 0:2, 0] / np.hypot(rot[:, 0, 0], rot[:, 1, 0])[:, None]
        vh = self.v_heading
        vh[:, 0] = np.add.reduce(cs * v[:, 0:2], axis=1)
        vh[:, 1] = cs[:, 0] * v[:, 1] - cs[:, 1] * v[:, 0]
        vh[:, 2] = v[:, 2]
        self.heading_cs = cs
        self.yaw_rate = np.add.reduce(rot[:, 2, :] * self.w_body, axis=1)

    def evaluate(self, contact_before: np.ndarray, stepped: np.ndarray | None = None) -> tuple:
        """(observations, rewards, terminated, truncated) of the whole batch after a step; `stepped`
        masks the envs that did step (the others were just reset)."""
        self.derive()
        fell = self.terminated()
        reward = self.rewards(fell, contact_before, stepped)
        obs = self.observations()
        if self.diverged.any():  # a NaN handed on would poison a whole training batch
            reward = np.where(self.diverged, 0.0, reward)
            obs = ({k: _zero_diverged(v, self.diverged) for k, v in obs.items()} if isinstance(obs, dict)
                   else _zero_diverged(obs, self.diverged))
        return obs, reward, fell, self.truncated()

    def terminated(self) -> np.ndarray:
        """A fall: base too low over the terrain, roll/pitch beyond 60 deg, or a forbidden contact."""
        g = self.rot[:, 2, :]  # world z in body axes: pitch = asin(-g_x), roll = atan2(g_y, g_z)
        low = self.qpos[:, 2] - self.base_terrain_height < self._fall_height
        # |pitch| > 60 deg: |g_x| > sin 60;  |roll| > 60 deg: |g_y| > tan 60 * g_z (or g_z <= 0)
        tilted = (np.abs(g[:, 0]) > _SIN_TILT) | (np.abs(g[:, 1]) >= _TAN_TILT * g[:, 2])
        return low | tilted | (self.n_forbidden > 0) | self.diverged

    def truncated(self) -> np.ndarray:
        return self.episode_steps >= self.max_steps

    def rewards(self, fell: np.ndarray, contact_before: np.ndarray, stepped: np.ndarray | None = None) -> np.ndarray:
        """The RL reward of the last step (zeros when the config has no reward)."""
        if self.config.reward is None:
            return np.zeros(self.num_envs)
        dt = self.control_dt
        touchdown = self.foot_contact > contact_before  # in contact now, not before
        if stepped is None:
            self.air_time += dt
        else:
            self.air_time[stepped] += dt
        air_at_touchdown = self.air_time * touchdown
        self.air_time *= ~self.foot_contact
        clock = self.config.gait_clock
        t = self.episode_steps * dt
        desired = None if clock is None else clock.desired_contact(t)
        reward = self.config.reward
        reference = (None if clock is None or reward.feet_swing_height == 0.0
                     else clock.swing_height(t, reward.clearance_target))
        self.reward_terms = reward_terms(
            reward, lin_vel_heading=self.v_heading, ang_vel_body=self.w_body,
            yaw_rate=self.yaw_rate, gravity_body=self.gravity_body, command=self.command,
            tau_rel=self.tau / self.spec.torque_limit, dq=self.qvel[:, self._vi], dq_prev=self.dq_prev,
            action=self.last_action, action_prev=self.prev_action, air_time_at_touchdown=air_at_touchdown,
            touchdown=touchdown, n_collisions=self.n_collisions, fell=fell, dt=dt,
            foot_contact=self.foot_contact, desired_contact=desired,
            foot_clearance=self.foot_z - self.base_terrain_height[:, None],
            base_height_error=self.qpos[:, 2] - self.base_terrain_height - self.spec.nominal_height,
            swing_reference=reference, foot_stumble=self.foot_stumble if self._track_stumble else None,
        )
        return total_reward(reward, self._reward_weights, self.reward_terms, dt)

    # ---- observations -------------------------------------------------------------------------
    def observations(self) -> np.ndarray | dict[str, np.ndarray]:
        """Actor observations (N, actor_dim), or {"policy", "critic"} with privileged_obs."""
        if self.config.action_mode == "position":
            last = self.last_action
        else:  # motor mode: the applied torques, normalised, stand in for the 60-number command
            last = self.tau / self.spec.torque_limit
        q_rel = self.qpos[:, self._qi] - self.spec.q_home
        clock = self.config.gait_clock
        obs = actor_obs(self.config.observation, self._obs_scales, self.gravity_body, self.w_body, q_rel,
                        self.qvel[:, self._vi], last, self.command,
                        None if clock is None else clock.features(self.episode_steps * self.control_dt))
        if not self.config.privileged_obs:
            return obs
        return {"policy": obs, "critic": self.privileged()}

    def privileged(self) -> np.ndarray:
        """Base velocity, contacts, friction, push force and a height scan: for critics only."""
        c, s = self.heading_cs[:, 0], self.heading_cs[:, 1]
        scan = np.zeros((self.num_envs, self.config.observation.n_scan))
        for i, slot in enumerate(self.slots):
            px = self.qpos[i, 0] + c[i] * self._scan[:, 0] - s[i] * self._scan[:, 1]
            py = self.qpos[i, 1] + s[i] * self._scan[:, 0] + c[i] * self._scan[:, 1]
            scan[i] = self.qpos[i, 2] - slot.terrain.height(px, py) - self.spec.nominal_height
        friction = np.array([slot.friction for slot in self.slots])
        push = np.array([slot.push_force for slot in self.slots]) / self._mg
        v_body = np.einsum("nji,nj->ni", self.rot, self.qvel[:, 0:3])
        randomisation = np.array([[slot.total_mass / self.spec.total_mass - 1.0, slot.motor_strength]
                                  for slot in self.slots])
        return privileged_obs(self.config.observation, v_body, self.foot_contact.astype(np.float64),
                              friction, push, randomisation, scan)

    # ---- for model-based controllers ----------------------------------------------------------
    def robot_state(self, i: int = 0) -> RobotState:
        """The true simulator state of env i, in the form controllers read.

        mj_step leaves positions-derived quantities (xmat, site positions, cvel) one integration
        behind qpos/qvel, so kinematics and velocities are recomputed here (nothing that the next
        mj_step reads is changed). Contact flags and forces are those that acted during the last
        physics step, as a force sensor would report them.
        """
        slot, spec = self.slots[i], self.spec
        m, d = slot.model, slot.data
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_comVel(m, d)
        rot = d.xmat[spec.torso_id].reshape(3, 3).copy()
        v_world = d.qvel[0:3].copy()
        sites = spec.foot_site_ids
        foot_vel = np.zeros((spec.n_legs, 3))
        vel6 = np.zeros(6)
        for k, s in enumerate(sites):
            mujoco.mj_objectVelocity(m, d, _SITE, s, vel6, 0)
            foot_vel[k] = vel6[3:]
        force, contact = self._foot_forces(slot)
        foot_pos = d.site_xpos[sites].copy()
        known = slot.terrain.known_map if self.config.terrain_info == "map" else None
        return RobotState(
            time=slot.step * self.physics_dt,
            base_pos=d.qpos[0:3].copy(),
            base_quat=d.qpos[3:7].copy(),
            base_rot=rot,
            base_lin_vel_world=v_world,
            base_lin_vel_body=rot.T @ v_world,
            base_ang_vel_body=d.qvel[3:6].copy(),
            q=d.qpos[self._qi].copy(),
            dq=d.qvel[self._vi].copy(),
            foot_pos=foot_pos,
            foot_vel=foot_vel,
            foot_rot=d.site_xmat[sites].reshape(-1, 3, 3).copy(),
            foot_contact=contact,
            foot_force=force,
            foot_terrain_height=(np.asarray(known.height(foot_pos[:, 0], foot_pos[:, 1]), dtype=np.float64)
                                 if known is not None else np.full(spec.n_legs, np.nan)),
            terrain_height=known.height if known is not None else None,
            terrain_info=self.config.terrain_info,
        )

    def _foot_forces(self, slot: Slot) -> tuple[np.ndarray, np.ndarray]:
        """Ground-on-foot contact force per foot (world), summed over its contacts."""
        m, d, idx = slot.model, slot.data, slot.index
        force = np.zeros((self.spec.n_legs, 3))
        contact = np.zeros(self.spec.n_legs, dtype=bool)
        if not d.ncon:
            return force, contact
        local = np.zeros(6)
        contacts = d.contact  # one view of the contact arrays (each attribute access builds one)
        frames = contacts.frame
        foot_of, is_terrain = idx.foot_list, idx.terrain_list
        for c, (g1, g2) in enumerate(contacts.geom.tolist()):
            if not (is_terrain[g1] or is_terrain[g2]):  # two legs touching: no ground force
                continue
            foot, sign = (foot_of[g2], 1.0) if is_terrain[g1] else (foot_of[g1], -1.0)
            if foot < 0:
                continue
            mujoco.mj_contactForce(m, d, c, local)
            # contact frame rows are the normal and tangents; the force acts on geom2 along +normal
            force[foot] += sign * (frames[c].reshape(3, 3).T @ local[:3])
            contact[foot] = True
        return force, contact

    def current_command(self, i: int = 0) -> Command:
        vx, vy, yaw = self.command[i]
        return Command(float(vx), float(vy), float(yaw))


def _zero_diverged(obs: np.ndarray, diverged: np.ndarray) -> np.ndarray:
    """The observations with the diverged envs' rows zeroed (their state means nothing)."""
    out = obs.copy()
    out[diverged] = 0.0
    return out


def _lift_out_of_ground(m: mujoco.MjModel, d: mujoco.MjData, terrain: list[bool]) -> None:
    """Raise the base by the deepest terrain contact's penetration, so that noisy joint angles start
    the robot touching the ground rather than inside it (a buried foot is an impact at t = 0); two
    legs touching each other lift nothing."""
    mujoco.mj_forward(m, d)
    depths = [-dist for (g1, g2), dist in zip(d.contact.geom[: d.ncon].tolist(), d.contact.dist[: d.ncon].tolist(),
                                               strict=True) if terrain[g1] or terrain[g2]]
    if depths and max(depths) > 0:
        d.qpos[2] += max(depths)


def _fast_index(idx: np.ndarray) -> slice | np.ndarray:
    """A slice for a run of consecutive indices (views, no fancy-index copies), else the array."""
    if len(idx) and np.array_equal(idx, np.arange(idx[0], idx[0] + len(idx))):
        return slice(int(idx[0]), int(idx[0]) + len(idx))
    return idx


def _install_motor_model(model: mujoco.MjModel, spec: RobotSpec) -> None:
    """Install the default (position mode) gains in each joint's dcmotor; motor mode overwrites
    them every step. The MJCF gives each motor its envelope (envs/motors.py checks it)."""
    a = spec.actuator_idx
    model.actuator_gainprm[a, KP] = np.asarray(spec.kp)
    model.actuator_gainprm[a, KD] = np.asarray(spec.kd)
