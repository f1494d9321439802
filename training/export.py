"""Turn a trained stable-baselines3 or rsl-rl actor into the framework-neutral policy checkpoint."""

from __future__ import annotations

import torch
from locobench.controllers.ppo import PolicyNetwork
from torch import nn


def _copy_linears(network: PolicyNetwork, source: list[nn.Linear]) -> PolicyNetwork:
    target = network.linear_layers()
    if [(m.in_features, m.out_features) for m in target] != [(m.in_features, m.out_features) for m in source]:
        raise ValueError("the policy network's layer sizes do not match the trained actor's")
    with torch.no_grad():
        for t, s in zip(target, source, strict=True):
            t.weight.copy_(s.weight)
            t.bias.copy_(s.bias)
    return network


def from_sb3(model, activation: str = "elu") -> PolicyNetwork:
    """SB3 PPO MlpPolicy: mlp_extractor.policy_net + action_net give the Gaussian mean."""
    policy = model.policy
    source = [m for m in policy.mlp_extractor.policy_net if isinstance(m, nn.Linear)] + [policy.action_net]
    hidden = [m.out_features for m in source[:-1]]
    network = PolicyNetwork(source[0].in_features, source[-1].out_features, hidden, activation)
    return _copy_linears(network, source)


def from_rsl_rl(actor, activation: str = "elu") -> PolicyNetwork:
    """rsl-rl 5.x MLPModel: EmpiricalNormalization then an MLP whose output is the Gaussian mean."""
    source = [m for m in actor.mlp if isinstance(m, nn.Linear)]
    hidden = [m.out_features for m in source[:-1]]
    network = _copy_linears(PolicyNetwork(source[0].in_features, source[-1].out_features, hidden, activation), source)
    normalizer = actor.obs_normalizer
    if isinstance(normalizer, nn.Module) and hasattr(normalizer, "_mean"):
        with torch.no_grad():
            network.obs_mean.copy_(normalizer._mean.squeeze(0))
            network.obs_scale.copy_(normalizer._std.squeeze(0) + normalizer.eps)
    return network


def from_rsl_rl_checkpoint(path: str, activation: str = "elu", eps: float = 1e-2) -> PolicyNetwork:
    """A policy from an rsl-rl checkpoint file (model_N.pt) without rebuilding its runner: the actor's
    `mlp.*` linear layers and its EmpiricalNormalization buffers (eps as rsl-rl's default)."""
    state = torch.load(path, map_location="cpu", weights_only=True)["actor_state_dict"]
    weights = sorted((int(k.split(".")[1]), k) for k in state if k.startswith("mlp.") and k.endswith(".weight"))
    dims = [state[weights[0][1]].shape[1]] + [state[k].shape[0] for _, k in weights]
    network = PolicyNetwork(dims[0], dims[-1], dims[1:-1], activation)
    with torch.no_grad():
        for layer, (index, key) in zip(network.linear_layers(), weights, strict=True):
            layer.weight.copy_(state[key])
            layer.bias.copy_(state[f"mlp.{index}.bias"])
        if "obs_normalizer._mean" in state:
            network.obs_mean.copy_(state["obs_normalizer._mean"].squeeze(0))
            network.obs_scale.copy_(state["obs_normalizer._std"].squeeze(0) + eps)
    return network
