"""The policy contract: what a policy network reads and what its output means, written as JSON.

A network alone is a function from numbers to numbers; running it on a robot needs the facts it was
trained with: which robot, at what control rate, the joints in the network's order, each
observation term with its scale, clip and history, and how an action becomes a joint target. The
contract says all of that in one small document that travels with the policy file (beside it as
`FILE.contract.json`, inside an ONNX file as metadata, inside a TorchScript file as an extra file),
so a policy trained in another framework, with another joint order or other scales, runs here
without mapping code. `ObservationBuilder` and `ActionMap` are the contract applied to a RobotState.

Schema (`format: locobench-policy-contract-v1`):
  robot             the robot it was trained on (a locobench name or robot reference)
  control_dt        seconds between two actions
  joint_names       the network's joint order, in the policy's own names
  joint_map         optional {policy joint name: robot joint name}; names not in it are the robot's
  default_joint_pos per joint (policy order): the offset of joint_pos and of the action
  kp, kd            per joint (or one value), or null for the robot's defaults
  observation       terms in input order: {name, scale (one value or per entry), clip, history}
  gait_clock        {period, offsets, duty} when a `gait_clock` term is observed
  height_scan       {x: [...], y: [...], offset} when a `height_scan` term is observed
  action            {kind: joint_position, scale (one value or per joint), clip}:
                    q_des = default_joint_pos + scale * clip(a, -clip, clip)
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np
from locobench.envs.gait_clock import GaitClock
from locobench.envs.robots import RobotSpec
from locobench.envs.types import Command, JointCommand, RobotState

CONTRACT_FORMAT = "locobench-policy-contract-v1"
ONNX_METADATA_KEY = "locobench_contract"  # the key of the contract in an ONNX file's metadata_props
TORCHSCRIPT_EXTRA_FILE = "locobench_contract.json"  # the contract inside a TorchScript file


@dataclass(frozen=True)
class ObservationTerm:
    """One block of the network's input: the term's value times `scale`, clipped to +-clip, with
    the last `history` values stacked oldest first (every slot holds the first value at a reset)."""

    name: str
    scale: float | tuple[float, ...] = 1.0
    clip: float | None = None
    history: int = 1


# Each term's size for a robot with n joints, and what it is (the README's table is this one).
TERMS: dict[str, str] = {
    "base_lin_vel": "base linear velocity in the base frame, m/s (3)",
    "base_ang_vel": "base angular velocity in the base frame, rad/s (3)",
    "projected_gravity": "unit gravity direction in the base frame (3); (0, 0, -1) standing level",
    "command": "commanded forward, left (m/s) and yaw rate (rad/s) (3)",
    "joint_pos": "joint positions minus default_joint_pos, rad (one per joint, policy order)",
    "joint_vel": "joint velocities, rad/s (one per joint, policy order)",
    "last_action": "the network's previous output, before clipping (one per joint, policy order)",
    "gait_clock": "sin and cos of the gait clock's phase (2)",
    "height_scan": "base height minus terrain height at the scan points, minus offset, m (one per point)",
}
ACTION_KINDS = ("joint_position",)


@dataclass(frozen=True)
class HeightScan:
    """Scan points on a grid in the heading frame around the base (x forward, y left)."""

    x: tuple[float, ...]
    y: tuple[float, ...]
    offset: float = 0.0

    def points(self) -> np.ndarray:
        gx, gy = np.meshgrid(self.x, self.y, indexing="ij")
        return np.stack([gx.ravel(), gy.ravel()], axis=1)


@dataclass(frozen=True)
class PolicyContract:
    robot: str
    control_dt: float
    joint_names: tuple[str, ...]
    default_joint_pos: tuple[float, ...]
    observation: tuple[ObservationTerm, ...]
    action_scale: float | tuple[float, ...]
    action_clip: float | None = 1.0
    kp: tuple[float, ...] | None = None
    kd: tuple[float, ...] | None = None
    joint_map: dict[str, str] = field(default_factory=dict)
    gait_clock: GaitClock | None = None
    height_scan: HeightScan | None = None
    source: str = ""  # where the convention comes from, for a reader

    def __post_init__(self) -> None:
        _validate(self)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def term_size(self, term: ObservationTerm) -> int:
        """The entries of one term at one instant (before its history is stacked)."""
        if term.name in ("joint_pos", "joint_vel", "last_action"):
            return self.n_joints
        if term.name == "gait_clock":
            return 2
        if term.name == "height_scan":
            assert self.height_scan is not None
            return len(self.height_scan.x) * len(self.height_scan.y)
        return 3

    @property
    def obs_size(self) -> int:
        return sum(self.term_size(t) * t.history for t in self.observation)

    def robot_joint_names(self) -> tuple[str, ...]:
        """The robot's name for each of the policy's joints, in the policy's order."""
        return tuple(self.joint_map.get(n, n) for n in self.joint_names)

    def reads_terrain_map(self) -> bool:
        return any(t.name == "height_scan" for t in self.observation)

    def to_json(self) -> dict[str, Any]:
        return {"format": CONTRACT_FORMAT, "robot": self.robot, "control_dt": self.control_dt,
                "joint_names": list(self.joint_names), "joint_map": dict(self.joint_map),
                "default_joint_pos": list(self.default_joint_pos),
                "kp": None if self.kp is None else list(self.kp), "kd": None if self.kd is None else list(self.kd),
                "observation": [{"name": t.name, "scale": _plain(t.scale), "clip": t.clip, "history": t.history}
                                for t in self.observation],
                "gait_clock": None if self.gait_clock is None else _plain(asdict(self.gait_clock)),
                "height_scan": None if self.height_scan is None else _plain(asdict(self.height_scan)),
                "action": {"kind": "joint_position", "scale": _plain(self.action_scale), "clip": self.action_clip},
                "source": self.source}

    def dumps(self) -> str:
        """JSON with one field per line (and one observation term per line), for a reader."""
        lines = []
        for key, value in self.to_json().items():
            if key == "observation":
                terms = ",\n".join(f"    {json.dumps(t)}" for t in value)
                lines.append(f'  "observation": [\n{terms}\n  ]')
            else:
                lines.append(f"  {json.dumps(key)}: {json.dumps(value)}")
        return "{\n" + ",\n".join(lines) + "\n}\n"


