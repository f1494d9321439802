"""Envs survive being copied (deepcopy, pickle, cloudpickle, spawned vector workers), render headless
with a clear error for the viewer, pass Gymnasium's checker, and honour make_vec's max_episode_steps."""

import copy
import pickle

import cloudpickle
import gymnasium as gym
import numpy as np
import pytest
from autoreset import step_like_vector_env
from gymnasium.utils.env_checker import check_env
from locobench.envs.rendering import has_display

STEPS = 200
COPIES = {
    "deepcopy": copy.deepcopy,
    "pickle": lambda env: pickle.loads(pickle.dumps(env)),
    "cloudpickle": lambda env: cloudpickle.loads(cloudpickle.dumps(env)),
}


def _actions(n_joints: int, steps: int = STEPS, seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-0.3, 0.3, (steps, n_joints))


def _rollout(env, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Observations and rewards under `actions`, resetting (unseeded: the env's own generator goes on)
    after a fall or time-out, as a training loop would."""
    obs, rewards = [], []
    for a in actions:
        o, r, terminated, truncated, _ = env.step(a)
        obs.append(o)
        rewards.append(r)
        if terminated or truncated:
            env.reset()
    return np.array(obs), np.array(rewards)


@pytest.mark.parametrize("how", list(COPIES))
@pytest.mark.parametrize("env_id", ["locobench/QuadrupedPush-v0", "locobench/BipedTerrain-v0"])
def test_a_copied_env_runs_like_a_fresh_one(env_id, how):
    original = gym.make(env_id, init_joint_noise=0.05)
    original.reset(seed=11)
    copied = COPIES[how](original)
    fresh = gym.make(env_id, init_joint_noise=0.05)
    fresh.reset(seed=11)
    actions = _actions(copied.unwrapped.robot.n_joints)
    obs_c, rew_c = _rollout(copied, actions)
    obs_f, rew_f = _rollout(fresh, actions)
    np.testing.assert_array_equal(obs_c, obs_f)
    np.testing.assert_array_equal(rew_c, rew_f)
    assert np.isfinite(rew_c).all() and np.abs(obs_c[1:] - obs_c[:-1]).max() > 0  # it moved
    # the original is untouched by its copy's steps: it now runs the same episode too
    obs_o, rew_o = _rollout(original, actions)
    np.testing.assert_array_equal(obs_o, obs_f)
    np.testing.assert_array_equal(rew_o, rew_f)


def test_a_copy_made_mid_episode_continues_it():
    env = gym.make("locobench/QuadrupedFlat-v0", command={"vx": 0.3})
    env.reset(seed=2)
    actions = _actions(12, 260)
    _rollout(env, actions[:60])
    copied = copy.deepcopy(env)
    obs_a, rew_a = _rollout(env, actions[60:])
    obs_b, rew_b = _rollout(copied, actions[60:])
    np.testing.assert_array_equal(obs_a, obs_b)
    np.testing.assert_array_equal(rew_a, rew_b)


def test_a_copied_motor_mode_env_takes_the_commands():
    """Motor mode writes the gains into the model each step: the copy's own model must get them."""
    from locobench.envs import LocomotionEnv

    env = LocomotionEnv(robot="quadruped", action_mode="motor", control_dt=0.002)
    env.reset(seed=0)
    copied = pickle.loads(pickle.dumps(env))
    spec = copied.robot
    limp = np.concatenate([spec.q_home, np.zeros(12), np.zeros(12), np.zeros(12), np.zeros(12)])
    hold = np.concatenate([spec.q_home, np.zeros(12), np.asarray(spec.kp), np.asarray(spec.kd), np.zeros(12)])
    for _ in range(300):  # the copy: no gains, no torque, so it sags; the original holds home
        copied.step(limp)
        env.step(hold)
    assert copied.base_height_above_terrain() < 0.7 * spec.nominal_height
    assert env.base_height_above_terrain() > 0.8 * spec.nominal_height  # each got its own commands (PD sags ~15 %)


def test_async_spawn_vector_env_matches_single_envs():
    env_id, n, seed = "locobench/QuadrupedPush-v0", 2, 3
    vec = gym.make_vec(env_id, n, vectorization_mode="async", vector_kwargs={"context": "spawn"},
                       max_episode_steps=120)
    singles = [gym.make(env_id, max_episode_steps=120) for _ in range(n)]
    try:
        obs_v, _ = vec.reset(seed=seed)
        obs_s = np.stack([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)])
        np.testing.assert_array_equal(obs_v, obs_s)
        actions = np.random.default_rng(0).uniform(-0.3, 0.3, (STEPS, n, 12))
        done = np.zeros(n, dtype=bool)
        resets = 0
        for a in actions:
            obs_v, rew_v, term_v, trunc_v, _ = vec.step(a)
            reference, reset = step_like_vector_env(singles, a, done)
            resets += reset
            for i, (obs, rew, term, trunc) in enumerate(reference):
                np.testing.assert_array_equal(obs_v[i], obs)
                assert (rew_v[i], term_v[i], trunc_v[i]) == (rew, term, trunc)
        assert resets >= n  # the 120-step limit made every worker start a second episode
    finally:
        vec.close()


def test_make_vec_vector_entry_point_honours_max_episode_steps():
    vec = gym.make_vec("locobench/QuadrupedFlat-v0", num_envs=3, vectorization_mode="vector_entry_point",
                       max_episode_steps=50)
    vec.reset(seed=0)
    for step in range(1, 51):
        _, _, terminated, truncated, _ = vec.step(np.zeros((3, 12)))
        assert not terminated.any()
        assert truncated.all() == (step == 50) and truncated.any() == (step == 50)
    obs, reward, _, truncated, _ = vec.step(np.zeros((3, 12)))  # next-step autoreset
    assert not truncated.any() and (reward == 0).all()


def test_human_rendering_without_a_display_is_a_python_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="rgb_array.*locobench view --video"):
        gym.make("locobench/QuadrupedFlat-v0", render_mode="human")
    env = gym.make("locobench/BipedFlat-v0")
    assert env.unwrapped.metadata["render_modes"] == ["rgb_array"]  # what this process can render


