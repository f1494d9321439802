"""ilqg on the stepping stack: its box coordinates, its constraints, its gains, failures, both robots."""

import casadi as ca
import numpy as np
import pytest
from locobench.controllers import make_controller
from locobench.controllers.ilqg import BoxInputs
from locobench.controllers.stepping import PlanFailed
from locobench.eval.runner import run_episode
from planning import assert_inside_the_foot_constraints, recorded_plans


def _plans(robot: str, scenario: str, **options):
    return recorded_plans("ilqg", robot, scenario, **options)


@pytest.mark.parametrize("per_foot", [3, 6])
def test_box_coordinates_map_forces_both_ways(per_foot):
    box = BoxInputs(n_feet=2, per_foot=per_foot, weight=120.0)
    v, yaw = ca.SX.sym("v", box.n_input), ca.SX.sym("yaw", 2)
    forces = ca.Function("g", [v, yaw], [box.forces(v, yaw)])
    rng = np.random.default_rng(0)
    feet_yaw = rng.uniform(-np.pi, np.pi, 2)
    u = rng.normal(size=(1, box.n_input))
    u.reshape(2, per_foot)[:, 2] = [60.0, 0.0]  # one foot on the ground, one carrying nothing
    u.reshape(2, per_foot)[1] = 0.0
    back = box.of_forces(u, feet_yaw)
    np.testing.assert_allclose(forces(back[0], feet_yaw).full().ravel(), u[0], atol=1e-12)
    assert np.all(back.reshape(2, per_foot)[1] == 0.0)


@pytest.mark.parametrize("robot,scenario", [("quadruped", "push:dv=0.5,dir=90,t=1.0"),
                                            ("biped", "flat:vx=0.3,duration=2.5")])
def test_every_planned_force_is_inside_its_cone_and_the_plan_carries_gains(robot, scenario):
    ctrl, record, seen = _plans(robot, scenario)
    cfg, spec = ctrl.planner.config, ctrl.spec
    weight = ctrl.srb.params.mass * 9.81
    tol = 1e-9 * weight
    for request, plan in seen:
        f = plan.forces
        down = request.contact[0] & request.landed
        assert_inside_the_foot_constraints(request, f, spec, cfg.mu, cfg.fz_max * weight, tol, cfg.torsion_mu)
        assert np.all(f[:, 2] >= 0.0)  # a bound of the box coordinates: exact
        assert plan.gains.shape == (f.size, 13) and np.all(plan.gains[:, 12] == 0.0)
        assert np.all(plan.gains.reshape(*f.shape, 13)[~down] == 0.0)  # no feedback through a foot in the air
        assert plan.x_pred.shape == (13,) and plan.x_pred[12] == -9.81
    # it walks (a 2.5 s episode is too short to count 90 % of the distance after the ramp: not scored here)
    assert not record["fell"] and record["progress"] > 0.8 and record["solver_failures"] == 0
    costs = ctrl.planner.last.costs
    assert np.all(np.diff(costs) <= 0.0)  # the last plan's accepted iterations


def test_without_feedback_the_stack_holds_the_plan():
    ctrl, record, seen = _plans("quadruped", "flat:vx=0.5,duration=3", feedback=False)
    assert record["success"] and all(plan.gains is None for _, plan in seen)


def test_a_diverged_plan_is_a_plan_failure_and_the_next_starts_from_the_heuristic():
    ctrl, _, seen = _plans("quadruped", "flat:vx=0.3,duration=0.5")
    request = seen[-1][0]
    request.x0 = request.x0.copy()
    request.x0[9] = np.nan  # a state the model cannot roll out from
    with pytest.raises(PlanFailed, match="ilqg"):
        ctrl.planner.plan(request)
    assert ctrl.planner._solution is None


def test_the_stack_counts_failures_and_falls_back():
    ctrl = make_controller("ilqg", "quadruped")
    def failing(request):
        raise PlanFailed("ilqg: test")
    ctrl.planner.plan = failing
    record = run_episode("quadruped", ctrl, "flat:vx=0,duration=0.5", seed=0)
    assert record["solver_failures"] > 0 and record["error"] is None


def test_trots_at_one_metre_per_second_and_the_biped_walks():
    r = run_episode("quadruped", "ilqg", "flat:vx=1.0,duration=5", seed=1)
    assert r["success"] and r["vel_rmse"] < 0.10 and r["solver_failures"] == 0
    r = run_episode("biped", "ilqg", "flat:vx=0.3,duration=5", seed=1)
    assert r["success"] and r["vel_rmse"] < 0.12 and r["solver_failures"] == 0


