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


@pytest.mark.parametrize("robot", ROBOTS)
def test_reading_the_state_does_not_change_the_trajectory(robot):
    runs = []
    for read in (False, True):
        env = LocomotionEnv(robot=robot, task="push", init_joint_noise=0.05)
        env.reset(seed=1)
        rng = np.random.default_rng(9)
        for _ in range(100):
            env.step(rng.uniform(-0.5, 0.5, 12))
            if read:
                env.robot_state()
        runs.append(env.data.qpos.copy())
    assert np.array_equal(*runs)


def test_motor_mode_reset_forgets_the_previous_episode():
    env = LocomotionEnv(robot="biped", action_mode="motor", control_dt=0.002)
    first, _ = env.reset(seed=0)
    spec = env.robot
    env.step(np.concatenate([spec.q_home, np.zeros(12), np.full(12, 1.0), np.zeros(12), np.full(12, 3.0)]))
    again, _ = env.reset(seed=0)
    assert np.array_equal(first, again)
