"""The policy checkpoint format and the `ppo` controller: exported policies act like the trained ones."""

from pathlib import Path

import numpy as np
import pytest
import torch
from locobench.controllers import make_controller
from locobench.controllers.ppo import PolicyNetwork, load_policy, save_policy
from locobench.envs import EnvConfig, LocomotionEnv
from locobench.eval.cli import main
from locobench.eval.runner import run_episode
from locobench.training.export import from_rsl_rl, from_sb3


def test_checkpoint_round_trip_is_safe_and_exact(tmp_path):
    torch.manual_seed(0)
    net = PolicyNetwork(45, 12, [16, 8], "elu")
    net.obs_mean.uniform_(-1, 1)
    path = tmp_path / "p.pt"
    save_policy(path, net, {"robot": "quadruped", "control_dt": 0.02})
    loaded, meta = load_policy(path)
    obs = torch.randn(5, 45)
    assert torch.equal(loaded(obs), net(obs)) and meta["control_dt"] == 0.02
    torch.save({"format": "other"}, tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="not a locobench-policy-v1"):
        load_policy(tmp_path / "bad.pt")


def test_a_policy_trained_with_another_action_scale_is_refused(tmp_path):
    net = PolicyNetwork(45, 12, [8], "elu")
    save_policy(tmp_path / "p.pt", net, {"robot": "biped", "control_dt": 0.02, "action_scale": 0.25})
    with pytest.raises(ValueError, match="action_scale 0.25"):
        make_controller("ppo", "biped", policy=str(tmp_path / "p.pt"))
    save_policy(tmp_path / "old.pt", net, {"robot": "biped", "control_dt": 0.02})  # before scales were recorded
    with pytest.raises(ValueError, match="does not record the action_scale"):
        make_controller("ppo", "biped", policy=str(tmp_path / "old.pt"))
    save_policy(tmp_path / "q.pt", net, {"robot": "biped", "control_dt": 0.02, "action_scale": 0.5})
    assert make_controller("ppo", "biped", policy=str(tmp_path / "q.pt")).control_dt == 0.02


def test_sb3_policy_exports_and_runs_as_a_controller(tmp_path):
    from locobench.training.sb3_env import LocomotionSB3VecEnv
    from stable_baselines3 import PPO

    venv = LocomotionSB3VecEnv(EnvConfig(robot="quadruped", max_episode_s=0.5), num_envs=4, seed=0)
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0, device="cpu",
                policy_kwargs={"net_arch": [32, 32], "activation_fn": torch.nn.ELU})
    model.learn(64)
    net = from_sb3(model)
    obs = venv.reset()
    want, _ = model.predict(obs, deterministic=True)  # SB3 clips to the action space
    got = np.clip(net(torch.as_tensor(obs)).detach().numpy(), -1, 1)
    np.testing.assert_allclose(got, want, atol=1e-5)
    path = tmp_path / "sb3.pt"
    save_policy(path, net, {"robot": "quadruped", "control_dt": 0.02, "framework": "sb3", "action_scale": 0.5})
    r = run_episode("quadruped", make_controller("ppo", "quadruped", policy=str(path)), "flat:vx=0,duration=1")
    assert r["error"] is None and r["act_ms_p95"] > 0


def test_rsl_rl_policy_exports_with_its_normalisation():
    from locobench.training.config import PPOConfig, rsl_rl_train_config
    from locobench.training.rsl_rl_env import LocomotionRslRlVecEnv
    from rsl_rl.runners import OnPolicyRunner

    torch.manual_seed(0)
    env = LocomotionRslRlVecEnv(EnvConfig(robot="biped", max_episode_s=0.2), num_envs=4, seed=0)
    cfg = rsl_rl_train_config(PPOConfig(steps_per_env=8, hidden=(32, 32), epochs=1, minibatches=2))
    runner = OnPolicyRunner(env, cfg, log_dir=None, device="cpu")
    runner.learn(2)
    actor = runner.alg.actor
    actor.eval()
    obs = env.get_observations()
    with torch.no_grad():
        want = actor(obs)
        got = from_rsl_rl(actor)(obs["policy"])
    torch.testing.assert_close(got, want, atol=1e-5, rtol=1e-5)