def _plain(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


def _validate(c: PolicyContract) -> None:
    n = c.n_joints
    if not (isinstance(c.control_dt, (int, float)) and math.isfinite(c.control_dt) and c.control_dt > 0):
        raise ValueError(f"policy contract: control_dt must be a positive number of seconds, got {c.control_dt!r}")
    if n == 0 or len(set(c.joint_names)) != n:
        raise ValueError(f"policy contract: joint_names must be distinct names, got {list(c.joint_names)!r}")
    for name, values in (("default_joint_pos", c.default_joint_pos), ("kp", c.kp), ("kd", c.kd)):
        if values is not None and len(values) != n:
            raise ValueError(f"policy contract: {name} has {len(values)} values for {n} joints")
    if not c.observation:
        raise ValueError("policy contract: the observation lists no terms")
    for t in c.observation:
        if t.name not in TERMS:
            raise ValueError(f"policy contract: unknown observation term {t.name!r}; known: {', '.join(TERMS)}")
        if not isinstance(t.history, int) or isinstance(t.history, bool) or t.history < 1:
            raise ValueError(f"policy contract: term {t.name!r} has history {t.history!r}; expected an integer >= 1")
        if t.clip is not None and not t.clip > 0:
            raise ValueError(f"policy contract: term {t.name!r} has clip {t.clip!r}; expected a positive number")
    if any(t.name == "gait_clock" for t in c.observation) and c.gait_clock is None:
        raise ValueError("policy contract: a gait_clock term needs the gait_clock {period, offsets, duty}")
    if c.reads_terrain_map() and c.height_scan is None:
        raise ValueError("policy contract: a height_scan term needs the height_scan {x, y, offset}")
    for t in c.observation:
        size = c.term_size(t)
        if isinstance(t.scale, tuple) and len(t.scale) != size:
            raise ValueError(f"policy contract: term {t.name!r} has {len(t.scale)} scales for {size} entries")
    if isinstance(c.action_scale, tuple) and len(c.action_scale) != n:
        raise ValueError(f"policy contract: action scale has {len(c.action_scale)} values for {n} joints")
    if c.action_clip is not None and not c.action_clip > 0:
        raise ValueError(f"policy contract: action clip must be positive or null, got {c.action_clip!r}")


def _floats(value: Any, what: str) -> float | tuple[float, ...]:
    if isinstance(value, (list, tuple)):
        try:
            return tuple(float(v) for v in value)
        except (TypeError, ValueError):
            raise ValueError(f"policy contract: {what} must be numbers, got {value!r}") from None
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return float(value)
    raise ValueError(f"policy contract: {what} must be a number or a list of numbers, got {value!r}")


FIELDS = ("format", "robot", "control_dt", "joint_names", "joint_map", "default_joint_pos", "kp", "kd", "observation",
          "gait_clock", "height_scan", "action", "source")


def _known_keys(data: dict, known: tuple[str, ...], where: str) -> None:
    """A misspelt key would silently fall back to a default (the robot's gains for `kpp`): refused."""
    unknown = [k for k in data if k not in known]
    if unknown:
        raise ValueError(f"policy contract: {where}unknown key {unknown[0]!r}; known: {', '.join(known)}")


def _number(value: Any, what: str) -> float | None:
    if value is None:
        return None
    v = _floats(value, what)
    if isinstance(v, tuple):
        raise ValueError(f"policy contract: {what} must be one number, got {value!r}")
    return v


def _per_joint(value: Any, what: str, n: int) -> tuple[float, ...] | None:
    if value is None:
        return None
    v = _floats(value, what)
    return v if isinstance(v, tuple) else (v,) * n


def contract_from_json(data: Any, origin: str = "the contract") -> PolicyContract:
    """A contract from its JSON dict; any fault is one ValueError naming `origin` and the field."""
    try:
        if not isinstance(data, dict):
            raise ValueError(f"policy contract: expected a JSON object, got {type(data).__name__}")
        if data.get("format") != CONTRACT_FORMAT:
            raise ValueError(f"policy contract: its 'format' is {data.get('format')!r}, not {CONTRACT_FORMAT!r}")
        missing = [k for k in ("robot", "control_dt", "joint_names", "default_joint_pos", "observation", "action")
                   if k not in data]
        if missing:
            raise ValueError(f"policy contract: no {missing[0]!r} entry")
        _known_keys(data, FIELDS, "")
        _known_keys(data["action"] if isinstance(data["action"], dict) else {}, ("kind", "scale", "clip"), "action.")
        names = tuple(str(n) for n in data["joint_names"])
        action = data["action"]
        if not isinstance(action, dict) or action.get("kind", "joint_position") not in ACTION_KINDS:
            raise ValueError(f"policy contract: action must be {{kind: {' | '.join(ACTION_KINDS)}, scale, clip}}, "
                             f"got {action!r}")
        terms = []
        for t in data["observation"]:
            if not isinstance(t, dict) or "name" not in t:
                raise ValueError(f"policy contract: each observation term is {{name, scale, clip, history}}, got {t!r}")
            _known_keys(t, ("name", "scale", "clip", "history"), f"term {t['name']!r}: ")
            terms.append(ObservationTerm(str(t["name"]), _floats(t.get("scale", 1.0), f"{t['name']} scale"),
                                         _number(t.get("clip"), f"{t['name']} clip"), t.get("history", 1)))
        clock, scan = data.get("gait_clock"), data.get("height_scan")
        for part, keys, name in ((clock, ("period", "offsets", "duty"), "gait_clock."),
                                 (scan, ("x", "y", "offset"), "height_scan.")):
            if part is not None:
                if not isinstance(part, dict):
                    raise ValueError(f"policy contract: {name[:-1]} must be an object {{{', '.join(keys)}}}")
                _known_keys(part, keys, name)
        joint_map = data.get("joint_map") or {}
        if not isinstance(joint_map, dict):
            raise ValueError(f"policy contract: joint_map must be an object {{policy joint: robot joint}}, got "
                             f"{joint_map!r}")
        default = _per_joint(data["default_joint_pos"], "default_joint_pos", len(names))
        assert default is not None
        return PolicyContract(
            robot=str(data["robot"]), control_dt=_number(data["control_dt"], "control_dt"), joint_names=names,
            default_joint_pos=default, observation=tuple(terms),
            action_scale=_floats(action.get("scale", 1.0), "action scale"),
            action_clip=_number(action.get("clip"), "action clip"),
            kp=_per_joint(data.get("kp"), "kp", len(names)), kd=_per_joint(data.get("kd"), "kd", len(names)),
            joint_map={str(k): str(v) for k, v in joint_map.items()},
            gait_clock=None if clock is None else GaitClock(float(clock["period"]), tuple(clock["offsets"]),
                                                            float(clock["duty"])),
            height_scan=None if scan is None else HeightScan(tuple(scan["x"]), tuple(scan["y"]),
                                                             float(scan.get("offset", 0.0))),
            source=str(data.get("source", "")))
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{origin}: not a valid policy contract ({type(exc).__name__}: {exc})") from exc
    except ValueError as exc:
        raise ValueError(f"{origin}: {exc}") from exc


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a number a contract may hold")


def contract_from_text(text: str, origin: str) -> PolicyContract:
    try:
        data = json.loads(text, parse_constant=_no_constant)  # NaN and Infinity are not positions or gains
    except json.JSONDecodeError as exc:
        raise ValueError(f"{origin} is not JSON ({exc}), so not a policy contract") from exc
    except ValueError as exc:
        raise ValueError(f"{origin}: policy contract: {exc}") from exc
    return contract_from_json(data, origin)


def shipped_contracts() -> dict[str, Path]:
    """The conventions of other projects that ship as contracts (assets/policies/contracts/)."""
    folder = Path(str(files("locobench.assets"))) / "policies" / "contracts"
    return {p.stem: p for p in sorted(folder.glob("*.json"))}


def read_contract(ref: str | Path) -> PolicyContract:
    """A contract from a file, or a shipped convention by name (see `shipped_contracts`)."""
    shipped = shipped_contracts()
    if str(ref) in shipped:
        ref = shipped[str(ref)]
    path = Path(ref)
    if not path.is_file():
        raise FileNotFoundError(f"no policy contract at {path}; shipped conventions: {', '.join(shipped)}")
    return contract_from_text(path.read_text(), str(path))


def sidecar_path(policy: str | Path) -> Path:
    """Where a policy file's contract sits beside it: policy.onnx -> policy.onnx.contract.json (one
    per file: policy.pt and policy.onnx do not share one)."""
    path = Path(policy)
    return path.with_name(path.name + ".contract.json")


def native_contract(meta: dict[str, Any], spec: RobotSpec) -> PolicyContract:
    """The contract of a locobench-policy-v1 file, from what its meta records and the robot: the
    observation `locobench train` builds (envs/observations.py), in the same order and scales."""
    from locobench.controllers.ppo import policy_env_kwargs

    trained = policy_env_kwargs(meta)
    obs, clock = trained["observation"], trained["gait_clock"]
    c = obs.clip
    terms = [ObservationTerm("projected_gravity", 1.0, c), ObservationTerm("base_ang_vel", obs.ang_vel_scale, c),
             ObservationTerm("joint_pos", 1.0, c), ObservationTerm("joint_vel", obs.dof_vel_scale, c),
             ObservationTerm("last_action", 1.0, c),
             ObservationTerm("command", (obs.lin_vel_scale, obs.lin_vel_scale, obs.ang_vel_scale), c)]
    if clock is not None:
        terms.append(ObservationTerm("gait_clock", 1.0, c))
    return PolicyContract(robot=str(meta.get("robot") or spec.name), control_dt=trained["control_dt"],
                          joint_names=tuple(spec.joint_names), default_joint_pos=tuple(float(v) for v in spec.q_home),
                          observation=tuple(terms), action_scale=float(meta["action_scale"]), action_clip=1.0,
                          kp=tuple(float(v) for v in spec.kp), kd=tuple(float(v) for v in spec.kd),
                          gait_clock=clock, source="locobench train")


def joint_index(contract: PolicyContract, spec: RobotSpec) -> np.ndarray:
    """For each of the policy's joints, the robot joint it drives (index into spec.joint_names).
    Every robot joint must be driven exactly once."""
    robot_names = contract.robot_joint_names()
    twice = sorted({r for r in robot_names if robot_names.count(r) > 1})
    if twice:
        raise ValueError(f"policy contract: robot joint(s) {', '.join(map(repr, twice))} are driven by more than one "
                         f"of the policy's joints (check joint_map)")
    unknown = [p for p, r in zip(contract.joint_names, robot_names, strict=True) if r not in spec.joint_names]
    if unknown:
        raise ValueError(f"policy contract: joint(s) {', '.join(map(repr, unknown))} are not joints of robot "
                         f"{spec.name!r} ({', '.join(spec.joint_names)}); map them with joint_map")
    missing = [j for j in spec.joint_names if j not in robot_names]
    if missing:
        raise ValueError(f"policy contract: robot {spec.name!r} joint(s) {', '.join(map(repr, missing))} are not "
                         f"driven by the policy ({len(robot_names)} joints for the robot's {spec.n_joints})")
    return np.array([spec.joint_names.index(r) for r in robot_names])


class ObservationBuilder:
    """The network input from a RobotState, as the contract says (float64 arithmetic, then float32)."""

    def __init__(self, contract: PolicyContract, spec: RobotSpec):
        self.contract, self.index = contract, joint_index(contract, spec)
        self.default = np.asarray(contract.default_joint_pos, dtype=np.float64)
        self.scales = [np.asarray(t.scale, dtype=np.float64) for t in contract.observation]
        self.scan = None if contract.height_scan is None else contract.height_scan.points()
        self.history: list[list[np.ndarray]] = [[] for _ in contract.observation]

    def reset(self) -> None:
        self.history = [[] for _ in self.contract.observation]

    def _term(self, name: str, state: RobotState, command: Command, last_action: np.ndarray) -> np.ndarray:
        if name == "base_lin_vel":
            return np.asarray(state.base_lin_vel_body, dtype=np.float64)
        if name == "base_ang_vel":
            return np.asarray(state.base_ang_vel_body, dtype=np.float64)
        if name == "projected_gravity":
            return -np.asarray(state.base_rot, dtype=np.float64)[2, :]
        if name == "command":
            return command.as_array().astype(np.float64)
        if name == "joint_pos":
            return np.asarray(state.q, dtype=np.float64)[self.index] - self.default
        if name == "joint_vel":
            return np.asarray(state.dq, dtype=np.float64)[self.index]
        if name == "last_action":
            return np.asarray(last_action, dtype=np.float64)
        if name == "gait_clock":
            assert self.contract.gait_clock is not None
            return self.contract.gait_clock.features(np.array([state.time]))[0]
        return self._height_scan(state)

    def _height_scan(self, state: RobotState) -> np.ndarray:
        if state.terrain_height is None:
            raise ValueError("the policy observes a height_scan, but this episode gives no terrain map "
                             "(terrain_info=blind)")
        assert self.scan is not None and self.contract.height_scan is not None
        yaw = state.yaw
        c, s = math.cos(yaw), math.sin(yaw)
        px = state.base_pos[0] + c * self.scan[:, 0] - s * self.scan[:, 1]
        py = state.base_pos[1] + s * self.scan[:, 0] + c * self.scan[:, 1]
        return state.base_pos[2] - np.asarray(state.terrain_height(px, py)) - self.contract.height_scan.offset

    def __call__(self, state: RobotState, command: Command, last_action: np.ndarray) -> np.ndarray:
        parts = []
        for k, term in enumerate(self.contract.observation):
            value = self._term(term.name, state, command, last_action) * self.scales[k]
            if term.clip is not None:
                value = np.clip(value, -term.clip, term.clip)
            if term.history == 1:
                parts.append(value)
                continue
            past = self.history[k] or [value] * term.history
            past = past[1:] + [value]
            self.history[k] = past
            parts.extend(past)
        return np.concatenate(parts).astype(np.float32)


class ActionMap:
    """The network's output (policy joint order) as the robot's JointCommand (robot joint order)."""

    def __init__(self, contract: PolicyContract, spec: RobotSpec):
        index = joint_index(contract, spec)
        self.order = np.argsort(index)  # robot joint j is policy joint order[j]
        self.default = np.asarray(contract.default_joint_pos, dtype=np.float64)[self.order]
        self.scale = np.broadcast_to(np.asarray(contract.action_scale, dtype=np.float64),
                                     (contract.n_joints,))[self.order]
        self.clip = contract.action_clip
        self.kp = np.asarray(spec.kp if contract.kp is None else np.asarray(contract.kp)[self.order], float)
        self.kd = np.asarray(spec.kd if contract.kd is None else np.asarray(contract.kd)[self.order], float)
        self.zeros = np.zeros(spec.n_joints)

    def __call__(self, action: np.ndarray) -> JointCommand:
        a = np.asarray(action, dtype=np.float64)[self.order]
        if self.clip is not None:
            a = np.clip(a, -self.clip, self.clip)
        return JointCommand(self.default + self.scale * a, self.zeros.copy(), self.kp.copy(), self.kd.copy(),
                            self.zeros.copy())


def format_values(values: Any) -> str:
    """One value as '0.5', per-joint values as '[0.5, 0.5, ...]'."""
    a = np.asarray(values, dtype=float)
    return f"{float(a):g}" if a.ndim == 0 else "[" + ", ".join(f"{v:g}" for v in a) + "]"


def contract_differences(used: PolicyContract, recorded: PolicyContract, spec: RobotSpec) -> list[tuple[str, str]]:
    """(fact, what differs) between the contract a policy runs under and the one its file records,
    compared joint by joint on the robot (two joint orders that say the same thing agree; null
    gains are the robot's)."""
    out = []
    if used.robot != recorded.robot:
        out.append(("robot", f"the robot is {used.robot!r}, the file records {recorded.robot!r}"))
    if used.control_dt != recorded.control_dt:
        out.append(("control rate", f"control_dt is {used.control_dt:g} s, the file records {recorded.control_dt:g} s"))
    if used.robot_joint_names() != recorded.robot_joint_names():
        out.append(("joint order", "joint_names name the robot's joints in another order than the file records"))
    if sorted(used.robot_joint_names()) != sorted(recorded.robot_joint_names()):
        return out  # other joints: nothing per joint compares
    if used.observation != recorded.observation:
        out.append(("observation", "the observation terms, scales or clips differ from those the file records"))
    for name in ("action_scale", "default_joint_pos", "kp", "kd"):
        a, b = (_by_robot(c, getattr(c, name), spec, name) for c in (used, recorded))
        if not np.allclose(a, b):
            out.append((name.replace("_", " ") if name == "action_scale" else name,
                        f"{name} is {format_values(a)} by robot joint, the file records {format_values(b)}"))
    if used.action_clip != recorded.action_clip:
        out.append(("action clip", f"the action clip is {used.action_clip}, the file records {recorded.action_clip}"))
    return out


def _by_robot(contract: PolicyContract, values: Any, spec: RobotSpec, name: str) -> np.ndarray:
    """Per-joint values (one value for all; None: the robot's gains) in robot-joint-name order."""
    if values is None:
        names, per_joint = spec.joint_names, np.asarray(getattr(spec, name), dtype=float)
    else:
        names = contract.robot_joint_names()
        per_joint = np.broadcast_to(np.asarray(values, dtype=float), (contract.n_joints,))
    return np.array([v for _, v in sorted(zip(names, per_joint, strict=True))])
