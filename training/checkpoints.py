"""Reading training checkpoints that a user points at, without running code from them.

rsl-rl's `runner.load` and stable-baselines3's `PPO.load` both unpickle with code execution (torch's
weights_only=False; cloudpickle for the entries of an SB3 zip's `data`). These read the same files
with torch's weights_only=True and, for SB3, the zip's JSON only; `load_sb3_for_resume` hands SB3 a
replacement for every pickled entry so that it unpickles none.
"""

from __future__ import annotations

import io
import json
import zipfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from locobench.controllers.ppo import ACTIVATIONS, POLICY_FORMAT, PolicyNetwork
from locobench.controllers.torch_files import is_sb3_zip, load_weights, require_keys
from locobench.training.export import network_from_linears

RSL_RL_CHECKPOINT = "an rsl-rl checkpoint (model_N.pt of `locobench train --framework rsl_rl`)"
SB3_CHECKPOINT = "a stable-baselines3 PPO zip (model_*_steps.zip of `locobench train --framework sb3`)"


def read_rsl_rl_checkpoint(path: str | Path) -> dict[str, Any]:
    """An rsl-rl checkpoint's dict (actor/critic/optimizer state, iter, infos), read safely."""
    if is_sb3_zip(path):
        raise ValueError(f"{path} is a stable-baselines3 zip, not {RSL_RL_CHECKPOINT}")
    data = load_weights(path, RSL_RL_CHECKPOINT)
    if isinstance(data, dict) and data.get("format") == POLICY_FORMAT:
        raise ValueError(f"{path} is already a {POLICY_FORMAT} policy, not {RSL_RL_CHECKPOINT}")
    return require_keys(data, ("actor_state_dict", "iter"), path, RSL_RL_CHECKPOINT)


@dataclass(frozen=True)
class Sb3Checkpoint:
    """What a stable-baselines3 PPO zip says about its policy, read without unpickling anything."""

    network: PolicyNetwork
    num_timesteps: int
    n_envs: int
    n_steps: int | None = None  # rollout length per env and update; None where the zip does not say


def read_sb3_zip(path: str | Path) -> Sb3Checkpoint:
    """The deterministic actor of an SB3 PPO zip. SB3's own `PPO.load` unpickles the zip's
    `data` entries with cloudpickle (code execution); this reads only the JSON and the
    `policy.pth` tensors (weights_only=True)."""
    data, policy = _sb3_parts(path)
    _pickled_entries(data, path)  # nothing pickled is read here, but a zip pickling more is not ours
    prefix = "mlp_extractor.policy_net."
    weights = sorted((int(k[len(prefix):].split(".")[0]), k) for k in policy
                     if k.startswith(prefix) and k.endswith(".weight"))
    if not weights or "action_net.weight" not in policy:
        raise ValueError(f"{path} is not an SB3 MlpPolicy PPO zip: no mlp_extractor.policy_net / action_net layers")
    try:
        layers = [(policy[k], policy[k[: -len("weight")] + "bias"]) for _, k in weights]
        layers.append((policy["action_net.weight"], policy["action_net.bias"]))
    except KeyError as exc:
        raise ValueError(f"{path}: its policy.pth has no {exc.args[0]!r} (not an SB3 MlpPolicy's weights)") from exc
    network = network_from_linears(str(path), layers, sb3_activation(data, path))
    steps, n_envs = data.get("num_timesteps"), data.get("n_envs")
    counts = (steps, n_envs)
    if any(isinstance(v, bool) or not isinstance(v, int) for v in counts) or steps < 0 or n_envs < 1:
        raise ValueError(f"{path} is not {SB3_CHECKPOINT}: num_timesteps {steps!r} / n_envs {n_envs!r} are not "
                         f"step and env counts")
    n_steps = data.get("n_steps")
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 1:
        n_steps = None
    return Sb3Checkpoint(network, steps, n_envs, n_steps)


SB3_ACTIVATIONS = {"ELU": "elu", "ReLU": "relu", "Tanh": "tanh"}


def sb3_activation(data: dict[str, Any], path: str | Path) -> str:
    """The actor's activation, from the readable copy SB3 keeps next to the pickled policy_kwargs."""
    kwargs = data.get("policy_kwargs") or {}
    text = kwargs.get("activation_fn") if isinstance(kwargs, dict) else None
    if text is None:
        return "tanh"  # SB3's default
    for name, ours in SB3_ACTIVATIONS.items():
        if str(text).endswith(f".{name}'>"):
            return ours
    raise ValueError(f"{path}: activation {text!r} is not one of {', '.join(SB3_ACTIVATIONS)}")


# the entries stable-baselines3's PPO pickles into a zip's `data` (with cloudpickle); locobench never
# unpickles them, and refuses a zip that pickles anything else
SB3_PICKLED = ("policy_class", "policy_kwargs", "observation_space", "action_space", "lr_schedule",
               "learning_rate", "clip_range", "clip_range_vf", "_last_obs", "_last_episode_starts",
               "_last_original_obs", "ep_info_buffer", "ep_success_buffer", "rollout_buffer_class", "action_noise",
               "env")