def test_options_are_checked():
    with pytest.raises(ValueError, match="ilqg: max_iterations must be a whole number in"):
        make_controller("ilqg", "quadruped", max_iterations=0)
    with pytest.raises(ValueError, match="friction_centring"):
        make_controller("ilqg", "quadruped", friction_centring=0.0)  # it keeps Q_uu positive definite
    with pytest.raises(ValueError, match="unknown option"):
        make_controller("ilqg", "quadruped", eps_abs=1e-4)  # an OSQP setting: ilqg has no QP


def test_ilqg_to_convergence_reaches_ipopts_optimum_on_the_same_problem():
    """The seed's comparison in miniature: iLQG from the heuristic and IPOPT on the same
    transcription (controllers/centroidal_nlp.py) find the same plan of a bounding request."""
    from locobench.eval.seeds import RTI_ROW, ilqg_vs_sqp

    out = ilqg_vs_sqp("quadruped", speed=1.0, horizon=10, walk_s=1.0, repeats=1, max_iterations=50)
    ilqg_row, ipopt_row, rti_row = out["rows"]["iLQG"], out["rows"]["SQP (IPOPT)"], out["rows"][RTI_ROW]
    assert ilqg_row["converged"] and ipopt_row["converged"]
    assert abs(ilqg_row["cost_gap"]) < 1e-5 and ilqg_row["force_gap"] < 0.05  # N, on a 125 N robot
    assert ilqg_row["costs"][-1] < 0.8 * ilqg_row["costs"][0]  # it had something to do from the heuristic
    assert rti_row["cost_gap"] > -1e-6  # one QP step does not beat the optimum


def test_the_ipopt_solver_walks_in_the_loop():
    r = run_episode("quadruped", "ilqg:solver=ipopt", "flat:vx=0.5,duration=2", seed=0)
    assert r["success"] and r["solver_failures"] == 0


def test_the_box_is_the_region_of_the_qps_constraint_rows_at_any_sole_yaw():
    """Every v inside BoxInputs' bounds maps to forces that satisfy convex MPC's and NMPC's rows
    (foot_constraint_rows), soles turned to any yaw; a v past a bound breaks a row."""
    from locobench.controllers.mpc_qp import ForceQPConfig, foot_constraint_rows

    mu, fz_max, half_length, half_width, torsion = 0.6, 2.0, 0.1, 0.04, 0.02
    box = BoxInputs(n_feet=2, per_foot=6, weight=300.0)
    cfg = ForceQPConfig(horizon=1, n_feet=2, per_foot=6, mu=mu, fz_max=fz_max * 300.0, sole_half_length=half_length,
                        sole_half_width=half_width, torsion_mu=torsion)
    rows, cols, const, cos_c, sin_c, foot, _, upper_rows = foot_constraint_rows(cfg, 1)
    lower, upper = box.bounds(np.ones((1, 2), bool), mu, fz_max, (half_length, half_width), torsion)
    v, yaw = ca.SX.sym("v", box.n_input), ca.SX.sym("yaw", 2)
    forces = ca.Function("g", [v, yaw], [box.forces(v, yaw)])
    rng = np.random.default_rng(2)

    def worst_row(u, feet_yaw):
        c, s = np.cos(feet_yaw)[foot], np.sin(feet_yaw)[foot]
        values = np.zeros(len(upper_rows))
        np.add.at(values, rows, (const + cos_c * c + sin_c * s) * u[cols])
        return float(np.max(values - upper_rows))

    for _ in range(200):
        feet_yaw = rng.uniform(-np.pi, np.pi, 2)
        vs = rng.uniform(lower[0], upper[0])
        assert worst_row(forces(vs, feet_yaw).full().ravel(), feet_yaw) <= 1e-9
        past = vs.copy()
        j = int(rng.choice([0, 1, 3, 4, 5]))  # a ratio past its bound (foot 0), with some normal force
        past[2] = max(past[2], 0.5)
        past[j] = 1.2 * upper[0, j]
        assert worst_row(forces(past, feet_yaw).full().ravel(), feet_yaw) > 0.0


