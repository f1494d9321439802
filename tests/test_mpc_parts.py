"""The shared model-based parts: gait scheduler, rigid-body model, footsteps, swing, force QP."""

import math

import numpy as np
import pytest
from locobench.controllers.footstep import FootstepConfig, plan_foothold, predicted_hip
from locobench.controllers.gait import GaitScheduler, make_gait
from locobench.controllers.mpc_qp import ForceQP, ForceQPConfig
from locobench.controllers.srb import RigidBodyParams, SingleRigidBody, rot_zyx, rpy_from_rot
from locobench.controllers.swing import swing_point
from locobench.envs import load_robot


def test_trot_pairs_diagonals_and_switches_at_cycle_end():
    sched = GaitScheduler(make_gait("trot", "quadruped"), t0=0.0)
    fl_rr = sched.contact(0.1)
    np.testing.assert_array_equal(fl_rr, [True, False, False, True])
    np.testing.assert_array_equal(sched.contact(0.3), [False, True, True, False])
    sched.switch(make_gait("pace", "quadruped"))
    np.testing.assert_array_equal(sched.contact(0.45), [False, True, True, False])  # still trotting
    np.testing.assert_array_equal(sched.contact(0.55), [False, True, False, True])  # pace: right pair
    table = GaitScheduler(make_gait("walk", "quadruped")).contact_table(0.0, 0.05, 20)
    assert table.sum(axis=1).min() == 3  # crawl: never fewer than three feet down


def test_biped_walk_has_double_support():
    sched = GaitScheduler(make_gait("walk", "biped"))
    table = sched.contact_table(0.0, 0.01, 80)
    both = table.all(axis=1).mean()
    assert both == pytest.approx(2 * (0.6 - 0.5), abs=0.02) and table.any(axis=1).all()


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_linear_model_matches_finite_differences(robot):
    spec = load_robot(robot)
    flat = spec.foot_type == "flat"
    srb = SingleRigidBody(RigidBodyParams.from_spec(spec), spec.n_legs, wrench_feet=flat)
    x = np.zeros(13)
    x[2], x[3:6], x[12] = 0.7, [0.1, -0.2, spec.nominal_height], -9.81
    feet = np.c_[spec.foot_pos_home[:, :2] + x[3:5], np.zeros(spec.n_legs)]
    rng = np.random.default_rng(0)
    u = rng.uniform(-5, 5, srb.n_input)
    a, b = srb.linear_continuous(x[2], x[3:6], feet)
    eps = 1e-6
    jb = np.stack([(srb.dynamics(x, u + e, feet) - srb.dynamics(x, u - e, feet)) / (2 * eps)
                   for e in np.eye(srb.n_input) * eps], axis=1)
    np.testing.assert_allclose(jb, b, atol=1e-6)
    # A: at zero roll/pitch/omega and zero input the nonlinear terms the model drops vanish
    u0 = np.zeros(srb.n_input)
    ja = np.stack([(srb.dynamics(x + e, u0, feet) - srb.dynamics(x - e, u0, feet)) / (2 * eps)
                   for e in np.eye(13) * eps], axis=1)
    np.testing.assert_allclose(ja, a, atol=1e-6)
    # discrete: one exact ZOH step equals integrating the (linear) continuous model
    dt = 0.03
    ad, bd = srb.discretize(a, b, dt)
    xk = x.copy()
    for _ in range(300):  # fine RK4 of the continuous linear system
        h = dt / 300
        f = lambda z: a @ z + b @ u  # noqa: E731
        k1 = f(xk); k2 = f(xk + h / 2 * k1); k3 = f(xk + h / 2 * k2); k4 = f(xk + h * k3)  # noqa: E702
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(ad @ x + bd @ u, xk, atol=1e-9)
    # and it agrees with a finite-difference linearisation of the nonlinear discrete step, taken
    # about the feet carrying the weight (so the CoM, and with it the moment arms, stays put)
    def step(z, w):
        h = dt / 30
        for _ in range(30):
            k1 = srb.dynamics(z, w, feet)
            k2 = srb.dynamics(z + h / 2 * k1, w, feet)
            k3 = srb.dynamics(z + h / 2 * k2, w, feet)
            k4 = srb.dynamics(z + h * k3, w, feet)
            z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return z
    hold = np.zeros((spec.n_legs, srb.per_foot))
    hold[:, 2] = spec.total_mass * 9.81 / spec.n_legs
    hold = hold.ravel()
    x_hold = x.copy()
    x_hold[3:5] = feet[:, :2].mean(axis=0)  # CoM over the feet
    jbd = np.stack([(step(x_hold, hold + e) - step(x_hold, hold - e)) / (2 * eps)
                    for e in np.eye(srb.n_input) * eps], axis=1)
    _, b_hold = srb.discretize(*srb.linear_continuous(x[2], x_hold[3:6], feet), dt)
    # within 1 %: the model holds the moment arms fixed over a step, the nonlinear flow does not
    np.testing.assert_allclose(jbd, b_hold, atol=1e-2 * np.abs(b_hold).max())


