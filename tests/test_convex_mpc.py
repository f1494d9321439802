"""convex_mpc end to end: walks, uses no robot constants, counts and survives solver failures."""

import re

import numpy as np
import pytest
from locobench.controllers import make_controller
from locobench.envs import load_robot
from locobench.eval.runner import run_episode


def test_trots_at_half_a_metre_per_second():
    r = run_episode("quadruped", "convex_mpc", "flat:vx=0.5,duration=6", seed=0)
    assert r["success"] and r["vel_rmse"] < 0.12 and r["solver_failures"] == 0
    assert r["distance_m"] > 2.0


def test_heavier_copy_of_the_quadruped_still_trots(tmp_path):
    """No robot constant in controller code: 20 % more mass in every body, spec and model alike."""
    spec = load_robot("quadruped")
    xml = re.sub(r'mass="([0-9.]+)"', lambda m: f'mass="{1.2 * float(m.group(1)):.6g}"', open(spec.mjcf).read())
    path = tmp_path / "heavy_quadruped.xml"
    path.write_text(xml)
    heavy = spec.with_changes(name="heavy_quadruped", mjcf=str(path))
    assert heavy.total_mass == pytest.approx(1.2 * spec.total_mass)
    scaled = make_controller("convex_mpc", heavy)  # a robot of its own: the Go1's tuning scaled to its legs
    assert scaled.profile.swing.kp[0] == pytest.approx(1.2 * 700.0, rel=1e-3)  # 20 % heavier legs
    ctrl = make_controller("convex_mpc", heavy, profile="quadruped")  # the Go1's own, on purpose
    assert ctrl.srb.params.mass == pytest.approx(1.2 * spec.total_mass)
    r = run_episode(heavy, ctrl, "flat:vx=0.5,duration=6", seed=0)
    assert r["success"] and r["vel_rmse"] < 0.15 and r["distance_m"] > 2.0


def test_solver_failures_are_counted_and_answered_with_the_static_plan():
    ctrl = make_controller("convex_mpc", "quadruped", max_iter=1, gait="stand")  # OSQP cannot converge
    r = run_episode("quadruped", ctrl, "flat:vx=0,duration=1", seed=0)
    assert r["solver_failures"] == len(ctrl.stats.solve_ms) > 0
    weight = ctrl.srb.params.mass * 9.81
    np.testing.assert_allclose(ctrl._forces[:, 2], weight / 4)  # shared over the four stance feet
    assert r["success"]  # standing on the fallback plan


def test_unknown_option_is_named():
    with pytest.raises(ValueError, match="horizn"):
        make_controller("convex_mpc", "quadruped", horizn=5)


def test_trot_steps_quicker_above_half_a_metre_per_second():
    slow, fast = make_controller("convex_mpc", "quadruped"), make_controller("convex_mpc", "quadruped")
    run_episode("quadruped", slow, "flat:vx=0.4,duration=2", seed=0)
    run_episode("quadruped", fast, "flat:vx=1.0,duration=2", seed=0)
    assert slow.scheduler.gait.period == pytest.approx(0.5)
    assert fast.scheduler.gait.period == pytest.approx(0.5 - 0.3 * 0.5)
    # integral action on velocity at every speed, clamped to a quarter of a slow command
    assert 0 < np.abs(slow._v_integral).max() <= 0.25 * 0.4 + 1e-12 and np.abs(fast._v_integral).max() > 0


def test_switching_gaits_while_walking():
    from locobench.envs import CommandConfig, LocomotionEnv

    spec = load_robot("quadruped")
    ctrl = make_controller("convex_mpc", spec)
    env = LocomotionEnv(robot=spec, action_mode="motor", control_dt=ctrl.control_dt,
                        command=CommandConfig(vx=0.4, ramp_s=0.5), max_episode_s=6.0)
    env.reset(seed=0)
    ctrl.reset(spec, env.robot_state())
    names = []
    while env.time < 6.0 - 1e-9:
        if abs(env.time - 2.0) < 1e-9:
            ctrl.set_gait("walk")
        if abs(env.time - 4.0) < 1e-9:
            ctrl.set_gait("trot")
        terminated, _ = env.advance(ctrl.act(env.robot_state(), env.command))
        assert not terminated, f"fell at {env.time:.2f} s"
        names.append(ctrl.scheduler.gait.name)
    assert {"trot", "walk"} <= set(names) and names[-1] == "trot"
    assert env.robot_state().base_pos[0] > 1.0
