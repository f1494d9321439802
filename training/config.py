"""Training configs as dataclasses: PPO hyper-parameters (legged_gym / MuJoCo Playground recipes,
REFERENCES.md) and the rsl-rl-lib 5.x runner dictionary built from them."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PPOConfig:
    num_envs: int = 64
    steps_per_env: int = 24  # rollout length per env and update
    hidden: tuple[int, ...] = (512, 256, 128)
    activation: str = "elu"
    learning_rate: float = 1e-3
    desired_kl: float = 0.01  # adaptive learning rate
    clip: float = 0.2
    entropy_coef: float = 0.01
    epochs: int = 5
    minibatches: int = 4
    gamma: float = 0.99
    lam: float = 0.95
    # initial action std: with 1.0 (x the 0.5 rad action scale) random episodes end within 0.5 s;
    # with 0.5 the quadruped learns to stay up within ~300 rsl-rl iterations (measured)
    init_std: float = 0.5
    save_interval: int = 50


def rsl_rl_train_config(ppo: PPOConfig) -> dict:
    """The OnPolicyRunner config: actor on the "policy" group, critic on "policy" + "critic"."""
    mlp = {"class_name": "MLPModel", "hidden_dims": list(ppo.hidden), "activation": ppo.activation,
           "obs_normalization": True}
    return {
        "num_steps_per_env": ppo.steps_per_env,
        "save_interval": ppo.save_interval,
        "obs_groups": {"actor": ["policy"], "critic": ["policy", "critic"]},
        "algorithm": {"class_name": "PPO", "num_learning_epochs": ppo.epochs, "num_mini_batches": ppo.minibatches,
                      "clip_param": ppo.clip, "gamma": ppo.gamma, "lam": ppo.lam, "entropy_coef": ppo.entropy_coef,
                      "learning_rate": ppo.learning_rate, "desired_kl": ppo.desired_kl, "schedule": "adaptive"},
        "actor": {**mlp, "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": ppo.init_std}},
        "critic": dict(mlp),
    }