def test_euler_angles_round_trip():
    for rpy in ([0.1, -0.2, 2.0], [-0.5, 0.4, -3.0]):
        np.testing.assert_allclose(rpy_from_rot(rot_zyx(np.array(rpy))), rpy, atol=1e-12)


def test_foothold_formula_by_hand():
    """hip (0.2, 0.1) + T/2 v + sqrt(z/g)(v - v_des) + z/(2g) (v x w), clamped to 0.3 m."""
    z, g, t_stance = 0.3, 9.81, 0.25
    v, vd, w = np.array([0.6, 0.1]), np.array([0.5, 0.0]), 0.5
    got = plan_foothold(np.array([0.2, 0.1]), np.r_[v, 0.0], np.r_[vd, 0.0], w, z, t_stance)
    k = math.sqrt(z / g)
    want = np.array([0.2 + 0.125 * 0.6 + k * 0.1 + 0.5 * z / g * (0.1 * w),
                     0.1 + 0.125 * 0.1 + k * 0.1 - 0.5 * z / g * (0.6 * w)])
    np.testing.assert_allclose(got, want, atol=1e-12)
    far = plan_foothold(np.zeros(2), np.array([5.0, 0, 0]), np.zeros(3), 0.0, z, t_stance,
                        FootstepConfig(max_offset=0.3))
    np.testing.assert_allclose(far, [0.3, 0.0])
    # the hip moves with the command and turns by the yaw rate up to mid-stance
    hip = predicted_hip(np.array([0.19, 0.05, 0.0]), np.zeros(3), 0.0, np.array([0.5, 0, 0]), 1.0, 0.1, 0.2)
    yaw = 1.0 * (0.1 + 0.1)
    np.testing.assert_allclose(hip, [0.05 + 0.19 * math.cos(yaw) - 0.05 * math.sin(yaw),
                                     0.19 * math.sin(yaw) + 0.05 * math.cos(yaw)])


def test_swing_trajectory_ends_and_apex():
    start, end = np.array([0.0, 0.1, 0.02]), np.array([0.15, 0.12, 0.07])
    duration, apex = 0.25, 0.08
    p0, v0, _ = swing_point(start, end, apex, duration, 0.0)
    p1, v1, _ = swing_point(start, end, apex, duration, duration)
    np.testing.assert_allclose(p0, start)
    np.testing.assert_allclose(p1, end)
    np.testing.assert_allclose(v0, 0.0, atol=1e-12)
    assert v1[2] == pytest.approx(0.0, abs=1e-12)  # lands without vertical speed
    top = max(swing_point(start, end, apex, duration, t)[0][2] for t in np.linspace(0, duration, 101))
    assert top == pytest.approx(0.07 + apex, abs=1e-9)
    # velocity is the derivative of position
    t, h = 0.1, 1e-6
    ahead, behind = swing_point(start, end, apex, duration, t + h)[0], swing_point(start, end, apex, duration, t - h)[0]
    fd = (ahead - behind) / (2 * h)
    np.testing.assert_allclose(swing_point(start, end, apex, duration, t)[1], fd, atol=1e-6)


def _standing_quadruped(horizon: int, fz_max: float, eps: float, exact: bool = False):
    """A ForceQPConfig for the quadruped, its CoM at home height and the SRB dynamics there (a, b)."""
    spec = load_robot("quadruped")
    srb = SingleRigidBody(RigidBodyParams.from_spec(spec), 4)
    cfg = ForceQPConfig(horizon=horizon, n_feet=4, per_foot=3, mu=0.5, fz_max=fz_max, input_scale=10.0,
                        weight=spec.total_mass * 9.81, eps_abs=eps, eps_rel=eps)
    com = np.array([0.0, 0.0, spec.nominal_height])
    feet = np.c_[spec.foot_pos_home[:, :2], np.zeros(4)]
    continuous = srb.linear_continuous(0.0, com, feet)
    a, b = srb.discretize_exact(*continuous, 0.03) if exact else srb.discretize(*continuous, 0.03)
    return cfg, com, a, b


