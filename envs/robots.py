"""RobotSpec: how the rest of the code learns about a robot; the shipped robots; load_robot().

A spec names the parts (joints in a fixed order, feet, torso) and everything numeric is read from
the compiled MJCF, so a controller built from a spec never hard-codes a mass, inertia or length.
"""

from __future__ import annotations

import dataclasses
import hashlib
import importlib
import importlib.util
import re
import sys
import types
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, cached_property
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any, TypeVar

import mujoco
import numpy as np
from locobench.envs.motors import MotorEnvelope, check_motor, rated_speed


@dataclass(frozen=True)
class RobotSpec:
    """Describes one MJCF robot: names in a fixed order plus properties of the compiled model.

    Requirements on the MJCF: a free-joint base body `torso_body`; one `dcmotor` per joint in
    `joint_names` (gear 1, input "pos vel ff", a saturation torque and a controller Vmax: see
    envs/motors.py); a site at each foot centre; a keyframe `home_key` where the robot stands on z = 0.
    """

    name: str
    mjcf: str  # path of the MJCF file
    torso_body: str
    joint_names: tuple[str, ...]  # grouped by leg, legs in `leg_names` order
    leg_names: tuple[str, ...]  # quadruped FL, FR, RL, RR; biped L, R
    foot_sites: tuple[str, ...]  # one per leg: the foot centre (sphere centre / sole centre)
    foot_geoms: tuple[str, ...]  # one per leg: the geom that touches the ground
    foot_type: str  # "point" (sphere feet, 3-D forces) or "flat" (soles, 6-D wrenches)
    kp: tuple[float, ...]  # default joint stiffness (position mode), Nm/rad
    kd: tuple[float, ...]  # default joint damping, Nm s/rad
    action_scale: float = 0.25  # position mode: q_des = q_home + action_scale * a
    contact_ok_bodies: tuple[str, ...] = ()  # besides the feet' bodies, may touch terrain without a fall
    home_key: str = "home"
    # vx, vy (m/s), yaw rate (rad/s): what a sampled command draws from (the default RL distribution)
    command_ranges: tuple[tuple[float, float], ...] = ((-1.0, 1.0), (-0.5, 0.5), (-1.0, 1.0))
    # the largest commands a benchmark scenario may give, a class's envelope rather than a training
    # distribution: generous (above what any controller here reaches) but short of the absurd
    command_limits: tuple[tuple[float, float], ...] = ((-1.5, 3.0), (-1.0, 1.0), (-3.0, 3.0))
    # the string load_robot() builds this spec from (a name or package.module:factory), set by it;
    # "" for a spec built in place, which cannot be handed to another process by name
    ref: str = ""

    def __post_init__(self) -> None:
        n = len(self.leg_names)
        for attr in ("command_ranges", "command_limits"):
            pairs = getattr(self, attr)
            if len(pairs) != 3 or any(len(p) != 2 or not p[0] <= 0.0 <= p[1] for p in pairs):
                raise ValueError(f"RobotSpec {self.name!r}: {attr} must be three (low <= 0 <= high) pairs, "
                                 f"got {pairs!r}")
        for attr in ("foot_sites", "foot_geoms"):
            if len(getattr(self, attr)) != n:
                raise ValueError(f"RobotSpec {self.name!r}: {attr} needs one entry per leg ({n})")
        if len(self.joint_names) % n:
            raise ValueError(f"RobotSpec {self.name!r}: {len(self.joint_names)} joints do not split into {n} legs")
        for attr in ("kp", "kd"):
            if len(getattr(self, attr)) != len(self.joint_names):
                raise ValueError(f"RobotSpec {self.name!r}: {attr} needs one value per joint")
        if self.foot_type not in ("point", "flat"):
            raise ValueError(f"RobotSpec {self.name!r}: foot_type must be 'point' or 'flat', got {self.foot_type!r}")
        if not Path(self.mjcf).exists():
            raise FileNotFoundError(f"RobotSpec {self.name!r}: no MJCF at {self.mjcf}")

    # ---- construction -------------------------------------------------------------------------
    def mjspec(self) -> mujoco.MjSpec:
        """A fresh editable MjSpec of the robot (the env adds terrain to it, then compiles)."""
        return mujoco.MjSpec.from_file(self.mjcf)

    @cached_property
    def model(self) -> mujoco.MjModel:
        """The robot compiled alone (no terrain): the source of every numeric property below."""
        model = self.mjspec().compile()
        self._validate(model)
        return model

    def _validate(self, m: mujoco.MjModel) -> None:
        def need(objtype: mujoco.mjtObj, name: str, what: str) -> int:
            idx = mujoco.mj_name2id(m, objtype, name)
            if idx < 0:
                raise ValueError(f"RobotSpec {self.name!r}: no {what} named {name!r} in {self.mjcf}")
            return idx

        body = need(mujoco.mjtObj.mjOBJ_BODY, self.torso_body, "body")
        if m.body_jntnum[body] != 1 or m.jnt_type[m.body_jntadr[body]] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"RobotSpec {self.name!r}: torso body {self.torso_body!r} needs a free joint")
        for j in self.joint_names:
            jid = need(mujoco.mjtObj.mjOBJ_JOINT, j, "joint")
            acts = [a for a in range(m.nactuator)
                    if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT and m.actuator_trnid[a, 0] == jid]
            if len(acts) != 1 or m.actuator_gear[acts[0], 0] != 1.0:
                raise ValueError(f"RobotSpec {self.name!r}: joint {j!r} needs exactly one motor with gear 1")
            problem = check_motor(m, acts[0])
            if problem:
                raise ValueError(f"RobotSpec {self.name!r}: the motor of {j!r} {problem}")
        if m.nactuator != len(self.joint_names):
            raise ValueError(f"RobotSpec {self.name!r}: {m.nactuator} actuators for {len(self.joint_names)} joints; "
                             f"the env drives exactly one dcmotor per joint")
        for s in self.foot_sites:
            need(mujoco.mjtObj.mjOBJ_SITE, s, "site")
        for g in self.foot_geoms:
            need(mujoco.mjtObj.mjOBJ_GEOM, g, "geom")
        for b in self.contact_ok_bodies:
            need(mujoco.mjtObj.mjOBJ_BODY, b, "body")
        need(mujoco.mjtObj.mjOBJ_KEY, self.home_key, "keyframe")

    def with_changes(self, **changes) -> RobotSpec:
        """A copy with some fields replaced (e.g. another MJCF for a heavier variant). The copy is no
        longer what its `ref` loads, so it has none unless one is given; its controller, training
        and benchmark settings are still those of its name (robot_part)."""
        return dataclasses.replace(self, **{"ref": "", **changes})

    # ---- indices into the compiled model ------------------------------------------------------
    @cached_property
    def torso_id(self) -> int:
        return mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, self.torso_body)

    @cached_property
    def joint_ids(self) -> np.ndarray:
        return np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in self.joint_names])

    @cached_property
    def qpos_idx(self) -> np.ndarray:
        return self.model.jnt_qposadr[self.joint_ids].copy()

    @cached_property
    def dof_idx(self) -> np.ndarray:
        return self.model.jnt_dofadr[self.joint_ids].copy()

    @cached_property
    def actuator_idx(self) -> np.ndarray:
        """Actuator of each joint, in joint order."""
        m = self.model
        by_joint = {int(m.actuator_trnid[a, 0]): a for a in range(m.nactuator)
                    if m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT}
        return np.array([by_joint[int(j)] for j in self.joint_ids])

    @cached_property
    def foot_site_ids(self) -> np.ndarray:
        return np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, s) for s in self.foot_sites])

    @cached_property
    def foot_geom_ids(self) -> np.ndarray:
        return np.array([mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in self.foot_geoms])

    # ---- physical properties read from the model ----------------------------------------------
    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def n_legs(self) -> int:
        return len(self.leg_names)

    @cached_property
    def leg_joint_slices(self) -> tuple[slice, ...]:
        """Each leg's joints (in joint order); built once: controllers read it every tick."""
        k = self.n_joints // self.n_legs
        return tuple(slice(i * k, (i + 1) * k) for i in range(self.n_legs))

    @cached_property
    def home_qpos(self) -> np.ndarray:
        key = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_KEY, self.home_key)
        return self.model.key_qpos[key].copy()

    @cached_property
    def q_home(self) -> np.ndarray:
        return self.home_qpos[self.qpos_idx].copy()

    @property
    def home_data(self) -> mujoco.MjData:
        """A fresh MjData at `home`, for the properties read from it (each cached, the data not:
        a spec holds no simulation state, so handing one to a plug-in's process hands it none)."""
        d = mujoco.MjData(self.model)
        d.qpos[:] = self.home_qpos
        mujoco.mj_forward(self.model, d)
        return d

    @cached_property
    def nominal_height(self) -> float:
        """Base height above the ground when standing at `home` (m)."""
        return float(self.home_qpos[self.model.jnt_qposadr[self.model.body_jntadr[self.torso_id]] + 2])

    @cached_property
    def total_mass(self) -> float:
        return float(self.model.body_subtreemass[self.torso_id])

    @cached_property
    def com_offset_home(self) -> np.ndarray:
        """Whole-robot CoM at `home`, in the base frame (m)."""
        d = self.home_data
        return d.xmat[self.torso_id].reshape(3, 3).T @ (d.subtree_com[self.torso_id] - d.xpos[self.torso_id])

    @cached_property
    def composite_inertia_home(self) -> np.ndarray:
        """Whole-robot rotational inertia at `home` about its CoM, in the base frame (kg m^2)."""
        m, d = self.model, self.home_data
        com = d.subtree_com[self.torso_id]
        inertia = np.zeros((3, 3))
        for b in range(1, m.nbody):
            rot = d.ximat[b].reshape(3, 3)
            r = d.xipos[b] - com
            inertia += rot @ np.diag(m.body_inertia[b]) @ rot.T + m.body_mass[b] * (r @ r * np.eye(3) - np.outer(r, r))
        base_rot = d.xmat[self.torso_id].reshape(3, 3)
        return base_rot.T @ inertia @ base_rot

    @cached_property
    def hip_pos(self) -> np.ndarray:
        """(n_legs, 3) position of each leg's first joint in the base frame (m)."""
        d = self.home_data
        first = self.joint_ids[[s.start for s in self.leg_joint_slices]]
        rot, pos = d.xmat[self.torso_id].reshape(3, 3), d.xpos[self.torso_id]
        return np.array([rot.T @ (d.xanchor[j] - pos) for j in first])

    @cached_property
    def foot_pos_home(self) -> np.ndarray:
        """(n_legs, 3) foot site positions at `home`, in the base frame (m)."""
        d = self.home_data
        rot, pos = d.xmat[self.torso_id].reshape(3, 3), d.xpos[self.torso_id]
        return (d.site_xpos[self.foot_site_ids] - pos) @ rot

    @cached_property
    def leg_length(self) -> float:
        """Mean distance from each leg's first joint to its foot site with every joint at zero (the
        leg straight, in both shipped robots), m."""
        d = mujoco.MjData(self.model)
        d.qpos[:] = self.model.qpos0
        mujoco.mj_forward(self.model, d)
        first = self.joint_ids[[s.start for s in self.leg_joint_slices]]
        return float(np.mean(np.linalg.norm(d.site_xpos[self.foot_site_ids] - d.xanchor[first], axis=1)))

    @cached_property
    def leg_bodies(self) -> tuple[frozenset[int], ...]:
        """Each leg's bodies: the subtree of the body its first joint moves."""
        m = self.model
        roots = [int(m.jnt_bodyid[self.joint_ids[legs.start]]) for legs in self.leg_joint_slices]
        return tuple(frozenset(b for b in range(m.nbody) if in_subtree(m, b, root)) for root in roots)

    @cached_property
    def leg_mass(self) -> float:
        """Mean mass of a leg (every body below its first joint), kg."""
        return float(np.mean([self.model.body_mass[list(bodies)].sum() for bodies in self.leg_bodies]))

    @cached_property
    def torque_limit(self) -> np.ndarray:
        return self.model.actuator_forcerange[self.actuator_idx, 1].copy()

    @cached_property
    def speed_limit(self) -> np.ndarray:
        """Rated (no-load) speed of each joint's motor (rad/s), where its torque falls to zero."""
        return rated_speed(self.model, self.actuator_idx)

    @cached_property
    def motor_envelope(self) -> MotorEnvelope:
        """Each joint's motor envelope, in joint order."""
        return MotorEnvelope.of(self.model, self.actuator_idx)

    def torque_envelope(self, dq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(lowest, highest) torque of each joint's motor at joint speeds dq (N m)."""
        return self.motor_envelope.bounds(np.asarray(dq, dtype=float))

    @cached_property
    def joint_range(self) -> np.ndarray:
        """(n_joints, 2) lower and upper joint limits (rad)."""
        return self.model.jnt_range[self.joint_ids].copy()

    @cached_property
    def foot_size(self) -> np.ndarray:
        """MuJoCo size of each foot geom: sphere radius, or sole box half sizes (x, y, z)."""
        return self.model.geom_size[self.foot_geom_ids].copy()


# the shipped robots: name -> the factory in its module (locobench.robots), imported when first loaded
ROBOTS: dict[str, str] = {name: f"locobench.robots.{name}:spec" for name in ("quadruped", "biped", "go2")}
# the robot whose tuning a robot without its own starts from, scaled by the straight leg
# (RobotSpec.leg_length): the Go1
REFERENCE_ROBOT = "quadruped"
def in_subtree(model: mujoco.MjModel, body: int, root: int) -> bool:
    """Whether `body` is `root` or one of its descendants."""
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return False


T = TypeVar("T")
# packages add robots by name here: [project.entry-points."locobench.robots"] my_robot = "pkg.module:factory"
ENTRY_POINT_GROUP = "locobench.robots"
# package.module:factory, or path/to/file.py:factory (a function returning a RobotSpec)
ROBOT_PATH = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_]\w*$")
ROBOT_FILE = re.compile(r"^(?P<file>.+\.py):(?P<attr>[A-Za-z_]\w*)$")


