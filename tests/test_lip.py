"""The pendulum-model controllers: LIP/DCM closed forms, step adjustment, the ZMP plan, the wrench
QP, and both robots walking with `lip_dcm`."""

import math

import numpy as np
import pytest
from locobench.controllers.lip import (
    StepAdjustment,
    StepAdjustmentConfig,
    ZmpPlanner,
    ZmpPlannerConfig,
    dcm,
    dcm_after,
    lip_after,
    lip_omega,
    nominal_dcm_offset,
)
from locobench.controllers.mpc_qp import ForceQPConfig
from locobench.controllers.registry import make_controller
from locobench.controllers.wrench_qp import WrenchQP
from locobench.eval.runner import run_episode
from scipy.integrate import solve_ivp

OMEGA = lip_omega(0.84)


def test_dcm_closed_form_matches_integrating_the_lip():
    c0, v0, p = np.array([0.02, -0.05]), np.array([0.3, 0.1]), np.array([0.0, 0.1])
    sol = solve_ivp(lambda t, x: np.concatenate([x[2:], OMEGA**2 * (x[:2] - p)]), (0.0, 0.4),
                    np.concatenate([c0, v0]), rtol=1e-11, atol=1e-12, dense_output=True)
    for t in (0.1, 0.25, 0.4):
        c, v = sol.sol(t)[:2], sol.sol(t)[2:]
        np.testing.assert_allclose(dcm_after(t, dcm(c0, v0, OMEGA), p, OMEGA), dcm(c, v, OMEGA), atol=1e-8)
        cc, vv = lip_after(t, c0, v0, p, OMEGA)
        np.testing.assert_allclose(cc, c, atol=1e-8)
        np.testing.assert_allclose(vv, v, atol=1e-8)


def test_nominal_offset_gives_a_periodic_gait():
    """Starting a step at the previous offset, the DCM ends it at the nominal offset from the next foot."""
    t, step, width = 0.3, np.array([0.09, 0.0]), 0.15
    tau = math.exp(OMEGA * t)
    for side in (1.0, -1.0):
        u0 = np.zeros(2)
        u1 = u0 + np.array([step[0], side * width])
        start = u0 + nominal_dcm_offset(step, width, tau, -side)
        np.testing.assert_allclose(dcm_after(t, start, u0, OMEGA), u1 + nominal_dcm_offset(step, width, tau, side),
                                   atol=1e-12)


@pytest.mark.parametrize("xi", [(0.05, -0.02), (0.12, 0.15), (-0.08, -0.1), (0.3, 0.25)])
def test_step_adjustment_meets_its_dcm_equality_and_moves_with_the_push(xi):
    cfg = StepAdjustmentConfig()
    adjust = StepAdjustment(cfg, OMEGA)
    u0, elapsed, t_nom, side = np.array([0.0, -0.075]), 0.1, 0.3, 1.0
    u_nom = u0 + np.array([0.09, 0.15])
    b_nom = nominal_dcm_offset(np.array([0.09, 0.0]), 0.15, math.exp(OMEGA * t_nom), side)
    plan = adjust.solve(np.array(xi), u0, elapsed, u_nom, t_nom, b_nom, yaw=0.0, side=side)
    assert plan.ok
    tau = math.exp(OMEGA * plan.step_time)
    # u + b - (xi - u0) e^{-w t} tau = u0: the plan's DCM at touch-down is the new foot plus its offset
    lhs = plan.footstep + plan.offset - (np.array(xi) - u0) * math.exp(-OMEGA * elapsed) * tau
    np.testing.assert_allclose(lhs, u0, atol=1e-5)
    assert cfg.step_time_min - 1e-6 <= plan.step_time <= cfg.step_time_max + 1e-6
    lateral = plan.footstep[1] - u0[1]
    assert cfg.width_min - 1e-5 <= lateral <= cfg.width_max + 1e-5


def test_a_sideways_push_moves_the_planned_footstep_sideways():
    adjust = StepAdjustment(StepAdjustmentConfig(), OMEGA)
    u0, u_nom = np.array([0.0, -0.075]), np.array([0.09, 0.075])
    b_nom = nominal_dcm_offset(np.array([0.09, 0.0]), 0.15, math.exp(OMEGA * 0.3), 1.0)
    calm = adjust.solve(np.array([0.03, -0.04]), u0, 0.1, u_nom, 0.3, b_nom, 0.0, 1.0)
    pushed = adjust.solve(np.array([0.03, 0.04]), u0, 0.1, u_nom, 0.3, b_nom, 0.0, 1.0)  # DCM 8 cm further left
    assert pushed.footstep[1] > calm.footstep[1] + 0.05


