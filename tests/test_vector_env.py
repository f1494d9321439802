"""The native batched env equals N single envs with the same seeds."""

import gymnasium as gym
import numpy as np
import pytest
from autoreset import step_like_vector_env
from locobench.envs import LocomotionEnv
from locobench.envs.vector_env import LocomotionVectorEnv


@pytest.mark.parametrize("action_mode", ["position", "motor"])
@pytest.mark.parametrize("env_id", ["locobench/QuadrupedPush-v0", "locobench/BipedPush-v0"])
def test_make_vec_matches_single_envs(env_id, action_mode):
    n, steps, seed = 16, 150, 7
    options = {"init_joint_noise": 0.05, "max_episode_s": 1.0, "action_mode": action_mode}  # autoresets happen
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **options)
    assert isinstance(vec.unwrapped, LocomotionVectorEnv)
    singles = [gym.make(env_id, **options).unwrapped for _ in range(n)]
    obs_v, _ = vec.reset(seed=seed)
    obs_s = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
    np.testing.assert_array_equal(obs_v, obs_s)
    rng = np.random.default_rng(0)
    done = np.zeros(n, dtype=bool)
    max_diff, resets = 0.0, 0
    spec = singles[0].robot
    for _ in range(steps):
        if action_mode == "position":
            actions = rng.uniform(-0.5, 0.5, (n, spec.n_joints))
        else:  # random gains and torques per env: exercises the per-slot motor parameters
            nj = spec.n_joints
            actions = np.concatenate([spec.q_home + rng.uniform(-0.3, 0.3, (n, nj)), rng.uniform(-1, 1, (n, nj)),
                                      rng.uniform(10, 80, (n, nj)), rng.uniform(0, 2, (n, nj)),
                                      rng.uniform(-5, 5, (n, nj))], axis=1)
        obs_v, rew_v, term_v, trunc_v, _ = vec.step(actions)
        reference, reset = step_like_vector_env(singles, actions, done)
        resets += reset
        for i, ((obs, rew, term, trunc), env) in enumerate(zip(reference, singles, strict=True)):
            qpos_v = vec.unwrapped.core.slots[i].data.qpos
            max_diff = max(max_diff, float(np.abs(qpos_v - env.data.qpos).max()))
            assert (rew_v[i], term_v[i], trunc_v[i]) == (pytest.approx(rew, abs=1e-9), term, trunc)
            np.testing.assert_allclose(obs_v[i], obs, atol=1e-6)
    assert max_diff <= 1e-9
    assert resets >= n  # every env went through at least one autoreset
    vec.close()


def test_vector_env_takes_a_list_of_seeds():
    vec = gym.make_vec("locobench/BipedFlat-v0", num_envs=3, vectorization_mode="vector_entry_point",
                       init_joint_noise=0.05)
    obs_list, _ = vec.reset(seed=[5, 6, 7])
    obs_int, _ = vec.reset(seed=np.int64(5))
    np.testing.assert_array_equal(obs_list, obs_int)


def test_vector_env_spaces_and_shapes():
    vec = gym.make_vec("locobench/QuadrupedFlat-v0", num_envs=4, vectorization_mode="vector_entry_point")
    obs, _ = vec.reset(seed=0)
    assert obs.shape == (4, 45) and vec.action_space.shape == (4, 12)
    obs, rew, term, trunc, info = vec.step(np.zeros((4, 12)))
    assert rew.shape == term.shape == trunc.shape == (4,)
    assert vec.observation_space.contains(obs.astype(np.float32))


def test_single_env_steps_its_control_dt():
    env = LocomotionEnv(robot="biped", control_dt=0.01)
    env.reset(seed=0)
    for _ in range(7):
        env.step(np.zeros(12))
    assert env.time == pytest.approx(0.07)
    assert env.data.time == pytest.approx(0.07)


def test_a_diverged_env_of_a_batch_is_flagged_terminated_and_zeroed_alone(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the working directory
    env = LocomotionVectorEnv(3, robot="quadruped")
    env.reset(seed=0)
    env.core.slots[1].data.qvel[6] = np.nan
    obs, reward, terminated, _, info = env.step(np.zeros((3, 12)))
    assert terminated.tolist() == [False, True, False]
    assert info["diverged"].tolist() == [False, True, False] and info["_diverged"].tolist() == [False, True, False]
    assert np.isfinite(obs).all() and np.isfinite(reward).all() and not obs[1].any() and obs[0].any()
    _, _, terminated, _, info = env.step(np.zeros((3, 12)))  # env 1 was reset: it runs on
    assert not terminated.any() and "diverged" not in info
