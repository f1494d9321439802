"""nmpc: the RTI's fixed point, its constraints, SQP convergence, failures, and both robots walking."""

import numpy as np
import pytest
from locobench.controllers import make_controller
from locobench.controllers.centroidal import N_CENTROIDAL
from locobench.eval.runner import run_episode


def _requests(robot: str, scenario: str, **options):
    """A controller that walked `scenario`, with every PlanRequest and ForcePlan it made."""
    ctrl = make_controller("nmpc", robot, **options)
    seen = []
    plan = ctrl.planner.plan

    def recording(request):
        out = plan(request)
        seen.append((request, out))
        return out

    ctrl.planner.plan = recording
    record = run_episode(robot, ctrl, scenario, seed=0)
    return ctrl, record, seen


def _defect(planner, request, states, inputs) -> float:
    """The largest gap between a trajectory's next states and the nonlinear model's RK4 steps."""
    gaps = [np.abs(planner.model.step(states[k], inputs[k], request.feet, planner.config.mpc_dt) - states[k + 1]).max()
            for k in range(planner.horizon)]
    return float(max(gaps))


def test_rti_from_a_converged_solution_leaves_it_unchanged_and_sqp_closes_the_defect():
    ctrl, _, seen = _requests("quadruped", "flat:vx=0.5,duration=1", eps_abs=1e-9, eps_rel=1e-9)
    planner = ctrl.planner
    request = seen[-1][0]  # mid-trot, some feet in the air
    assert not request.contact.all()
    first = planner.rti_step(request, planner._linearisation_point(request))
    converged, steps = planner.iterate(request, max_steps=30, tol=1e-7)
    assert converged.qp.ok and 1 < steps < 30
    again = planner.rti_step(request, (converged.states[:-1], converged.inputs))
    assert again.qp.ok and again.step_norm < 1e-5  # the fixed point: nothing left to correct
    np.testing.assert_allclose(again.qp.inputs, converged.qp.inputs, atol=1e-3)
    # the SQP solution satisfies the nonlinear dynamics; one linearised step from a guess does not
    assert _defect(planner, request, converged.states, converged.inputs) < 1e-6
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
        f = plan.forces
        down = request.contact[0] & request.landed
        assert np.all(f[~down] == 0.0)
        assert np.all(f[:, 2] >= -tol) and np.all(f[:, 2] <= cfg.fz_max * weight + tol)
        assert np.all(np.abs(f[:, 0]) <= cfg.mu * f[:, 2] + tol) and np.all(np.abs(f[:, 1]) <= cfg.mu * f[:, 2] + tol)
        if spec.foot_type == "flat":  # the centre of pressure inside the sole (sole frame)
            half = spec.foot_size[0]
            c, s = np.cos(request.foot_yaw), np.sin(request.foot_yaw)
            assert np.all(np.abs(c * f[:, 3] + s * f[:, 4]) <= half[1] * f[:, 2] + tol)
            assert np.all(np.abs(-s * f[:, 3] + c * f[:, 4]) <= half[0] * f[:, 2] + tol)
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