def robot_names() -> list[str]:
    """Every robot known by name: the shipped ones, then those packages register as entry points."""
    return list(dict.fromkeys([*ROBOTS, *(ep.name for ep in entry_points(group=ENTRY_POINT_GROUP))]))


def load_robot(robot: str | RobotSpec) -> RobotSpec:
    """A RobotSpec by name ("quadruped", a name a package registered) or by its factory, called with
    no arguments: an import path ("mypkg.robots:my_robot") or a file ("robots/go2.py:go2", read
    relative to the working directory); or the given spec unchanged.

    A robot named by a string is rebuilt from that string in every process that needs it (a
    worker, a Ray task, a plug-in's process), so a robot defined in a user's package works
    everywhere; one defined in a running script's `__main__` would not, and has no string."""
    if isinstance(robot, RobotSpec):
        return robot
    if not isinstance(robot, str):
        raise TypeError(f"robot must be a name, a package.module:factory path or a RobotSpec, got "
                        f"{type(robot).__name__}")
    text = robot.strip()
    file = robot_file(text)
    if file is not None:  # one string per file wherever it is read from (caches, records, workers)
        text = f"{file}:{text.rpartition(':')[2]}"
    return _robot_by_text(text)


def robot_factory_path(robot: str) -> str | None:
    """The `module:factory` (or `file.py:factory`) a robot string is built by: a shipped robot's
    module, a registered entry point's, or the path itself; None for a string that names no robot."""
    text = robot.strip()
    if text in ROBOTS:
        return ROBOTS[text]
    if ROBOT_PATH.match(text) or ROBOT_FILE.match(text):  # no entry point's name has a colon
        return text
    registered = [ep.value for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name == text]
    return registered[0] if registered else None


