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
from typing import Any

import numpy as np
import torch
from locobench.controllers.base import ControllerStats, Timer
from locobench.controllers.torch_files import is_sb3_zip, load_weights, require_keys
from locobench.envs.gait_clock import GaitClock
from locobench.envs.observations import ObservationConfig, actor_obs_from_state, actor_size
from locobench.envs.robots import RobotSpec
from locobench.envs.types import Command, JointCommand, RobotState
from torch import nn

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
    if not path.exists():
        raise FileNotFoundError(f"no policy checkpoint at {path}")
    expected = f"a {POLICY_FORMAT} policy"
    if is_sb3_zip(path):
        raise ValueError(f"{path} is a stable-baselines3 checkpoint, not {expected}: make one with "
                         f"`locobench export --checkpoint {path} --robot ROBOT --task TASK --out policy.pt`")
    data = load_weights(path, expected)
    if isinstance(data, dict) and "actor_state_dict" in data:
        raise ValueError(f"{path} is an rsl-rl training checkpoint, not {expected}: make one with "
                         f"`locobench export --checkpoint {path} --out policy.pt`")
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
    """Runs a policy at its training control rate; position actions become the JointCommand
    q_des = q_home + scale * a with the robot's default gains (what the env does in position mode)."""

    name = "ppo"
    uses_terrain_map = False  # the actor is proprioceptive: it never reads the map

    def __init__(self, spec: RobotSpec, policy: str | Path | None = None, other_robot: bool = False):
        path = Path(policy) if policy is not None else shipped_policy(spec)
        if policy is None and not path.exists():
            raise FileNotFoundError(f"no shipped policy for {spec.name!r} at {path}; train one with "
                                    f"`locobench train --robot {spec.name} ...` and pass ppo:policy=PATH")
        self.network, self.meta = load_policy(path)
        trained_on = self.meta.get("robot")
        if trained_on is not None and trained_on not in (spec.name, spec.ref) and not other_robot:
            # a policy of one 12-joint robot runs on another without a shape error, and measures nothing
            raise ValueError(f"policy {path} was trained on robot {trained_on!r}, not {spec.name!r}; pass "
                             f"ppo:other_robot=true to score it on this robot anyway (the record says so)")
        if self.network.linear_layers()[-1].out_features != spec.n_joints:
            raise ValueError(f"policy {path} outputs {self.network.linear_layers()[-1].out_features} actions, "
                             f"robot {spec.name!r} has {spec.n_joints} joints")
        trained_scale = self.meta.get("action_scale")
        if trained_scale is None:  # written before policies recorded it (the biped's scale changed then)
            raise ValueError(f"policy {path} does not record the action_scale it was trained with; retrain it "
                             f"(policies record it since the biped's scale changed from 0.25 to 0.5)")
        if not np.isclose(trained_scale, spec.action_scale):
            raise ValueError(f"policy {path} was trained with action_scale {trained_scale}, robot {spec.name!r} "
                             f"now has {spec.action_scale}: retrain it or restore the scale")
        self.spec = spec
        self.control_dt = float(self.meta.get("control_dt", 0.02))
        try:
            trained = policy_env_kwargs(self.meta)
            self.obs_config, self.gait_clock = trained["observation"], trained["gait_clock"]
        except (TypeError, KeyError, ValueError) as exc:
            raise ValueError(f"policy {path}: its recorded observation or gait clock is malformed ({exc})") from exc
        inputs = self.network.linear_layers()[0].in_features
        expected = actor_size(spec.n_joints, spec.n_joints, self.gait_clock is not None)
        if inputs != expected:
            clock_text = "with" if self.gait_clock is not None else "without"
            raise ValueError(f"policy {path} takes {inputs} inputs, but the observation it records ({clock_text} a "
                             f"gait clock) has {expected} for {spec.name!r}: re-export it from its checkpoint")
        self.stats = ControllerStats()
        torch.set_num_threads(1)

    def reset(self, spec: RobotSpec, state: RobotState) -> None:
        self.last_action = np.zeros(self.spec.n_joints)
        self.stats.clear()

    def act(self, state: RobotState, command: Command) -> JointCommand:
        with Timer(self.stats.act_ms):
            obs = actor_obs_from_state(self.obs_config, self.spec.q_home, state, self.last_action, command,
                                       self.gait_clock)
            with torch.no_grad():
                action = self.network(torch.as_tensor(obs, dtype=torch.float32)[None])[0].numpy().astype(np.float64)
            self.last_action = action  # unclipped, as the env's observation holds it in training
            spec = self.spec
            zeros = np.zeros(spec.n_joints)
            q_des = spec.q_home + spec.action_scale * np.clip(action, -1.0, 1.0)
            return JointCommand(q_des, zeros, np.asarray(spec.kp, float),
                                np.asarray(spec.kd, float), zeros)


def ppo_controller(spec: RobotSpec, policy: str | os.PathLike | None = None,
                   other_robot: bool = False) -> PPOController:
    """The registry's factory: `ppo:policy=PATH`, or the robot's shipped policy without it;
    `other_robot=true` runs a policy recorded for another robot (a transfer test, labelled so in the
    record's controller string)."""
    if policy is not None and not isinstance(policy, (str, os.PathLike)):
        raise ValueError(f"ppo: policy must be a file path, got {policy!r}")
    if not isinstance(other_robot, bool):
        raise ValueError(f"ppo: other_robot must be true or false, got {other_robot!r}")
    return PPOController(spec, policy, other_robot)
