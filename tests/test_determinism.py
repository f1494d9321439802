"""Same seed, same everything: episodes are bit-for-bit repeatable."""

import numpy as np
import pytest
from locobench.envs import LocomotionEnv

ROBOTS = ("quadruped", "biped")


def _trajectory(robot: str, seed: int, task: str) -> np.ndarray:
    env = LocomotionEnv(robot=robot, task=task, init_joint_noise=0.05, friction=(0.5, 1.2))
    env.reset(seed=seed)
    rng = np.random.default_rng(123)
    rows = []
    for _ in range(300):
        obs, rew, term, trunc, info = env.step(rng.uniform(-0.5, 0.5, 12))
        rows.append(np.concatenate([env.data.qpos, env.data.qvel, obs, [rew], info["command"]]))
        if term or trunc:
            env.reset()
    return np.array(rows)


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("task", ["push", "terrain"])
def test_same_seed_bit_identical(robot, task):
    a, b = _trajectory(robot, 3, task), _trajectory(robot, 3, task)
    assert np.array_equal(a, b)


@pytest.mark.parametrize("robot", ROBOTS)
def test_other_seed_differs(robot):
    assert not np.array_equal(_trajectory(robot, 3, "push"), _trajectory(robot, 4, "push"))