@pytest.mark.parametrize("gait", ["trot", "walk"])
def test_planned_zmp_stays_inside_the_support_polygon(gait):
    from locobench.controllers.gait import GaitScheduler, make_gait

    cfg = ZmpPlannerConfig()
    planner = ZmpPlanner(cfg, 4, lip_omega(0.27))
    scheduler = GaitScheduler(make_gait(gait, "quadruped"))
    feet = np.array([[0.2, 0.12], [0.2, -0.12], [-0.2, 0.12], [-0.2, -0.12]])
    rng = np.random.default_rng(0)
    for _ in range(10):
        t = rng.uniform(0, 1)
        table = scheduler.contact_table(t, cfg.dt, cfg.horizon)
        positions = np.broadcast_to(feet + rng.normal(0, 0.02, feet.shape), (cfg.horizon, 4, 2)).copy()
        zmp, _, ok = planner.solve(rng.normal(0, 0.03, 2), rng.normal([0.4, 0.0], 0.2), np.array([0.5, 0.0]),
                                   positions, table)
        assert ok
        for k in range(cfg.horizon):
            stance = positions[k][table[k]]
            assert _inside_hull(zmp[k], stance, tol=1e-3), (k, zmp[k], stance)


def _inside_hull(p: np.ndarray, points: np.ndarray, tol: float) -> bool:
    """p in the convex hull of 1-4 points (2-D), within tol: a least-squares convex combination."""
    from scipy.optimize import nnls

    a = np.vstack([points.T, 1e3 * np.ones(len(points))])
    weights, _ = nnls(a, np.concatenate([p, [1e3]]))
    return bool(np.linalg.norm(points.T @ weights - p) < tol and abs(weights.sum() - 1) < 1e-3)


def test_wrench_qp_reproduces_a_feasible_wrench_and_keeps_the_cop_in_the_soles():
    cfg = ForceQPConfig(horizon=1, n_feet=2, per_foot=6, mu=0.6, fz_max=700.0, sole_half_length=0.11,
                        sole_half_width=0.05, weight=350.0, input_scale=10.0, r_weight=1e-6, eps_abs=1e-6,
                        eps_rel=1e-6)
    qp = WrenchQP(cfg, np.ones(6))
    com, feet = np.array([0.0, 0.0, 0.84]), np.array([[0.03, 0.075, 0.0], [0.03, -0.075, 0.0]])
    wrench = np.array([20.0, -10.0, 360.0, 3.0, 5.0, 0.5])
    result = qp.solve(com, feet, np.array([True, True]), np.zeros(2), wrench)
    assert result.ok
    np.testing.assert_allclose(qp.wrench_matrix(com, feet) @ result.inputs.ravel(), wrench, atol=0.5)
    single = qp.solve(com, feet, np.array([True, False]), np.zeros(2), wrench)
    assert np.all(single.inputs[1] == 0)
    f, m = single.inputs[0, :3], single.inputs[0, 3:]
    assert abs(m[0]) <= 0.05 * f[2] + 1e-3 and abs(m[1]) <= 0.11 * f[2] + 1e-3  # CoP inside the sole
    assert np.hypot(f[0], f[1]) <= 0.6 * math.sqrt(2) * f[2]


@pytest.mark.parametrize("robot, scenario", [("biped", "flat:vx=0.3,duration=6"),
                                             ("quadruped", "flat:vx=0.5,duration=6")])
def test_lip_dcm_walks_both_robots(robot, scenario):
    record = run_episode(robot, "lip_dcm", scenario, seed=0)
    assert record["success"] and not record["fell"], record
    assert record["distance_m"] > 0.5 * (0.3 if robot == "biped" else 0.5) * 6
    assert record["solver_failures"] == 0


