"""Test helper: run a stepping controller through a scenario, keeping what its planner was asked."""

from locobench.controllers import make_controller
from locobench.eval.runner import run_episode


def recorded_plans(controller: str, robot: str, scenario: str, **options):
    """(controller, record, [(PlanRequest, ForcePlan), ...]) of one seed-0 episode of `scenario`."""
    ctrl = make_controller(controller, robot, **options)
    seen = []
    plan = ctrl.planner.plan

    def recording(request):
        out = plan(request)
        seen.append((request, out))
        return out

    ctrl.planner.plan = recording
    return ctrl, run_episode(robot, ctrl, scenario, seed=0), seen


def assert_inside_the_foot_constraints(request, forces, spec, mu: float, fz_max: float, tol: float,
                                       torsion_mu: float | None = None) -> None:
    """The plan's forces now: nothing through a foot not on the ground (scheduled and landed), the
    normal force in [0, fz_max] (N), the friction pyramid, and for soles the centre of pressure
    inside the sole (and the torsion bound, if given), in the sole's frame."""
    import numpy as np

    f = forces
    down = request.contact[0] & request.landed
    assert np.all(f[~down] == 0.0)
    assert np.all(f[:, 2] >= -tol) and np.all(f[:, 2] <= fz_max + tol)
    assert np.all(np.abs(f[:, 0]) <= mu * f[:, 2] + tol) and np.all(np.abs(f[:, 1]) <= mu * f[:, 2] + tol)
    if spec.foot_type == "flat":
        half = spec.foot_size[0]
        c, s = np.cos(request.foot_yaw), np.sin(request.foot_yaw)
        assert np.all(np.abs(c * f[:, 3] + s * f[:, 4]) <= half[1] * f[:, 2] + tol)
        assert np.all(np.abs(-s * f[:, 3] + c * f[:, 4]) <= half[0] * f[:, 2] + tol)
        if torsion_mu is not None:
            assert np.all(np.abs(f[:, 5]) <= torsion_mu * f[:, 2] + tol)