@pytest.mark.skipif(has_display(), reason="checks the headless case; a display is set here")
@pytest.mark.parametrize("env_id", ["locobench/QuadrupedTerrain-v0", "locobench/BipedPush-v0"])
def test_check_env_with_default_arguments_completes_headless(env_id):
    env = gym.make(env_id, render_mode="rgb_array", width=64, height=48)
    try:
        with pytest.warns(UserWarning, match="different from the unwrapped"):  # gym.make's wrappers, as it says
            check_env(env)
        check_env(env.unwrapped)
    except RuntimeError as exc:
        if "offscreen rendering failed" in str(exc):
            pytest.skip(f"no offscreen GL backend here: {exc}")
        raise


def test_render_size_and_camera_options():
    from locobench.envs import LocomotionEnv

    env = LocomotionEnv(robot="quadruped", render_mode="rgb_array", width=96, height=64, camera=-1)
    env.reset(seed=0)
    try:
        frame = env.render()
    except RuntimeError as exc:
        pytest.skip(f"no offscreen GL backend here: {exc}")
    assert frame.shape == (64, 96, 3) and frame.std() > 5
    env.close()
    with pytest.raises(ValueError, match="no camera 'nope'.*track"):
        LocomotionEnv(robot="quadruped", render_mode="rgb_array", camera="nope")
    with pytest.raises(ValueError, match="camera id 99"):
        LocomotionEnv(robot="biped", render_mode="rgb_array", camera=99)
    with pytest.raises(ValueError, match="width"):
        LocomotionEnv(robot="quadruped", render_mode="rgb_array", width=0)