def test_biped_swing_sole_clears_the_ground_by_the_planned_height():
    """Every swing of the biped walking at 0.3 m/s lifts its sole to at least 75 % of swing_height.
    The Cartesian J^T swing of the nearly straight G1-shaped leg reached 12-14 mm of 60 mm and
    scuffed; the whole-body QP gives the sole the acceleration its trajectory asks for."""
    from locobench.envs.locomotion_env import LocomotionEnv
    from locobench.eval.scenarios import parse_scenario

    ctrl = make_controller("lip_dcm", "biped")
    spec = ctrl.spec
    scen = parse_scenario("flat:vx=0.3,duration=4", spec)
    env = LocomotionEnv(robot=spec, action_mode="motor", control_dt=ctrl.control_dt, **scen.env_kwargs)
    env.reset(seed=0)
    state = env.robot_state()
    ctrl.reset(spec, state)
    apex: dict[tuple[int, float], float] = {}  # (swing leg, step start) -> highest sole point
    fell = False
    while state.time < 4.0 and not fell:
        fell, _ = env.advance(ctrl.act(state, env.command))
        state = env.robot_state()
        if not ctrl.starting and state.time - ctrl.step_start > ctrl.config.double_support:
            key = (ctrl.swing_leg, round(ctrl.step_start, 3))
            apex[key] = max(apex.get(key, -1.0), float(state.foot_pos[ctrl.swing_leg, 2]))
    assert not fell
    heights = list(apex.values())[:-1]  # the last swing may be cut by the episode's end
    assert len(heights) >= 8, heights
    assert min(heights) >= 0.75 * ctrl.config.swing_height, heights


def test_step_adjustment_is_what_saves_a_sideways_push():
    """The same 0.3 m/s push to the left while stepping in place: with adjustment the next left
    footstep moves left of its nominal place and the robot stays up; without it (nominal footsteps,
    ankle strategy only) the robot falls (on the G1's 0.17 x 0.06 m sole, before the push even comes)."""
    from locobench.envs.locomotion_env import LocomotionEnv
    from locobench.eval.scenarios import parse_scenario

    outcome = {}
    for adjust in (True, False):
        ctrl = make_controller("lip_dcm", "biped", step_adjustment=adjust)
        spec = ctrl.spec
        scen = parse_scenario("push:dv=0.3,dir=90,vx=0", spec)  # at t = 3 s, 0.1 s long
        env = LocomotionEnv(robot=spec, action_mode="motor", control_dt=ctrl.control_dt, **scen.env_kwargs)
        env.reset(seed=0)
        state = env.robot_state()
        ctrl.reset(spec, state)
        offsets, fell = [], False
        while state.time < 7.0 and not fell:
            fell, _ = env.advance(ctrl.act(state, env.command))
            state = env.robot_state()
            if 3.0 < state.time < 3.6 and ctrl.swing_leg == 0 and not ctrl.starting:
                u_nom, _, _ = ctrl._nominal(env.command, state.foot_pos[ctrl.support, :2])
                offsets.append(ctrl.footstep[1] - u_nom[1])
        outcome[adjust] = (max(offsets, default=0.0), fell)
    assert outcome[True][0] > 0.03 and not outcome[True][1]  # stepped toward the push (+y) and stayed up
    assert abs(outcome[False][0]) < 0.005 and outcome[False][1]  # nominal footsteps: fell


def test_swing_torques_are_scaled_as_a_whole_into_the_limits():
    from locobench.controllers.leg_control import scale_into_limits

    limits = np.array([10.0, 20.0, 5.0])
    tau = np.array([15.0, -10.0, 2.0])  # joint 0 is 1.5x over
    scaled = scale_into_limits(tau, -limits, limits)
    np.testing.assert_allclose(scaled, tau / 1.5)
    assert np.all(np.abs(scaled) <= limits + 1e-12)
    np.testing.assert_array_equal(scale_into_limits(np.array([1.0, 2.0, 3.0]), -limits, limits), [1.0, 2.0, 3.0])
    # at speed the envelope is asymmetric: joint 1 may give only -4 N m (-10 asked: 2.5x over)
    np.testing.assert_allclose(scale_into_limits(tau, np.array([-10.0, -4.0, -5.0]), limits), tau / 2.5)
    # a joint that can only brake (bound of the other sign) is left to the motor's clip
    np.testing.assert_allclose(scale_into_limits(tau, np.array([-10.0, 3.0, -5.0]), limits), tau / 1.5)