def test_a_first_guess_starts_a_fresh_force_qp_at_it():
    cfg, com, a, b = _standing_quadruped(horizon=10, fz_max=400.0, eps=1e-7)
    weights = np.array([0.25, 0.25, 10, 2, 2, 50, 0, 0, 0.3, 0.2, 0.2, 0.1, 0.0])
    x0 = np.r_[0, 0, 0, com, 0, 0, 0, 0.4, -0.3, 0, -9.81]
    x_ref = np.tile(np.r_[0, 0, 0, com, 0, 0, 0, 1.0, 0.5, 0, -9.81], (10, 1))
    contact = np.tile([True, False, False, True], (10, 1))
    cold = ForceQP(cfg, weights).solve(a, b, x0, x_ref, contact, np.zeros(4))
    guessed = ForceQP(cfg, weights).solve(a, b, x0, x_ref, contact, np.zeros(4),
                                          guess=(cold.states, cold.plan_inputs))
    assert cold.ok and guessed.ok and guessed.iterations < cold.iterations
    np.testing.assert_allclose(guessed.plan_inputs, cold.plan_inputs, atol=1e-3)


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_force_qp_respects_friction_and_normal_bounds(robot):
    spec = load_robot(robot)
    flat = spec.foot_type == "flat"
    srb = SingleRigidBody(RigidBodyParams.from_spec(spec), spec.n_legs, wrench_feet=flat)
    mu, fz_max, half = 0.5, 1.5 * spec.total_mass * 9.81, spec.foot_size[0]
    cfg = ForceQPConfig(horizon=10, n_feet=spec.n_legs, per_foot=srb.per_foot, mu=mu, fz_max=fz_max,
                        sole_half_length=float(half[0]) if flat else 0.0,
                        sole_half_width=float(half[1]) if flat else 0.0,
                        input_scale=10.0, weight=spec.total_mass * 9.81)
    weights = np.array([0.25, 0.25, 10, 2, 2, 50, 0, 0, 0.3, 0.2, 0.2, 0.1, 0.0])
    qp = ForceQP(cfg, weights)
    com = np.array([0.0, 0.0, spec.nominal_height])
    feet = np.c_[spec.foot_pos_home[:, :2], np.zeros(spec.n_legs)]
    a, b = srb.discretize(*srb.linear_continuous(0.0, com, feet), 0.03)
    rng = np.random.default_rng(1)
    for _ in range(20):  # hard references: big sideways velocity changes call for large forces
        x0 = np.r_[0, 0, 0, com, 0, 0, 0, rng.uniform(-1, 1, 3), -9.81]
        x_ref = np.tile(np.r_[0, 0, 0, com, 0, 0, 0, rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5), 0, -9.81], (10, 1))
        contact = rng.random((10, spec.n_legs)) < 0.7
        contact[0, 0] = True
        yaw = rng.uniform(-1, 1, spec.n_legs)
        res = qp.solve(a, b, x0, x_ref, contact, yaw)
        assert res.ok
        f = res.inputs
        tol = 1e-3 * fz_max
        assert np.all(f[:, 2] >= -tol) and np.all(f[:, 2] <= fz_max + tol)
        assert np.all(np.abs(f[:, 0]) <= mu * f[:, 2] + tol) and np.all(np.abs(f[:, 1]) <= mu * f[:, 2] + tol)
        assert np.all(f[~contact[0]] == 0.0)  # feet in the air carry nothing
        if flat:
            c, s = np.cos(yaw), np.sin(yaw)
            m_sole_x = c * f[:, 3] + s * f[:, 4]
            m_sole_y = -s * f[:, 3] + c * f[:, 4]
            assert np.all(np.abs(m_sole_x) <= half[1] * f[:, 2] + tol)
            assert np.all(np.abs(m_sole_y) <= half[0] * f[:, 2] + tol)
    # with a plain standing reference and every foot down, the plan carries the weight
    x_stand = np.r_[0, 0, 0, com, 0, 0, 0, 0, 0, 0, -9.81]
    res = qp.solve(a, b, x_stand, np.tile(x_stand, (10, 1)), np.ones((10, spec.n_legs), bool), np.zeros(spec.n_legs))
    assert res.inputs[:, 2].sum() == pytest.approx(spec.total_mass * 9.81, rel=0.05)


