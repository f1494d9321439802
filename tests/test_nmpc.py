"""nmpc: the RTI's fixed point, its constraints, SQP convergence, failures, and both robots walking."""

import numpy as np
import pytest
from locobench.controllers import make_controller
from locobench.controllers.centroidal import N_CENTROIDAL
from locobench.eval.runner import run_episode
from planning import assert_inside_the_foot_constraints, recorded_plans


def _requests(robot: str, scenario: str, **options):
    """A controller that walked `scenario`, with every PlanRequest and ForcePlan it made."""
    return recorded_plans("nmpc", robot, scenario, **options)


def _defect(planner, request, states, inputs) -> float:
    """The largest gap between a trajectory's next states and the nonlinear model's RK4 steps, one
    node at a time (planner.defect does all nodes in one call)."""
    feet = planner.node_feet(request)
    gaps = [np.abs(planner.model.step(states[k], inputs[k], feet[k], planner.config.mpc_dt) - states[k + 1]).max()
            for k in range(planner.horizon)]
    return float(max(gaps))


def test_rti_from_a_converged_solution_leaves_it_unchanged_and_sqp_closes_the_defect():
    ctrl, _, seen = _requests("quadruped", "flat:vx=0.5,duration=1", eps_abs=1e-9, eps_rel=1e-9)
    planner = ctrl.planner
    request = seen[-1][0]  # mid-trot, some feet in the air
    assert not request.contact.all()
    first = planner.rti_step(request, planner._linearisation_point(request))
    converged, steps, done = planner.iterate(request, max_steps=30, tol=1e-6)
    assert done and converged.qp.ok and 1 < steps < 30
    again = planner.rti_step(request, (converged.states[:-1], converged.inputs))
    assert again.qp.ok and again.step_norm < 1e-5  # the fixed point: nothing left to correct
    np.testing.assert_allclose(again.qp.inputs, converged.qp.inputs, atol=1e-3)
    # the SQP solution satisfies the nonlinear dynamics; one linearised step from a guess does not
    assert _defect(planner, request, converged.states, converged.inputs) < 1e-6
    assert planner.defect(request, first) == pytest.approx(_defect(planner, request, first.states, first.inputs))
    assert _defect(planner, request, first.states, first.inputs) > 100 * _defect(planner, request, converged.states,
                                                                                 converged.inputs)


@pytest.mark.parametrize("robot,scenario", [("quadruped", "push:dv=0.5,dir=90,t=1.0"),
                                            ("biped", "flat:vx=0.3,duration=3")])
def test_every_planned_force_is_inside_its_cone_and_feet_in_the_air_carry_nothing(robot, scenario):
    ctrl, record, seen = _requests(robot, scenario)
    cfg, spec = ctrl.planner.config, ctrl.spec
    weight = ctrl.srb.params.mass * 9.81
    tol = 1e-3 * weight
    for request, plan in seen:
        assert_inside_the_foot_constraints(request, plan.forces, spec, cfg.mu, cfg.fz_max * weight, tol)
    assert record["success"] and record["solver_failures"] == 0
    assert seen[-1][0].x0.shape == (13,) and ctrl.planner._solution[0].shape == (cfg.horizon + 1, N_CENTROIDAL)


def test_solver_failures_are_counted_and_answered_by_the_stack():
    ctrl = make_controller("nmpc", "quadruped", max_iter=1, gait="stand")  # OSQP cannot converge
    r = run_episode("quadruped", ctrl, "flat:vx=0,duration=1", seed=0)
    assert r["solver_failures"] == len(ctrl.stats.solve_ms) > 0
    np.testing.assert_allclose(ctrl._forces[:, 2], ctrl.srb.params.mass * 9.81 / 4)
    assert ctrl.planner._solution is None  # the next plan starts again from the reference
    assert r["success"]


def test_trots_at_half_a_metre_per_second():
    r = run_episode("quadruped", "nmpc", "flat:vx=0.5,duration=6", seed=0)
    assert r["success"] and r["vel_rmse"] < 0.10 and r["solver_failures"] == 0 and r["distance_m"] > 2.0


def test_options_are_checked():
    with pytest.raises(ValueError, match="nmpc: horizon must be a whole number in"):
        make_controller("nmpc", "quadruped", horizon=0)
    with pytest.raises(ValueError, match="friction_centring"):
        make_controller("nmpc", "quadruped", friction_centring=-1.0)
    assert make_controller("nmpc", "biped", friction_centring=1e-4).planner.config.friction_centring == 1e-4


