"""Offscreen rendering works headless (EGL); skips with a reason where no GL backend exists."""

import numpy as np
import pytest
from locobench.envs import LocomotionEnv


def _render_or_skip(env):
    try:
        return env.render()
    except RuntimeError as exc:
        pytest.skip(f"no offscreen GL backend here: {exc}")


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_rgb_array_shows_the_robot(robot):
    env = LocomotionEnv(robot=robot, render_mode="rgb_array", task="terrain")
    env.reset(seed=0)
    frame = _render_or_skip(env)
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert frame.std() > 10  # not a blank image
    rng = np.random.default_rng(0)
    for _ in range(25):  # move the legs: the picture changes
        env.step(rng.uniform(-1, 1, 12))
    assert np.abs(_render_or_skip(env).astype(int) - frame).mean() > 0.5
    env.close()


def test_vector_env_renders_env_zero():
    import gymnasium as gym

    vec = gym.make_vec("locobench/QuadrupedFlat-v0", num_envs=2, vectorization_mode="vector_entry_point",
                       render_mode="rgb_array")
    vec.reset(seed=0)
    frame = _render_or_skip(vec)
    assert frame.shape == (480, 640, 3)
    vec.close()