def test_nonlinear_jacobians_reduce_to_the_linear_model_at_level_rest():
    spec = load_robot("quadruped")
    srb = SingleRigidBody(RigidBodyParams.from_spec(spec), 4)
    x = np.r_[0, 0, 0.4, 0, 0, spec.nominal_height, 0, 0, 0, 0, 0, 0, -9.81]
    feet = np.c_[spec.foot_pos_home[:, :2], np.zeros(4)]
    fx, fu = srb.jacobians(x, np.zeros(12), feet)
    a, b = srb.linear_continuous(0.4, x[3:6], feet)
    np.testing.assert_allclose(fx, a, atol=1e-6)
    np.testing.assert_allclose(fu, b, atol=1e-6)
    # away from level rest the full model keeps terms the linear one drops (here: omega x I omega)
    x2 = x.copy()
    x2[6:9] = [0.5, 1.0, 0.3]
    assert np.abs(srb.jacobians(x2, np.zeros(12), feet)[0] - a).max() > 1e-2


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_sparse_pattern_keeps_every_nonzero_and_the_same_plan(robot):
    """The QP leaves out the entries of A_k, B_k outside SingleRigidBody.discrete_pattern: none of
    them may ever be nonzero, and the plan must be the one the dense blocks give."""
    spec = load_robot(robot)
    flat = spec.foot_type == "flat"
    srb = SingleRigidBody(RigidBodyParams.from_spec(spec), spec.n_legs, wrench_feet=flat)
    a_mask, b_mask = srb.discrete_pattern()
    assert a_mask.sum() < 0.3 * a_mask.size and b_mask.sum() < 0.75 * b_mask.size  # it does prune
    rng = np.random.default_rng(3)
    for yaw in (0.0, np.pi / 2, rng.uniform(-np.pi, np.pi)):  # yaw 0 and pi/2 zero entries of R_z
        feet = rng.normal(scale=0.3, size=(spec.n_legs, 3))
        a, b = srb.discretize_exact(*srb.linear_continuous(yaw, rng.normal(size=3), feet), 0.03)
        assert np.all(a[~a_mask] == 0.0) and np.all(b[~b_mask] == 0.0)
    half = spec.foot_size[0]
    cfg = ForceQPConfig(horizon=10, n_feet=spec.n_legs, per_foot=srb.per_foot, mu=0.5,
                        fz_max=1.5 * spec.total_mass * 9.81, sole_half_length=float(half[0]) if flat else 0.0,
                        sole_half_width=float(half[1]) if flat else 0.0, input_scale=10.0,
                        weight=spec.total_mass * 9.81, eps_abs=1e-7, eps_rel=1e-7)
    weights = np.array([0.25, 0.25, 10, 2, 2, 50, 0, 0, 0.3, 0.2, 0.2, 0.1, 0.0])
    dense, sparse_qp = ForceQP(cfg, weights), ForceQP(cfg, weights, pattern=(a_mask, b_mask))
    com = np.array([0.0, 0.0, spec.nominal_height])
    feet = np.c_[spec.foot_pos_home[:, :2], np.zeros(spec.n_legs)]
    a, b = srb.discretize_exact(*srb.linear_continuous(0.3, com, feet), 0.03)
    for _ in range(5):
        x0 = np.r_[0, 0, 0.3, com, 0, 0, 0, rng.uniform(-0.5, 0.5, 3), -9.81]
        x_ref = np.tile(np.r_[0, 0, 0.3, com, 0, 0, 0, 0.5, 0, 0, -9.81], (10, 1))
        contact = rng.random((10, spec.n_legs)) < 0.7
        contact[:, 0] = True
        yaw = rng.uniform(-1, 1, spec.n_legs)
        r_dense, r_sparse = dense.solve(a, b, x0, x_ref, contact, yaw), sparse_qp.solve(a, b, x0, x_ref, contact, yaw)
        assert r_dense.ok and r_sparse.ok
        np.testing.assert_allclose(r_sparse.inputs, r_dense.inputs, atol=1e-3 * spec.total_mass * 9.81)
    with pytest.raises(ValueError, match="pattern shapes"):
        ForceQP(cfg, weights, pattern=(a_mask[:-1], b_mask))