def test_controller_observation_matches_the_env_it_was_trained_in(tmp_path):
    """Driving the env with the controller's commands equals driving it with the policy's actions."""
    torch.manual_seed(1)
    net = PolicyNetwork(45, 12, [16], "tanh")
    path = tmp_path / "p.pt"
    save_policy(path, net, {"robot": "biped", "control_dt": 0.02, "action_scale": 0.5})
    ctrl = make_controller("ppo", "biped", policy=str(path))
    env = LocomotionEnv(robot="biped", command={"vx": 0.2})
    obs, _ = env.reset(seed=0)
    ctrl.reset(env.robot, env.robot_state())
    for _ in range(20):
        cmd = ctrl.act(env.robot_state(), env.command)
        with torch.no_grad():
            action = net(torch.as_tensor(obs)[None])[0].numpy().astype(np.float64)
        np.testing.assert_allclose(cmd.q_des, env.robot.q_home + env.robot.action_scale * np.clip(action, -1, 1),
                                   atol=1e-5)
        obs, *_ = env.step(action)


def test_missing_shipped_policy_is_a_clear_error():
    from locobench.envs import load_robot

    unknown = load_robot("quadruped").with_changes(name="no_policy_quadruped")
    with pytest.raises(FileNotFoundError, match="locobench train"):
        make_controller("ppo", unknown)


def test_policy_card_lists_how_it_was_made_and_every_result():
    from locobench.training.card import policy_card

    summary = {"robot": "quadruped", "framework": "rsl_rl", "env_steps": 1536, "iterations": 1, "seed": 0,
               "wall_s": 90.0, "machine": "x86_64, 2 cores", "task": "flat", "metrics": {"action_std": 0.4},
               "control_dt": 0.02}
    records = [{"scenario": "flat:vx=0.5", "success": True, "vel_rmse": 0.12, "fall_time_s": None},
               {"scenario": "push:dv=0.5,dir=90", "success": False, "vel_rmse": None, "fall_time_s": 3.4}]
    card = policy_card(summary, records, "locobench train --robot quadruped")
    assert "1,536" in card and "1.5 min on x86_64, 2 cores" in card and "`locobench train --robot quadruped`" in card
    assert "| `flat:vx=0.5` | yes | 0.120 | – |" in card and "| `push:dv=0.5,dir=90` | no | – | 3.40 |" in card


def test_a_card_lists_every_training_segment_and_sums_their_wall_time():
    from locobench.training.card import TrainingSegment, policy_card

    summary = {"robot": "biped", "framework": "rsl_rl", "env_steps": 3072, "iterations": 2, "seed": 0,
               "wall_s": None, "machine": "x86_64, 2 cores", "task": "flat", "metrics": {}, "control_dt": 0.02}
    segments = [TrainingSegment("locobench train --robot biped", 0, 1, 60.0, "abc123"),
                TrainingSegment("locobench train --robot biped --resume m_1.pt", 1, 2, 120.0, "def456", "sigma 0.1")]
    card = policy_card(summary, [], segments=segments)
    assert "3.0 min on x86_64, 2 cores" in card
    assert "| 1–2 | `locobench train --robot biped --resume m_1.pt` | `def456` | 2.0 | sigma 0.1 |" in card
    with pytest.raises(ValueError, match="exactly one"):
        policy_card(summary, [], command="x", segments=segments)


def test_ship_policy_installs_the_policy_and_writes_its_card(tmp_path, monkeypatch):
    from dataclasses import replace

    from locobench.training import recipe
    from locobench.training.card import TrainingSegment, ship_policy

    out = tmp_path / "run"
    assert main(["train", "--robot", "biped", "--steps", "384", "--num-envs", "16", "--out", str(out),
                 "--no-eval"]) == 0
    own = recipe.training_of
    quick = ("flat:vx=0,duration=0.2",)
    monkeypatch.setattr(recipe, "training_of", lambda spec: replace(own(spec), card_scenarios=quick))
    text = ship_policy(out / "policy.pt", [TrainingSegment("locobench train --robot biped", 0, 1, 6.0, "abc")],
                       out_dir=tmp_path / "policies", log_dir=out / "logs")
    assert (tmp_path / "policies" / "biped.pt").exists()
    assert (tmp_path / "policies" / "biped.md").read_text() == text
    assert "| `flat:vx=0,duration=0.2` | yes |" in text
    assert "'Loss/value'" in text and "'Model/mean_policy_std'" in text  # read back from the TensorBoard log


