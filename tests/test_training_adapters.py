"""The RL adapters over the batched core: same-step autoreset, and both libraries train on them."""

import numpy as np
import pytest
import torch
from locobench.envs import EnvConfig
from locobench.training.batched import BatchedTask
from locobench.training.config import PPOConfig, rsl_rl_train_config
from locobench.training.rsl_rl_env import LocomotionRslRlVecEnv
from locobench.training.sb3_env import LocomotionSB3VecEnv


def test_same_step_autoreset_returns_the_new_episode_and_keeps_the_last_observation():
    task = BatchedTask(EnvConfig(robot="quadruped", max_episode_s=0.1), num_envs=3, seed=4)
    for _ in range(4):
        out = task.step(np.zeros((3, 12)))
        assert not out.done.any()
    out = task.step(np.zeros((3, 12)))  # the fifth 0.02 s step reaches the 0.1 s limit
    assert out.truncated.all() and not out.terminated.any()
    assert [(i, n) for i, _, n in out.finished] == [(0, 5), (1, 5), (2, 5)]
    assert out.final_obs["policy"].shape == (3, 45) and out.obs["critic"].shape[0] == 3
    assert not np.array_equal(out.final_obs["policy"], out.obs["policy"])  # a fresh episode started
    assert (task.core.episode_steps == 0).all()


def test_sb3_ppo_trains_on_the_batched_env():
    from stable_baselines3 import PPO

    venv = LocomotionSB3VecEnv(EnvConfig(robot="quadruped", max_episode_s=0.5), num_envs=4, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=256)
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4, 12) and np.isfinite(action).all()


def test_sb3_terminal_observation_and_timeout_flag():
    venv = LocomotionSB3VecEnv(EnvConfig(robot="biped", max_episode_s=0.04), num_envs=2, seed=0)
    venv.reset()
    venv.step(np.zeros((2, 12)))
    obs, rewards, dones, infos = venv.step(np.zeros((2, 12)))
    assert dones.all() and all(info["TimeLimit.truncated"] for info in infos)
    assert all(info["terminal_observation"].shape == (45,) for info in infos)
    assert infos[0]["episode"]["l"] == 2


def rsl_rl_config(num_steps: int = 8) -> dict:
    """The package's runner config, shrunk to test size."""
    return rsl_rl_train_config(PPOConfig(steps_per_env=num_steps, hidden=(32, 32), epochs=1, minibatches=2))


def test_rsl_rl_runner_trains_on_the_batched_env():
    from rsl_rl.runners import OnPolicyRunner

    torch.manual_seed(0)
    env = LocomotionRslRlVecEnv(EnvConfig(robot="biped", task="push", max_episode_s=0.2), num_envs=4, seed=0)
    obs = env.get_observations()
    assert set(obs.keys()) == {"policy", "critic"} and obs["policy"].shape == (4, 45)
    runner = OnPolicyRunner(env, rsl_rl_config(), log_dir=None, device="cpu")
    before = [p.detach().clone() for p in runner.alg.actor.parameters()]
    runner.learn(num_learning_iterations=2)
    after = list(runner.alg.actor.parameters())
    assert any(not torch.equal(a, b) for a, b in zip(after, before, strict=True))  # PPO updated the actor
    env.episode_length_buf = torch.tensor([0, 3, 5, 7])  # rsl-rl's random episode starts reach the core
    np.testing.assert_array_equal(env.task.core.episode_steps, [0, 3, 5, 7])


def test_rsl_rl_step_reports_time_outs_and_episode_logs():
    env = LocomotionRslRlVecEnv(EnvConfig(robot="quadruped", max_episode_s=0.04), num_envs=2, seed=0)
    env.step(torch.zeros(2, 12))
    obs, rewards, dones, extras = env.step(torch.zeros(2, 12))
    assert dones.tolist() == [1, 1] and extras["time_outs"].all()
    assert extras["log"]["/episode_length"] == pytest.approx(2.0)