def test_a_foot_landing_again_within_the_horizon_lands_a_stride_on():
    ctrl, _, seen = _requests("quadruped", "flat:vx=1.0,duration=1.5")  # quick steps: re-landings in the horizon
    planner = ctrl.planner
    stride_seen = False
    for request, _ in seen[-20:]:
        feet, table = planner.node_feet(request), request.contact
        stride = request.v_des * request.gait_period
        for i in range(4):
            down_before = bool(table[0, i])  # walk the schedule node by node, counting touch-downs
            landed_once = down_before
            offset = np.zeros(3)
            for k in range(planner.horizon):
                if table[k, i] and not down_before:  # a touch-down at node k
                    if landed_once:
                        offset = offset + stride  # a later landing: one stride on
                        stride_seen = True
                    landed_once = True
                down_before = bool(table[k, i])
                np.testing.assert_allclose(feet[k, i], request.feet[i] + offset, atol=1e-12)
    assert stride_seen  # the quick trot does re-land within the horizon


def test_the_two_stage_reference_follows_the_lip_plan_and_walks():
    ctrl, record, seen = _requests("quadruped", "flat:vx=0.5,duration=3", reference="lip")
    assert record["success"] and record["solver_failures"] == 0
    planner = ctrl.planner
    request = seen[-1][0]
    lip = planner.lip_reference(request)
    heuristic = request.x_ref
    assert np.abs(lip[:, [3, 4, 9, 10]] - heuristic[:, [3, 4, 9, 10]]).max() > 1e-3  # another reference
    np.testing.assert_array_equal(lip[:, [0, 1, 2, 5, 6, 7, 8, 11, 12]], heuristic[:, [0, 1, 2, 5, 6, 7, 8, 11, 12]])
    assert abs(lip[0, 3] - request.x0[3]) < 0.05 and abs(lip[0, 9] - request.v_des[0]) < 0.5
    with pytest.raises(ValueError, match="reference must be one of heuristic, lip"):
        make_controller("nmpc", "quadruped", reference="zmp")


def test_seed_bench_sqp_closes_the_defect_that_ltv_leaves():
    from locobench.eval.seeds import ltv_vs_sqp, seeds_markdown

    rows = ltv_vs_sqp("quadruped", nodes=20, node_dt=0.03, walk_s=2.0, repeats=1, tolerances=(1e-8,))
    r = rows[0]
    assert r["walked"] and r["sqp_converged"] and r["sqp_steps"] < 50
    assert r["sqp_defect"] < 1e-6 < r["ltv_defect"]  # LTVOpt "may be dynamically infeasible"
    assert "20 x 30 ms" in seeds_markdown(rows)


def test_the_mobility_term_is_zero_at_home_and_pulls_the_body_over_its_feet():
    from locobench.controllers.nmpc import mobility_residual
    from locobench.controllers.srb import rot_zyx, rpy_from_rot
    from locobench.envs import load_robot

    spec = load_robot("quadruped")
    fn = mobility_residual(spec)
    com = np.array([0.3, -0.2, spec.nominal_height + spec.com_offset_home[2]])
    base = com - spec.com_offset_home
    x = np.r_[0, 0, 0, com, np.zeros(6)]
    feet = spec.foot_pos_home + base  # the feet where home puts them
    r, _ = fn(x, feet.ravel())
    assert np.abs(r.full()).max() < 1e-12
    rot = rot_zyx(np.array([0.0, 0.0, 0.7]))
    x_yawed = np.r_[rpy_from_rot(rot), com, np.zeros(6)]
    feet_yawed = (spec.foot_pos_home - spec.com_offset_home) @ rot.T + com
    assert np.abs(fn(x_yawed, feet_yawed.ravel())[0].full()).max() < 1e-12  # body frame: yaw does not count
    ctrl, record, seen = _requests("quadruped", "flat:vx=0.3,duration=3", mobility=10.0)
    assert record["success"] and ctrl.planner._qp._block is not None
    # Gauss-Newton about x_lin: H x_lin + g is the gradient of w sum |r|^2 over the feet down there
    planner, request = ctrl.planner, seen[-1][0]
    xs, _ = planner._linearisation_point(request)
    x_lin = np.vstack([xs[1:], xs[-1:]]) + np.random.default_rng(0).normal(scale=0.02, size=(planner.horizon, 12))
    feet = planner.node_feet(request).reshape(planner.horizon, -1).T
    contact = request.contact
    hess, g = planner._mobility_cost(x_lin, feet, contact)
    feet_k = np.hstack([feet[:, 1:], feet[:, -1:]])
    down_k = np.vstack([contact[1:], contact[-1:]])
    for k in (0, planner.horizon - 1):
        def cost(x, k=k):
            r = fn(x, feet_k[:, k])[0].full().ravel()
            return 10.0 * float(np.sum(np.repeat(down_k[k], 3) * r**2))
        grad = np.array([(cost(x_lin[k] + e) - cost(x_lin[k] - e)) / 2e-6 for e in np.eye(12) * 1e-6])
        np.testing.assert_allclose(hess[k] @ x_lin[k, :6] + g[k, :6], grad[:6], rtol=1e-5, atol=1e-6)
        assert np.abs(grad[6:]).max() < 1e-6 and np.all(np.linalg.eigvalsh(hess[k]) > -1e-9)  # convex
