"""Bad input gets a clear error naming the bad value."""

import numpy as np
import pytest
from locobench.controllers import make_controller
from locobench.envs import LocomotionEnv, TerrainConfig, load_robot
from locobench.eval.cli import main
from locobench.eval.scenarios import parse_scenario


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({"robot": "hexapod"}, "hexapod"),
        ({"task": "swim"}, "swim"),
        ({"terrain": {"type": "lava"}}, "lava"),
        ({"action_mode": "velocity"}, "velocity"),
        ({"control_dt": 0.003}, "0.003"),
        ({"warp_speed": 9}, "warp_speed"),
        ({"friction": -1.0}, "friction"),
        ({"friction": [1.2, 0.5]}, "friction"),
        ({"push": {"pushes": [{"dv": 0.5, "start_s": 1.0}, {"dv": 0.5, "start_s": 1.05}]}}, "overlap"),
        ({"terrain": {"type": "gaps", "level": 1.5}}, "level"),
        ({"max_episode_s": 0.0}, "max_episode_s"),
        ({"motor_strength": -1.0}, "motor_strength"),
        ({"added_mass": [2.0, 1.0]}, "added_mass"),
        ({"added_mass": -100.0}, r"added_mass -100.0 kg would leave the robot's torso 'trunk' \(5.20 kg\)"),
        ({"added_mass": [-5.3, 1.0]}, "must stay above -5.20 kg"),
        ({"added_mass": float("nan")}, "added_mass"),
        ({"motor_strength": float("inf")}, "motor_strength"),
    ],
)
def test_bad_env_options_are_named(kwargs, needle):
    with pytest.raises((ValueError, TypeError), match=needle):
        LocomotionEnv(**kwargs)


def test_bad_terrain_level_is_named():
    with pytest.raises(ValueError, match="level 9"):
        TerrainConfig(type="slope", level=9)


@pytest.mark.parametrize(
    "scenario,needle",
    [("dance", "dance"), ("flat:speed=1", "speed"), ("push:dir=90", "dv"), ("terrain:type=lava,level=1", "lava"),
     ("terrain:type=slope", "deg"), ("flat:vx=nan", "vx"), ("flat:vx", "vx"), ("push:dv=abc", "dv"),
     ("flat:vx=fast", "vx"), ("terrain:type=slope,deg=x", "deg")],
)
def test_bad_scenarios_are_named(scenario, needle):
    with pytest.raises(ValueError, match=needle):
        parse_scenario(scenario, load_robot("quadruped"))


@pytest.mark.parametrize("mode", ["position", "motor"])
def test_nan_and_wrong_shape_actions(mode):
    env = LocomotionEnv(robot="quadruped", action_mode=mode, control_dt=0.02)
    env.reset(seed=0)
    n = env.action_space.shape[0]
    bad = np.zeros(n)
    bad[3] = np.nan
    with pytest.raises(ValueError, match=r"nan.*index \(0, 3\)"):
        env.step(bad)
    with pytest.raises(ValueError, match=rf"shape \(1, {n + 1}\)"):
        env.step(np.zeros(n + 1))


def test_negative_gain_is_named():
    env = LocomotionEnv(robot="biped", action_mode="motor", control_dt=0.002)
    env.reset(seed=0)
    a = np.zeros(60)
    a[3 * 12 + 4] = -1.0  # kd of joint 4
    with pytest.raises(ValueError, match="kd.*L_ankle_pitch"):
        env.step(a)


def test_unknown_controller_is_named():
    with pytest.raises(ValueError, match="flying"):
        make_controller("flying", "quadruped")
    with pytest.raises(ValueError, match="kp_scal"):
        make_controller("stand:kp_scal=2", "quadruped")


def test_cli_reports_bad_values(tmp_path, capsys):
    assert main(["eval", "--robot", "hexapod", "--controller", "stand", "--scenario", "flat", "--out",
                 str(tmp_path)]) == 2
    assert "hexapod" in capsys.readouterr().err
    assert main(["eval", "--robot", "biped", "--controller", "stand", "--scenario", "flat:vz=1", "--out",
                 str(tmp_path)]) == 2
    assert "vz" in capsys.readouterr().err


def test_gym_make_kwargs_may_be_plain_dicts_and_lists():
    env = LocomotionEnv(robot="quadruped", push={"pushes": [{"dv": 0.5, "start_s": 1.0}]}, friction=[0.5, 1.0],
                        terrain={"type": "gaps", "level": 1.0})
    env.reset(seed=0)
    assert env.config.push.pushes[0].dv == 0.5 and env.config.friction == (0.5, 1.0)
    assert env.config.terrain.level == 1


def test_cli_rejects_bad_controller_options_before_running(tmp_path, capsys):
    assert main(["eval", "--robot", "quadruped", "--controller", "stand:kp_scal=2", "--scenario", "flat",
                 "--out", str(tmp_path)]) == 2
    assert "kp_scal" in capsys.readouterr().err
    assert not (tmp_path / "results.jsonl").exists()


def test_a_policy_recorded_for_another_robot_is_refused_unless_asked_for(tmp_path):
    from locobench.controllers.ppo import PolicyNetwork, save_policy, shipped_policy

    with pytest.raises(ValueError, match="trained on robot 'quadruped', not 'biped'; pass ppo:other_robot=true"):
        make_controller("ppo", "biped", policy=str(shipped_policy(load_robot("quadruped"))))
    net = PolicyNetwork(45, 12, [8], "elu")
    save_policy(tmp_path / "q.pt", net, {"robot": "quadruped", "control_dt": 0.02, "action_scale": 0.5})
    controller = make_controller("ppo:other_robot=true", "biped", policy=str(tmp_path / "q.pt"))
    assert controller.spec.name == "biped"