def test_rsl_rl_checkpoint_file_exports_like_the_live_actor(tmp_path):
    from locobench.training.config import PPOConfig, rsl_rl_train_config
    from locobench.training.export import from_rsl_rl_checkpoint
    from locobench.training.rsl_rl_env import LocomotionRslRlVecEnv
    from rsl_rl.runners import OnPolicyRunner

    torch.manual_seed(0)
    env = LocomotionRslRlVecEnv(EnvConfig(robot="quadruped", max_episode_s=0.2), num_envs=4, seed=0)
    cfg = rsl_rl_train_config(PPOConfig(steps_per_env=8, hidden=(32, 16), epochs=1, minibatches=2))
    runner = OnPolicyRunner(env, cfg, log_dir=None, device="cpu")
    runner.learn(2)
    runner.save(str(tmp_path / "model_1.pt"))
    obs = env.get_observations()
    runner.alg.actor.eval()
    with torch.no_grad():
        torch.testing.assert_close(from_rsl_rl_checkpoint(str(tmp_path / "model_1.pt"))(obs["policy"]),
                                   runner.alg.actor(obs), atol=1e-5, rtol=1e-5)


def test_controller_bench_times_ppo_only_where_a_policy_ships(tmp_path, monkeypatch):
    from locobench.controllers import ppo
    from locobench.eval.bench import controller_cases

    shipped = tmp_path / "biped.pt"
    shipped.write_bytes(b"")
    monkeypatch.setattr(ppo, "shipped_policy", lambda spec: shipped if spec.name == "biped" else tmp_path / "none.pt")
    cases = controller_cases(["quadruped", "biped"])
    assert ("biped", "ppo") in [(r, c) for r, c, _ in cases]
    assert ("quadruped", "ppo") not in [(r, c) for r, c, _ in cases]
    assert ("quadruped", "convex_mpc") in [(r, c) for r, c, _ in cases]


@pytest.mark.parametrize("robot,env_id", [("quadruped", "locobench/QuadrupedFlat-v0"),
                                          ("biped", "locobench/BipedFlat-v0")])
def test_a_shipped_policy_in_a_gym_make_env_sees_what_the_controller_sees(robot, env_id):
    """policy_env_kwargs gives a plain env the policy's observation: the env's observation is the
    controller's input at every step, and both runs move the robot identically."""
    import gymnasium as gym
    from locobench.controllers.ppo import PPOController, policy_env_kwargs, shipped_policy
    from locobench.envs import load_robot
    from locobench.envs.observations import actor_obs_from_state

    spec = load_robot(robot)
    network, meta = load_policy(shipped_policy(spec))
    env = gym.make(env_id, command={"vx": 0.3}, **policy_env_kwargs(meta)).unwrapped
    obs, _ = env.reset(seed=4)
    ctrl = PPOController(spec)
    motor = LocomotionEnv(robot=robot, action_mode="motor", control_dt=ctrl.control_dt, command={"vx": 0.3})
    motor.reset(seed=4)
    ctrl.reset(spec, motor.robot_state())
    for _ in range(100):
        state = motor.robot_state()
        np.testing.assert_allclose(actor_obs_from_state(ctrl.obs_config, spec.q_home, state, ctrl.last_action,
                                                        motor.command, ctrl.gait_clock), obs, atol=1e-5)
        motor.advance(ctrl.act(state, motor.command))
        obs, *_ = env.step(network.act(obs))
    np.testing.assert_allclose(motor.data.qpos, env.data.qpos, atol=1e-6)
    assert env.data.qpos[0] > 0.3  # it walked


def test_controller_bench_has_cases_for_every_robot_at_its_own_speed(monkeypatch):
    from locobench.controllers import ppo
    from locobench.eval.bench import controller_cases

    monkeypatch.setattr(ppo, "shipped_policy", lambda spec: Path("/nonexistent.pt"))
    cases = controller_cases(["go2", "biped"])
    assert [(r, c) for r, c, _ in cases] == [("go2", c) for c in ("convex_mpc", "lip_dcm", "nmpc", "ilqg")] + [
        ("biped", c) for c in ("convex_mpc", "lip_dcm", "nmpc", "ilqg")]
    assert {s for r, _, s in cases if r == "biped"} == {"flat:vx=0.3,duration=10"}
    assert {s for r, _, s in cases if r == "go2"} == {"flat:vx=0.5,duration=10"}