def test_with_footholds_the_model_stands_a_landing_foot_at_its_foothold_plus_delta_until_it_lands_again():
    from locobench.controllers.ilqg import _functions
    from locobench.controllers.srb import RigidBodyParams
    from locobench.envs.robots import load_robot

    spec = load_robot("quadruped")
    params = RigidBodyParams.from_spec(spec)
    f = _functions(params.mass, tuple(params.inertia.ravel()), 4, False, False, True)
    assert (f.n_state, f.n_control) == (12 + 8, 12 + 8)
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(scale=0.1, size=12), rng.normal(scale=0.05, size=8)])
    x[5] = 0.3
    v = np.tile([0.1, -0.05, 0.25], 4)
    delta = rng.normal(scale=0.05, size=8)
    feet = np.array([[0.2, 0.15, 0.0], [0.2, -0.15, 0.0], [-0.2, 0.15, 0.0], [-0.2, -0.15, 0.0]])
    land = np.array([1.0, 0.0, 0.0, 1.0])  # feet 0 and 3 land at this node, 1 and 2 stand where they landed before
    u = f.inputs(np.concatenate([v, delta]), np.zeros(4))[0].full().ravel()
    out = f.step(x, np.concatenate([v, delta]), u, feet.ravel(), land, 0.03).full().ravel()
    offsets = np.where(land[:, None] > 0, delta.reshape(4, 2), x[12:].reshape(4, 2))
    moved = feet + np.hstack([offsets, np.zeros((4, 1))])
    expected = f.model.step(x[:12], u, moved, 0.03)
    np.testing.assert_allclose(out[:12], expected, atol=1e-12)
    np.testing.assert_allclose(out[12:], offsets.ravel(), atol=1e-15)  # kept until the next landing
    assert not np.allclose(expected, f.model.step(x[:12], u, feet, 0.03))  # the offsets do move the moments


def test_footholds_are_planned_inside_their_box_at_landings_only_and_the_robot_walks():
    ctrl, record, seen = _plans("quadruped", "flat:vx=0.8,duration=3", footholds=True)
    cfg = ctrl.planner.config
    # it walks (a 2.5 s episode is too short to count 90 % of the distance after the ramp: not scored here)
    assert not record["fell"] and record["progress"] > 0.8 and record["solver_failures"] == 0
    moved = 0
    for request, plan in seen:
        offsets = plan.foothold_offsets
        assert offsets.shape == (4, 2) and np.all(np.abs(offsets) <= cfg.foothold_box + 1e-12)
        assert np.all(offsets[request.contact[0]] == 0.0)  # only the feet in swing now are moved
        moved += int(np.any(offsets != 0.0))
    assert moved > 0.5 * len(seen)
    last = ctrl.planner.last.us[:, ctrl.planner.box.n_input:].reshape(ctrl.planner.horizon, 4, 2)
    schedule = seen[-1][0].contact[: ctrl.planner.horizon]
    landing = np.zeros_like(schedule)
    landing[1:] = schedule[1:] & ~schedule[:-1]
    assert np.all(last[~landing] == 0.0)  # no delta where no foot lands


def test_with_footholds_ilqg_and_ipopt_choose_the_same_footholds():
    """The seed's claim (footholds within 0.1 m of SQP's) on one bounding request."""
    from locobench.eval.seeds import ilqg_vs_sqp

    out = ilqg_vs_sqp("quadruped", speed=1.0, horizon=10, walk_s=1.0, repeats=1, max_iterations=50, footholds=True)
    ilqg_row, ipopt_row = out["rows"]["iLQG"], out["rows"]["SQP (IPOPT)"]
    assert out["landings"] >= 2 and ilqg_row["converged"] and ipopt_row["converged"]
    assert ipopt_row["foothold_move"] > 0.005  # the optimum does move them from the stack's
    assert ilqg_row["foothold_gap"] < 0.01 and abs(ilqg_row["cost_gap"]) < 1e-5


@pytest.mark.parametrize("robot,options", [("quadruped", {}), ("biped", {}), ("quadruped", {"footholds": True})])
def test_the_plans_derivatives_vanish_where_the_backward_pass_does_not_read_them(robot, options):
    """The compiled backward pass skips the entries its Structure declares zero: along real plans
    (trot, biped walk, footholds) A, B, l_xx, l_uu and l_ux are exactly zero there."""
    from locobench.controllers import ilqg_solver

    ctrl = make_controller("ilqg", robot, **options)
    structure = ctrl.planner.functions.structure
    masks = [np.array(getattr(structure, f), dtype=bool) for f in ("a", "b", "lxx", "luu", "lux")]
    assert not masks[0].all() and not masks[1].all() and not masks[4].any()  # something is skipped
    calls = []
    original = ilqg_solver.CompiledBackwardPass.__call__

    def checked(self, A, B, quad, *rest):
        outside = [np.abs(x[:, ~mask]).max(initial=0.0) for x, mask in
                   zip((A, B, quad.lxx[:-1], quad.luu, quad.lux), masks, strict=True)]
        calls.append(max(outside))
        return original(self, A, B, quad, *rest)

    ilqg_solver.CompiledBackwardPass.__call__ = checked
    try:
        record = run_episode(robot, ctrl, "flat:vx=0.4,duration=1.0", seed=0)
    finally:
        ilqg_solver.CompiledBackwardPass.__call__ = original
    assert record["error"] is None and len(calls) > 40
    assert max(calls) == 0.0
