"""`stand` (PD to home + gravity compensation) keeps each robot standing: the models are sound."""

import numpy as np
import pytest
from locobench.controllers import make_controller
from locobench.envs import LocomotionEnv

ROBOTS = ("quadruped", "biped")


@pytest.mark.parametrize("robot", ROBOTS)
def test_stand_holds_height_and_place_for_10_s(robot):
    ctrl = make_controller("stand", robot)
    env = LocomotionEnv(robot=robot, action_mode="motor", control_dt=ctrl.control_dt, command={"vx": 0.0})
    env.reset(seed=0)
    ctrl.reset(env.robot, env.robot_state())
    heights, drifts = [], []
    while env.time < 10.0 - 1e-9:
        state = env.robot_state()
        terminated, _ = env.advance(ctrl.act(state, env.command))
        assert not terminated
        heights.append(env.data.qpos[2])
        drifts.append(np.linalg.norm(env.data.qpos[:2]))
    err = np.abs(np.array(heights) - env.robot.nominal_height)
    drift = max(drifts)
    assert err.max() < 0.02, f"base height off nominal by {err.max():.4f} m"
    assert drift < 0.05, f"drifted {drift:.4f} m"
    assert len(ctrl.stats.act_ms) == round(10.0 / ctrl.control_dt)


@pytest.mark.parametrize("robot", ROBOTS)
def test_gravity_compensation_is_what_keeps_the_height(robot):
    """Without the feed-forward the same PD sags (or falls): the compensation is doing real work."""
    ctrl = make_controller("stand", robot, gravity_comp=False)
    env = LocomotionEnv(robot=robot, action_mode="motor", control_dt=ctrl.control_dt, max_episode_s=3.0)
    env.reset(seed=0)
    ctrl.reset(env.robot, env.robot_state())
    fell = False
    while env.time < 3.0 - 1e-9 and not fell:
        fell, _ = env.advance(ctrl.act(env.robot_state(), env.command))
    assert fell or env.robot.nominal_height - env.data.qpos[2] > 0.02


@pytest.mark.parametrize("robot", ROBOTS)
def test_stand_feed_forward_balances_the_weight(robot):
    """At home, the commanded torques produce ground forces that carry m g."""
    ctrl = make_controller("stand", robot)
    env = LocomotionEnv(robot=robot, action_mode="motor", control_dt=ctrl.control_dt)
    env.reset(seed=0)
    ctrl.reset(env.robot, env.robot_state())
    for _ in range(50):
        env.advance(ctrl.act(env.robot_state(), env.command))
    state = env.robot_state()
    weight = env.robot.total_mass * 9.81
    assert state.foot_contact.all()
    assert state.foot_force[:, 2].sum() == pytest.approx(weight, rel=0.02)
