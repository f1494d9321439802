"""The CasADi centroidal model (controllers/centroidal.py) against the numpy SRB model it rewrites."""

import numpy as np
import pytest
from locobench.controllers.centroidal import CentroidalModel
from locobench.controllers.srb import GRAVITY, RigidBodyParams, SingleRigidBody
from locobench.envs import load_robot


def _point(spec, seed: int):
    """A state away from level rest (rolled, pitched, turning) and random foot inputs."""
    rng = np.random.default_rng(seed)
    x = np.zeros(12)
    x[0:3] = rng.uniform(-0.3, 0.3, 3)
    x[3:6] = [0.1, -0.2, spec.nominal_height]
    x[6:9] = rng.uniform(-1.0, 1.0, 3)
    x[9:12] = rng.uniform(-0.5, 0.5, 3)
    feet = np.c_[spec.foot_pos_home[:, :2] + x[3:5] + rng.uniform(-0.05, 0.05, (spec.n_legs, 2)),
                 rng.uniform(-0.02, 0.02, spec.n_legs)]
    per_foot = 6 if spec.foot_type == "flat" else 3
    u = np.zeros((spec.n_legs, per_foot))
    u[:, 2] = spec.total_mass * GRAVITY / spec.n_legs
    u = u + rng.uniform(-10.0, 10.0, u.shape)
    return x, u.ravel(), feet


def _models(robot: str):
    spec = load_robot(robot)
    flat = spec.foot_type == "flat"
    params = RigidBodyParams.from_spec(spec)
    return spec, CentroidalModel(params, spec.n_legs, wrench_feet=flat), SingleRigidBody(params, spec.n_legs, flat)


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_dynamics_equal_the_numpy_model(robot):
    spec, model, srb = _models(robot)
    for seed in range(3):
        x, u, feet = _point(spec, seed)
        np.testing.assert_allclose(model.dynamics(x, u, feet), srb.dynamics(np.r_[x, -GRAVITY], u, feet)[:12],
                                   rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_step_jacobians_match_finite_differences_of_the_numpy_model(robot):
    """A and B of the RK4 step against central differences of an RK4 step of the numpy dynamics."""
    spec, model, srb = _models(robot)
    dt, eps = 0.04, 1e-6

    def numpy_step(x, u, feet):
        f = lambda z: srb.dynamics(np.r_[z, -GRAVITY], u, feet)[:12]  # noqa: E731
        k1 = f(x); k2 = f(x + dt / 2 * k1); k3 = f(x + dt / 2 * k2); k4 = f(x + dt * k3)  # noqa: E702
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    x, u, feet = _point(spec, 7)
    x_next, a, b = model.step_jacobians(x, u, feet, dt)
    np.testing.assert_allclose(x_next, numpy_step(x, u, feet), atol=1e-10)
    np.testing.assert_allclose(model.step(x, u, feet, dt), x_next, atol=1e-12)
    a_fd = np.stack([(numpy_step(x + e, u, feet) - numpy_step(x - e, u, feet)) / (2 * eps)
                     for e in np.eye(12) * eps], axis=1)
    b_fd = np.stack([(numpy_step(x, u + e, feet) - numpy_step(x, u - e, feet)) / (2 * eps)
                     for e in np.eye(u.size) * eps], axis=1)
    np.testing.assert_allclose(a, a_fd, atol=1e-6)
    np.testing.assert_allclose(b, b_fd, atol=1e-8)
    assert np.abs(a - np.eye(12)).max() > 1e-3  # not a trivial step: the point is away from rest


def test_bad_shapes_are_named():
    spec, model, _ = _models("quadruped")
    x, u, feet = _point(spec, 0)
    with pytest.raises(ValueError, match="state"):
        model.dynamics(np.r_[x, -GRAVITY], u, feet)
    with pytest.raises(ValueError, match="input"):
        model.dynamics(x, u[:-1], feet)
    with pytest.raises(ValueError, match="feet"):
        model.dynamics(x, u, feet[:2])
