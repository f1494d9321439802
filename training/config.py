"""Training configs as dataclasses: PPO hyper-parameters (legged_gym / MuJoCo Playground recipes,
REFERENCES.md) and the rsl-rl-lib 5.x runner dictionary built from them."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class PPOConfig:
    num_envs: int = 64
    steps_per_env: int = 24  # rollout length per env and update
    # legged_gym's (512, 256, 128) spends as long in the update as in collection on one core
    hidden: tuple[int, ...] = (256, 128, 128)
    activation: str = "elu"
    learning_rate: float = 3e-4
    # rsl-rl's "adaptive" schedule (KL 0.01, legged_gym's) drove the rate to its 1e-5 floor within
    # a few iterations at 64-128 envs (measured: 1e-5 for 500 iterations, no walking); fixed it is
    schedule: str = "fixed"
    desired_kl: float = 0.01  # used by the adaptive schedule; SB3 stops an update's epochs at 2x it
    clip: float = 0.2
    # 0.01 (legged_gym's) grew the action std 0.33 -> 0.53 (quadruped) and 0.50 -> 1.03 (biped) over
    # 1,100 rsl-rl iterations at 128 envs while the reward plateaued (measured): the bonus outweighed
    # the small-batch policy gradient
    entropy_coef: float = 0.002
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
                      "learning_rate": ppo.learning_rate, "desired_kl": ppo.desired_kl, "schedule": ppo.schedule},
        "actor": {**mlp, "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": ppo.init_std}},
        "critic": dict(mlp),
    }