@cache
def _robot_by_text(text: str) -> RobotSpec:
    """One spec per robot string per process, so its compiled model and properties are shared."""
    factory = robot_factory_path(text)
    if factory is not None:
        return _checked(_call_factory(factory, lambda: _import_attr(factory)), text)
    raise ValueError(f"unknown robot {text!r}; expected one of: {', '.join(robot_names())}, "
                     f"package.module:factory or path/to/file.py:factory (a function returning a RobotSpec)")


def robot_file(text: str) -> Path | None:
    """The Python file a `path/to/file.py:factory` robot string names, or None for another string."""
    match = ROBOT_FILE.match(text.strip())
    return Path(match["file"]).resolve() if match else None


def _import_attr(path: str) -> Callable[[], RobotSpec]:
    file = robot_file(path)
    module_name, _, attr = path.rpartition(":") if file else path.partition(":")
    try:
        module = _import_file(file) if file else importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"cannot import robot module {module_name!r} ({exc}); is it installed or on "
                         f"PYTHONPATH?") from exc
    factory: Any = module
    for name in attr.split("."):
        factory = getattr(factory, name, None)
    if factory is None or not callable(factory):
        raise ValueError(f"module {module_name!r} has no callable {attr!r} (robot path {path!r})")
    return factory


def _import_file(file: Path) -> types.ModuleType:
    """A robot module given by its file, imported under a name of its own (two files may share a stem)."""
    if not file.is_file():
        raise ImportError(f"no file {file}")
    name = f"locobench_robot_file_{hashlib.sha256(str(file).encode()).hexdigest()[:12]}"
    if name in sys.modules:
        return sys.modules[name]
    module_spec = importlib.util.spec_from_file_location(name, file)
    module = importlib.util.module_from_spec(module_spec)
    sys.modules[name] = module
    try:
        module_spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def _call_factory(path: str, load: Callable[[], Callable[[], RobotSpec]]) -> RobotSpec:
    try:
        factory = load()
        spec = factory()
    except ValueError:
        raise
    except Exception as exc:  # the user's module or factory is broken: name it
        raise ValueError(f"robot factory {path!r} failed: {type(exc).__name__}: {exc}") from exc
    if not isinstance(spec, RobotSpec):
        raise ValueError(f"robot factory {path!r} returned {type(spec).__name__}, not a RobotSpec")
    return spec


