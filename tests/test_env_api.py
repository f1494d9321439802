"""Gymnasium / stable-baselines3 API conformance of every registered id, in both action modes."""

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from locobench.envs import ENV_IDS, LocomotionEnv
from stable_baselines3.common.env_checker import check_env as sb3_check_env


@pytest.mark.parametrize("action_mode", ["position", "motor"])
@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_check_env_passes(env_id, action_mode):
    env = gym.make(env_id, action_mode=action_mode, control_dt=0.02 if action_mode == "position" else 0.002)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        gym_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
    # a checker warning counts as a failure, but for the advice to normalise the motor-mode action
    # space: a JointCommand is physical (rad, Nm/rad, Nm) by design
    problems = [str(w.message) for w in caught if "symmetric and normalized" not in str(w.message)]
    assert problems == []
    env.close()


def test_privileged_observation_groups():
    env = LocomotionEnv(robot="quadruped", task="terrain", privileged_obs=True)
    gym_check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"policy", "critic"}
    assert obs["critic"].shape == env.observation_space["critic"].shape
    # the height scan sees the terrain: rough ground gives a non-constant scan somewhere on the patch
    env.core.slots[0].data.qpos[0] = 2.0
    env.step(np.zeros(12))
    scan = env.core.privileged()[0][-env.config.observation.n_scan:]
    assert np.ptp(scan) > 1e-3


def test_actor_observation_has_no_base_linear_velocity():
    env = LocomotionEnv(robot="quadruped")
    env.reset(seed=0)
    obs0 = env.core.observations()[0].copy()
    env.core.qvel[0, 0:3] = [1.0, -0.5, 0.2]  # change only the base linear velocity
    env.core.derive()
    assert np.array_equal(env.core.observations()[0], obs0)


def test_make_from_another_project():
    """gym.make("locobench.envs:ID") imports and registers the package on its own."""
    code = ("import gymnasium as gym; env = gym.make('locobench.envs:locobench/BipedFlat-v0'); "
            "obs, _ = env.reset(seed=1); print(obs.shape)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(45,)"


def test_position_action_is_pd_around_home_with_default_gains():
    """The torque a position action produces is kp (q_home + scale a - q) - kd dq, clipped."""
    env = LocomotionEnv(robot="quadruped", control_dt=0.002)
    env.reset(seed=0)
    spec, d = env.robot, env.data
    a = np.linspace(-1, 1, 12)
    q, dq = d.qpos[spec.qpos_idx].copy(), d.qvel[spec.dof_idx].copy()
    env.step(a)
    kp, kd = np.asarray(spec.kp), np.asarray(spec.kd)
    want = np.clip(kp * (spec.q_home + spec.action_scale * a - q) - kd * dq, *spec.torque_envelope(dq))
    np.testing.assert_allclose(d.actuator_force[spec.actuator_idx], want, atol=1e-9)

    # out-of-range actions are clipped to [-1, 1]
    clipped, unclipped = LocomotionEnv(robot="quadruped"), LocomotionEnv(robot="quadruped")
    clipped.reset(seed=1)
    unclipped.reset(seed=1)
    clipped.step(np.full(12, 5.0))
    unclipped.step(np.ones(12))
    np.testing.assert_array_equal(clipped.data.qpos, unclipped.data.qpos)


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_actor_observation_from_robot_state_matches_the_env(robot):
    """A policy run as a controller rebuilds the env's observation from RobotState exactly."""
    from locobench.envs.observations import actor_obs_from_state

    env = LocomotionEnv(robot=robot, task="push", init_joint_noise=0.05, command={"sample": True})
    env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(30):
        action = rng.uniform(-1, 1, 12)
        obs, *_ = env.step(action)
        rebuilt = actor_obs_from_state(env.config.observation, env.robot.q_home, env.robot_state(), action,
                                       env.command)
        np.testing.assert_allclose(rebuilt, obs, atol=1e-6)


def test_domain_randomisation_of_payload_and_motor_strength():
    env = LocomotionEnv(robot="quadruped", added_mass=(1.0, 2.0), motor_strength=(0.8, 0.9), privileged_obs=True,
                        control_dt=0.002, push={"pushes": [{"dv": 0.5, "start_s": 0.0, "duration_s": 0.01}]})
    spec = env.robot
    for seed in range(3):
        env.reset(seed=seed)
        slot = env.core.slots[0]
        added = env.model.body_mass[spec.torso_id] - spec.model.body_mass[spec.torso_id]
        assert 1.0 <= added <= 2.0 and slot.total_mass == pytest.approx(spec.total_mass + added)
        assert 0.8 <= slot.motor_strength <= 0.9
        q, dq = env.data.qpos[spec.qpos_idx].copy(), env.data.qvel[spec.dof_idx].copy()
        obs, *_ = env.step(np.full(12, 0.3))
        pd = np.asarray(spec.kp) * (spec.q_home + spec.action_scale * 0.3 - q) - np.asarray(spec.kd) * dq
        want = np.clip(slot.motor_strength * pd, *spec.torque_envelope(dq))
        np.testing.assert_allclose(env.data.actuator_force[spec.actuator_idx], want, atol=1e-9)
        assert np.linalg.norm(slot.push_force) == pytest.approx(slot.total_mass * 0.5 / 0.01)  # the heavier robot
        n = env.config.observation.n_scan
        np.testing.assert_allclose(obs["critic"][-n - 2:-n], [added / spec.total_mass, slot.motor_strength], rtol=1e-6)


def test_a_diverged_simulation_ends_the_episode_with_a_flag_and_no_nan(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the working directory
    env = LocomotionEnv(robot="quadruped")
    env.reset(seed=0)
    obs, _, terminated, _, info = env.step(np.zeros(12))
    assert not terminated and not info["diverged"]
    env.unwrapped.core.slots[0].data.qvel[6] = 1e12  # MuJoCo finds a huge velocity and resets its data
    obs, reward, terminated, _, info = env.step(np.zeros(12))
    assert terminated and info["diverged"]
    assert np.isfinite(obs).all() and np.isfinite(reward)
    env.reset(seed=1)
    _, _, terminated, _, info = env.step(np.zeros(12))
    assert not terminated and not info["diverged"]  # a new episode starts clean


def test_a_diverged_episode_is_an_error_in_its_record(tmp_path, monkeypatch):
    from locobench.eval.runner import run_episode

    monkeypatch.chdir(tmp_path)
    advance = LocomotionEnv.advance

    def blow_up(self, command, delay_s=0.0):
        if self.physics_step > 100:
            self.core.slots[0].data.qvel[:] = np.nan
        return advance(self, command, delay_s)

    monkeypatch.setattr(LocomotionEnv, "advance", blow_up)
    r = run_episode("quadruped", "stand", "flat:vx=0,duration=2", seed=0)
    assert r["error"].startswith("SimulationDiverged") and not r["fell"] and not r["success"]
    assert r["failure"] == "error"
    # what was measured after the blow-up describes a broken state: nothing of it is kept
    assert r["vel_rmse"] is None and r["cost_of_transport"] is None and r["touchdown_count"] == 0
    assert r["distance_m"] == 0.0 and r["duration_s"] > 0.2
