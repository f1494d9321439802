"""`ppo`: a trained policy as a controller, and the policy checkpoint format training writes.

The format is framework-neutral, so a policy from stable-baselines3 or rsl-rl runs the same way: an
MLP (Linear + activation layers) from the normalised actor observation to the mean position action,
with the observation normalisation and the facts needed to run it. It loads with
`torch.load(weights_only=True)`: tensors, numbers, strings, lists and dicts only, no pickled code.
"""

from __future__ import annotations

import os
from importlib.resources import files
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from locobench.controllers.base import ControllerStats, Timer
from locobench.controllers.torch_files import is_sb3_zip, load_weights, require_keys
from locobench.envs.gait_clock import GaitClock
from locobench.envs.observations import ObservationConfig
from locobench.envs.robots import RobotSpec
from locobench.envs.types import Command, JointCommand, RobotState
from torch import nn

if TYPE_CHECKING:
    from locobench.controllers.policy_contract import PolicyContract

POLICY_FORMAT = "locobench-policy-v1"
ACTIVATIONS = {"elu": nn.ELU, "relu": nn.ReLU, "tanh": nn.Tanh}


class PolicyNetwork(nn.Module):
    """(obs - mean) / scale -> MLP -> mean action: the deterministic policy."""

    def __init__(self, obs_dim: int, act_dim: int, hidden: list[int], activation: str = "elu"):
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ValueError(f"unknown activation {activation!r}; expected one of: {', '.join(ACTIVATIONS)}")
        dims = [obs_dim, *hidden, act_dim]
        layers: list[nn.Module] = []
        for k in range(len(dims) - 1):
            layers.append(nn.Linear(dims[k], dims[k + 1]))
            if k < len(dims) - 2:
                layers.append(ACTIVATIONS[activation]())
        self.mlp = nn.Sequential(*layers)
        self.register_buffer("obs_mean", torch.zeros(obs_dim))
        self.register_buffer("obs_scale", torch.ones(obs_dim))
        self.hidden, self.activation = list(hidden), activation

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.mlp((obs - self.obs_mean) / self.obs_scale)

    def linear_layers(self) -> list[nn.Linear]:
        return [m for m in self.mlp if isinstance(m, nn.Linear)]

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The deterministic action for an observation (one row or a batch), numpy in and out: what
        a position-mode env's step() takes."""
        with torch.no_grad():
            return self(torch.as_tensor(np.asarray(obs), dtype=torch.float32)).numpy()


def save_policy(path: str | Path, network: PolicyNetwork, meta: dict[str, Any]) -> None:
    """Write a policy checkpoint. meta: robot, control_dt, framework, steps, ... (plain values)."""
    torch.save({"format": POLICY_FORMAT, "state_dict": network.state_dict(), "hidden": network.hidden,
                "activation": network.activation, "obs_dim": network.linear_layers()[0].in_features,
                "act_dim": network.linear_layers()[-1].out_features, "meta": meta}, path)