def _pickled_entries(data: dict[str, Any], path: str | Path) -> list[str]:
    """The `data` entries SB3 pickled; one that a PPO zip of SB3 does not have is refused."""
    pickled = [k for k, v in data.items() if isinstance(v, dict) and ":serialized:" in v]
    unknown = [k for k in pickled if k not in SB3_PICKLED]
    if unknown:
        raise ValueError(f"{path}: its data entry {unknown[0]!r} is pickled code that an SB3 PPO zip does not "
                         f"hold; refusing to read it (locobench reads its own SB3 zips only)")
    return pickled


def _sb3_parts(path: str | Path, raw: bytes | None = None) -> tuple[dict[str, Any], dict[str, torch.Tensor]]:
    """(the zip's `data` JSON with pickled entries left as SB3 wrote them, policy.pth's tensors);
    from `raw` bytes when given, else from the file. Every .pth member (policy, policy.optimizer,
    pytorch_variables) is loaded with weights_only=True, so none that holds more than tensors gets
    past here: stable-baselines3 2.6 loads them with weights_only=False (code execution; 2.7 and
    newer do not)."""
    source = io.BytesIO(raw) if raw is not None else path
    if not is_sb3_zip(source):
        raise ValueError(f"{path} is not {SB3_CHECKPOINT} (no data and policy.pth inside)")
    tensors: dict[str, Any] = {}
    with zipfile.ZipFile(source) as zf:
        try:
            data = json.loads(zf.read("data").decode("utf-8"))  # as SB3 reads it
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise ValueError(f"{path} is not {SB3_CHECKPOINT}: its data entry is not JSON") from exc
        for name in (n for n in zf.namelist() if n.endswith(".pth")):
            try:
                tensors[name] = torch.load(io.BytesIO(zf.read(name)), map_location="cpu", weights_only=True)
            except Exception as exc:
                raise ValueError(f"{path}: its {name} is not plain tensors (refused: locobench loads weights_only)") \
                    from exc
    if not isinstance(data, dict):
        raise ValueError(f"{path} is not {SB3_CHECKPOINT}: its data entry is not a JSON object")
    policy = tensors["policy.pth"]
    if not isinstance(policy, dict):
        raise ValueError(f"{path}: its policy.pth is not a state dict")
    return data, policy


def load_sb3_for_resume(path: str | Path, venv: Any, hidden: tuple[int, ...], activation: str,
                        learning_rate: float, clip: float, log_dir: str | Path) -> Any:
    """SB3's PPO from a zip, to go on training on `venv`, with every pickled entry of the zip replaced
    by what this run builds itself (policy class and kwargs, spaces, schedules, buffers). A pickled
    entry this code does not know is refused rather than unpickled. The zip is read into memory once,
    so the bytes checked are the bytes loaded. TensorBoard logs go to `log_dir` (the zip records the
    old run's)."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.policies import ActorCriticPolicy

    raw = Path(path).read_bytes() if Path(path).is_file() else None
    if raw is None:
        raise FileNotFoundError(f"no file at {path} (expected {SB3_CHECKPOINT})")
    data, _ = _sb3_parts(path, raw)  # also refuses any .pth member that is more than tensors
    replacements: dict[str, Callable[[], Any]] = {
        "policy_class": lambda: ActorCriticPolicy,
        "policy_kwargs": lambda: {"net_arch": list(hidden), "activation_fn": ACTIVATIONS[activation]},
        "observation_space": lambda: venv.observation_space,
        "action_space": lambda: venv.action_space,
        "lr_schedule": lambda: learning_rate,  # PPO._setup_model rebuilds both schedules from these
        "learning_rate": lambda: learning_rate,
        "clip_range": lambda: clip,
        "clip_range_vf": lambda: None,
        "_last_obs": lambda: None,  # PPO.load with an env resets it
        "_last_episode_starts": lambda: None,
        "_last_original_obs": lambda: None,
        "ep_info_buffer": lambda: None,  # rebuilt by the next learn()
        "ep_success_buffer": lambda: None,
        "rollout_buffer_class": lambda: None,  # PPO picks RolloutBuffer for a Box observation
        "action_noise": lambda: None,
        "env": lambda: None,
    }
    assert set(replacements) == set(SB3_PICKLED), "every known pickled entry needs a replacement"
    custom = {k: replacements[k]() for k in _pickled_entries(data, path)}
    try:
        model = PPO.load(io.BytesIO(raw), env=venv, device="cpu", custom_objects=custom,
                         tensorboard_log=str(log_dir))
    except Exception as exc:  # a zip of another network or env (KeyError, RuntimeError, ...): one line
        text = str(exc).strip().splitlines()
        raise ValueError(f"{path} cannot resume this run: {type(exc).__name__}: {text[0] if text else ''}") from exc
    return model