def test_a_block_state_cost_equals_the_same_cost_as_diagonal_weights():
    """ForceQP's per-step block cost (NMPC's mobility term goes there): a block Hessian 2 w I over the
    CoM with gradient -2 w c* gives the plan of a QP whose CoM weight is w higher, tracking c*."""
    cfg, com, a, b = _standing_quadruped(horizon=8, fz_max=300.0, eps=1e-9, exact=True)
    weights = np.array([0.25, 0.25, 10, 2, 2, 50, 0, 0, 0.3, 0.5, 0.5, 0.1, 0.0])
    x0 = np.r_[0, 0, 0, com, 0, 0, 0, 0.2, 0, 0, -9.81]
    x_ref = np.tile(np.r_[0, 0, 0, com, 0, 0, 0, 0.4, 0, 0, -9.81], (8, 1))
    x_ref[:, 3] = np.arange(1, 9) * 0.012
    contact = np.ones((8, 4), bool)
    contact[:, [1, 2]] = False
    w, target = 30.0, x_ref[:, 3:6] + np.array([0.01, -0.02, 0.01])
    heavier = weights.copy()
    heavier[3:6] += w
    x_heavy = x_ref.copy()
    x_heavy[:, 3:6] = (weights[3:6] * x_ref[:, 3:6] + w * target) / heavier[3:6]  # same minimiser per entry
    plain = ForceQP(cfg, heavier).solve(a, b, x0, x_heavy, contact, np.zeros(4))
    block = np.arange(3, 6)
    hess = np.broadcast_to(2 * w * np.eye(3), (8, 3, 3)).copy()
    g = np.zeros((8, 13))
    g[:, 3:6] = -2 * w * target
    blocked = ForceQP(cfg, weights, block=block).solve(a, b, x0, x_ref, contact, np.zeros(4), state_cost=(hess, g))
    assert plain.ok and blocked.ok
    np.testing.assert_allclose(blocked.plan_inputs, plain.plan_inputs, atol=1e-3)
    np.testing.assert_allclose(blocked.states, plain.states, atol=1e-6)
    with pytest.raises(ValueError, match="state_cost needs the block"):
        ForceQP(cfg, weights).solve(a, b, x0, x_ref, contact, np.zeros(4), state_cost=(hess, g))


def test_block_hessians_land_in_the_upper_triangle_of_p_where_they_belong():
    cfg = ForceQPConfig(horizon=3, n_feet=4, per_foot=3, mu=0.5, fz_max=300.0, weight=100.0)
    weights = np.arange(1.0, 14.0)
    block = np.array([5, 0, 3])  # unsorted on purpose
    qp = ForceQP(cfg, weights, block=block)
    rng = np.random.default_rng(0)
    hess = np.array([(lambda m: m @ m.T)(rng.normal(size=(3, 3))) for _ in range(3)])
    p, _ = qp._matrices(np.ones(len(qp._a_rows)), qp._p_values(hess))
    expected = np.diag(qp._p.diagonal())
    for k in range(3):
        idx = 13 * k + block
        expected[np.ix_(idx, idx)] += hess[k]
    np.testing.assert_allclose(p.toarray(), np.triu(expected), atol=1e-12)
    assert p.nnz == len(qp._p_rows)  # the pattern keeps every entry, zeros included


def test_data_osqp_would_reject_is_a_failed_solve_not_a_stale_one():
    """osqp's Python interface ignores a rejected update (it prints "Problem data validation") and
    solves the previous bounds again; the workspace reports such data as a failure instead, and
    solves again after it."""
    import scipy.sparse as sp
    from locobench.controllers.osqp_workspace import OSQPWorkspace

    qp = OSQPWorkspace(lambda a_values, p_values: (sp.csc_matrix([[2.0]]), sp.csc_matrix(a_values.reshape(1, 1))),
                       eps_abs=1e-9, eps_rel=1e-9)
    one = np.array([1.0])
    first = qp.solve(np.zeros(1), one, 2 * one, one)  # min x^2, 1 <= x <= 2
    assert first.ok and first.x[0] == pytest.approx(1.0)
    assert not qp.solve(np.zeros(1), 3 * one, 2.5 * one, one).ok  # lower above upper: no answer, not x = 1
    assert not qp.solve(np.array([np.nan]), one, 2 * one, one).ok
    assert not qp.solve(np.zeros(1), one, 2 * one, np.array([np.inf])).ok
    again = qp.solve(np.zeros(1), -one, 2 * one, one)
    assert again.ok and again.x[0] == pytest.approx(0.0, abs=1e-6)