def load_policy(path: str | Path) -> tuple[PolicyNetwork, dict[str, Any]]:
    """Read a policy checkpoint, safely (weights_only=True: no code runs from the file). Anything
    else (a training checkpoint, another torch file, not a torch file) is a one-line ValueError
    naming the file and saying what to do."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no policy checkpoint at {path}" + (" (a directory)" if path.is_dir() else ""))
    expected = f"a {POLICY_FORMAT} policy"
    _refuse_other_kinds(path, expected)
    if is_sb3_zip(path):
        raise ValueError(f"{path} is a stable-baselines3 checkpoint, not {expected}: make one with "
                         f"`locobench export --checkpoint {path} --robot ROBOT --task TASK --out policy.pt`")
    data = load_weights(path, expected)
    if isinstance(data, dict) and "actor_state_dict" in data:
        raise ValueError(f"{path} is an rsl-rl training checkpoint, not {expected}: make one with "
                         f"`locobench export --checkpoint {path} --out policy.pt`")
    if isinstance(data, dict) and data and all(isinstance(v, torch.Tensor) for v in data.values()):
        raise ValueError(f"{path} is a bare state_dict ({len(data)} tensors, no 'format' or meta), not {expected}: "
                         f"load it into your network and export that to ONNX or TorchScript with a contract, or "
                         f"write it with save_policy(path, PolicyNetwork, meta) (README: Bring your own policy)")
    if not isinstance(data, dict) or data.get("format") != POLICY_FORMAT:
        raise ValueError(f"{path} is not {expected} (its 'format' entry is not {POLICY_FORMAT!r})")
    require_keys(data, ("state_dict", "obs_dim", "act_dim", "hidden", "activation", "meta"), path, expected)
    try:
        network = PolicyNetwork(int(data["obs_dim"]), int(data["act_dim"]), [int(h) for h in data["hidden"]],
                                str(data["activation"]))
        network.load_state_dict(data["state_dict"])
    except (TypeError, ValueError, RuntimeError) as exc:
        raise ValueError(f"{path} is a damaged {POLICY_FORMAT} file: {str(exc).splitlines()[0]}") from exc
    if not isinstance(data["meta"], dict):
        raise ValueError(f"{path} is a damaged {POLICY_FORMAT} file: its 'meta' entry is not a dict")
    network.eval()
    return network, data["meta"]


def _refuse_other_kinds(path: Path, expected: str) -> None:
    """ONNX, TorchScript and text files say what they are rather than failing inside torch.load."""
    from locobench.controllers.policy_files import file_kind

    kind = file_kind(path)
    if kind in ("onnx", "torchscript"):
        name = "an ONNX model" if kind == "onnx" else "a TorchScript module"
        raise ValueError(f"{path} is {name}, not {expected}: score it with ppo:policy={path} (with its contract "
                         f"inside it, beside it as {path.name}.contract.json, or ppo:contract=FILE)")
    if kind in ("text", "contract"):
        raise ValueError(f"{path} is {'a policy contract' if kind == 'contract' else 'a text file'}, not {expected} "
                         f"(nor TorchScript or ONNX): point at the policy file itself")


def policy_env_kwargs(meta: dict[str, Any]) -> dict[str, Any]:
    """The env options that give a `gym.make` env the observation this policy was trained on (its
    control rate, observation scales and gait clock): `gym.make(id, **policy_env_kwargs(meta))`."""
    clock = meta.get("gait_clock")
    return {"control_dt": float(meta.get("control_dt", 0.02)),
            "observation": ObservationConfig(**{k: tuple(v) if isinstance(v, list) else v
                                                for k, v in meta.get("observation", {}).items()}),
            "gait_clock": None if clock is None else GaitClock(clock["period"], tuple(clock["offsets"]), clock["duty"])}


def shipped_policy(spec: RobotSpec) -> Path:
    """Where the policy that `ppo` loads by default for this robot ships (assets/policies/)."""
    return Path(str(files("locobench.assets"))) / "policies" / f"{spec.name}.pt"


class PPOController:
    """Runs a policy file (locobench's own, TorchScript or ONNX) as its contract says: the contract
    builds the network's observation from the RobotState and turns its output into the JointCommand
    by joint name, at the contract's control rate. A native file's contract comes from its meta (the
    observation `locobench train` builds); others carry one, sit beside one (FILE.contract.json), or
    are given one (`contract=FILE`, or a shipped convention's name). A TorchScript file is a program
    that runs when it loads: it is refused unless `trust_code` says its source is trusted."""

    name = "ppo"

    def __init__(self, spec: RobotSpec, policy: str | Path | None = None, other_robot: bool = False,
                 contract: str | Path | None = None, trust_code: bool = False):
        from locobench.controllers.policy_contract import ActionMap, ObservationBuilder
        from locobench.controllers.policy_files import open_policy

        path = Path(policy) if policy is not None else shipped_policy(spec)
        if policy is None and not path.exists():
            raise FileNotFoundError(f"no shipped policy for {spec.name!r} at {path}; train one with "
                                    f"`locobench train --robot {spec.name} ...` and pass ppo:policy=PATH")
        self.runner, self.embedded, self.meta = open_policy(path, trust_code)
        self.contract = resolve_contract(path, spec, self.embedded, self.meta, contract)
        check_robot(self.contract, spec, path, other_robot)
        if self.meta is not None and contract is None:
            check_scale(self.meta, spec, path)
        if self.runner.n_outputs is not None and self.runner.n_outputs != self.contract.n_joints:
            raise ValueError(f"policy {path} outputs {self.runner.n_outputs} actions, its contract has "
                             f"{self.contract.n_joints} joints (robot {spec.name!r} has {spec.n_joints})")
        if self.runner.n_inputs is not None and self.runner.n_inputs != self.contract.obs_size:
            raise ValueError(f"policy {path} takes {self.runner.n_inputs} inputs, but its contract's observation "
                             f"has {self.contract.obs_size} for {spec.name!r}"
                             + (": re-export it from its checkpoint" if self.meta is not None and contract is None
                                else ""))
        self.spec = spec
        self.control_dt = self.contract.control_dt
        try:
            self.observe = ObservationBuilder(self.contract, spec)
            self.command_of = ActionMap(self.contract, spec)
        except ValueError as exc:  # its joints are not the robot's
            raise ValueError(f"policy {path}: {exc}") from exc
        self.uses_terrain_map = self.contract.reads_terrain_map()  # a blind actor never reads the map
        self.network = self.runner.module if self.meta is not None else None  # the native PolicyNetwork
        if self.meta is not None:  # the env options a gym.make env needs to see what this policy sees
            trained = _trained_env(self.meta, path)
            self.obs_config, self.gait_clock = trained["observation"], trained["gait_clock"]
        if self.runner.n_inputs is None:  # a TorchScript module does not say: one call tells
            self._probe(path)
        self.stats = ControllerStats()
        torch.set_num_threads(1)

    def _probe(self, path: Path) -> None:
        try:
            out = self.runner(np.zeros(self.contract.obs_size, dtype=np.float32))
        except Exception as exc:  # noqa: BLE001 - a shape error from inside the module
            raise ValueError(f"policy {path} does not take the {self.contract.obs_size} inputs its contract's "
                             f"observation has for {self.spec.name!r} ({_last_line(exc)}): is this the contract "
                             f"it was trained with?") from exc
        if out.shape != (self.contract.n_joints,):
            raise ValueError(f"policy {path} outputs {out.size} actions, its contract has {self.contract.n_joints} "
                             f"joints")

    def reset(self, spec: RobotSpec, state: RobotState) -> None:
        self.last_action = np.zeros(self.contract.n_joints)
        self.observe.reset()
        self.stats.clear()

    def act(self, state: RobotState, command: Command) -> JointCommand:
        with Timer(self.stats.act_ms):
            action = self.runner(self.observe(state, command, self.last_action))
            self.last_action = action  # unclipped, as the env's observation holds it in training
            return self.command_of(action)


def resolve_contract(path: Path, spec: RobotSpec, embedded: PolicyContract | None, meta: dict[str, Any] | None,
                     given: str | Path | None) -> PolicyContract:
    """The contract a policy runs under: the one given, else the one beside the file, else the one
    inside it, else (a native file) the one its meta describes. A file with none is refused."""
    from locobench.controllers.policy_contract import contract_differences, read_contract, sidecar_path

    if given is not None:
        return read_contract(given)
    if sidecar_path(path).is_file():
        beside = read_contract(sidecar_path(path))
        recorded = embedded if embedded is not None else _native(meta, spec, path) if meta is not None else None
        differ = [] if recorded is None else contract_differences(beside, recorded, spec)
        if differ:  # two records of one policy that disagree: which one is right is not ours to guess
            raise ValueError(f"policy {path}: the contract beside it ({sidecar_path(path).name}) differs from the one "
                             f"the file records ({'; '.join(text for _, text in differ)}); remove the wrong one, or "
                             f"choose with ppo:contract=FILE")
        return beside
    if embedded is not None:
        return embedded
    if meta is None:
        raise ValueError(f"policy {path} carries no contract and none sits beside it ({sidecar_path(path).name}): "
                         f"pass ppo:contract=FILE, or a shipped convention by name")
    return _native(meta, spec, path)


def _native(meta: dict[str, Any], spec: RobotSpec, path: Path) -> PolicyContract:
    from locobench.controllers.policy_contract import native_contract

    if meta.get("action_scale") is None:  # written before policies recorded it (the biped's scale changed then)
        raise ValueError(f"policy {path} does not record the action_scale it was trained with; retrain it "
                         f"(policies record it since the biped's scale changed from 0.25 to 0.5)")
    _trained_env(meta, path)
    return native_contract(meta, spec)


def _trained_env(meta: dict[str, Any], path: Path) -> dict[str, Any]:
    try:
        return policy_env_kwargs(meta)
    except (TypeError, KeyError, ValueError) as exc:
        raise ValueError(f"policy {path}: its recorded observation or gait clock is malformed ({exc})") from exc


def _last_line(exc: Exception) -> str:
    lines = str(exc).strip().splitlines()
    return lines[-1] if lines else type(exc).__name__


def check_scale(meta: dict[str, Any], spec: RobotSpec, path: Path) -> None:
    """A native policy's action scale must be the robot's: a `gym.make` env (which has no contract)
    applies the robot's, and the two ways of running one policy must not differ."""
    trained = meta.get("action_scale")
    if trained is not None and not np.isclose(trained, spec.action_scale):
        raise ValueError(f"policy {path} was trained with action_scale {trained}, robot {spec.name!r} now has "
                         f"{spec.action_scale}: retrain it or restore the scale")


def check_robot(contract: PolicyContract, spec: RobotSpec, path: Path, other_robot: bool) -> None:
    """A policy of one 12-joint robot runs on another without a shape error, and measures nothing:
    refused unless `other_robot` (then labelled so in the record's controller string)."""
    if contract.robot not in (spec.name, spec.ref) and not other_robot:
        raise ValueError(f"policy {path} was trained on robot {contract.robot!r}, not {spec.name!r}; pass "
                         f"ppo:other_robot=true to score it on this robot anyway (the record says so)")


def ppo_controller(spec: RobotSpec, policy: str | os.PathLike | None = None, other_robot: bool = False,
                   contract: str | os.PathLike | None = None, trust_code: bool = False) -> PPOController:
    """The registry's factory: `ppo:policy=PATH` (a locobench .pt, TorchScript or ONNX file), or the
    robot's shipped policy without it; `contract=FILE` (or a shipped convention's name) says what the
    network reads and outputs where the file does not; `other_robot=true` runs a policy recorded for
    another robot (a transfer test, labelled so in the record's controller string); `trust_code=true`
    loads a TorchScript file (a program: only from a source you trust; ONNX needs no such trust)."""
    if policy is not None and not isinstance(policy, (str, os.PathLike)):
        raise ValueError(f"ppo: policy must be a file path, got {policy!r}")
    if contract is not None and not isinstance(contract, (str, os.PathLike)):
        raise ValueError(f"ppo: contract must be a file path or a shipped convention's name, got {contract!r}")
    for name, value in (("other_robot", other_robot), ("trust_code", trust_code)):
        if not isinstance(value, bool):
            raise ValueError(f"ppo: {name} must be true or false, got {value!r}")
    return PPOController(spec, policy, other_robot, contract, trust_code)