def _checked(spec: RobotSpec, text: str) -> RobotSpec:
    """The spec, compiled and validated now (a bad MJCF is named before an episode runs), under the
    string that loads it (`ref`), which other processes are handed to build it again."""
    spec = spec if spec.ref == text else dataclasses.replace(spec, ref=text)
    spec.model  # noqa: B018 - compiles and validates
    return spec


def robot_part(spec: RobotSpec, part: str) -> Any | None:
    """What the robot's own module says of `part` ("control", "training", "benchmark"): its function
    of that name, called once per process; None where the module has none, or the spec was built in
    place (the layer then scales a default from the spec)."""
    factory = robot_factory_path(spec.ref or spec.name)  # a changed copy keeps its name's settings
    return None if factory is None else _part_of(factory, part)


def own_or_scaled(spec: RobotSpec, part: str, kind: type[T], scaled: Callable[[RobotSpec], T]) -> T:
    """The robot module's `part` (checked to be a `kind`), else `scaled(spec)`."""
    own = robot_part(spec, part)
    if own is None:
        return scaled(spec)
    if not isinstance(own, kind):
        raise ValueError(f"robot {spec.name!r}: {part}() returned {type(own).__name__}, not a {kind.__name__}")
    return own


@cache
def _part_of(factory: str, part: str) -> Any | None:
    """`part()` of the module the factory path names (not of the module a re-exported factory was
    defined in)."""
    file = robot_file(factory)
    module = _import_file(file) if file else importlib.import_module(factory.partition(":")[0])
    make = getattr(module, part, None)
    return make() if callable(make) else None


def size_scale(spec: RobotSpec) -> float:
    """The robot's straight leg over the Go1's: the factor size-dependent defaults are scaled by."""
    return spec.leg_length / load_robot(REFERENCE_ROBOT).leg_length
