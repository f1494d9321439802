"""Control-limited iLQG (controllers/ilqg_solver.py): LQR on LQ problems, boxes kept, cost monotone,
feedback that works."""

import numpy as np
import pytest
from locobench.controllers.ilqg_solver import ILQGSettings, Quadratic, StepProblem, box_qp, ilqg


def _lq_problem(n_nodes: int = 20, bound: float = 1e6, seed: int = 0):
    rng = np.random.default_rng(seed)
    n, m = 4, 2
    a = np.eye(n) + 0.1 * rng.normal(size=(n, n))
    b = 0.1 * rng.normal(size=(n, m))
    q, r, qf = np.diag([1.0, 2.0, 0.5, 1.0]), np.diag([0.1, 0.3]), 5 * np.eye(n)

    def quadratize(xs, us):
        lxx = np.broadcast_to(2 * q, (n_nodes + 1, n, n)).copy()
        lxx[-1] = 2 * qf
        lx = np.einsum("tij,tj->ti", lxx, xs)
        return Quadratic(lx, lxx, 2 * us @ r, np.broadcast_to(2 * r, (n_nodes, m, m)).copy(), np.zeros((n_nodes, m, n)))

    problem = StepProblem(step=lambda x, u: a @ x + b @ u, step_jacobians=lambda x, u: (a, b),
                          running=lambda x, u: x @ q @ x + u @ r @ u, terminal=lambda x: x @ qf @ x,
                          quadratize_fn=quadratize, lower=np.full((n_nodes, m), -bound),
                          upper=np.full((n_nodes, m), bound))
    return problem, (a, b, q, r, qf)


def _lqr(a, b, q, r, qf, n_nodes):
    """Finite-horizon discrete Riccati recursion: u_t = K_t x_t."""
    p, gains = qf, []
    for _ in range(n_nodes):
        k = -np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
        p = q + a.T @ p @ a + a.T @ p @ b @ k
        gains.append(k)
    return gains[::-1]


def test_on_a_linear_quadratic_problem_one_iteration_is_the_lqr_solution():
    n_nodes = 20
    problem, (a, b, q, r, qf) = _lq_problem(n_nodes)
    x0 = np.array([1.0, -0.5, 0.3, 0.8])
    result = ilqg(problem, x0, np.zeros((n_nodes, 2)), ILQGSettings(max_iterations=1, mu_init=0.0))
    gains = _lqr(a, b, q, r, qf, n_nodes)
    x, lqr_us = x0, []
    for k in gains:
        lqr_us.append(k @ x)
        x = a @ x + b @ lqr_us[-1]
    np.testing.assert_allclose(result.us, np.array(lqr_us), atol=1e-10)
    np.testing.assert_allclose(result.K, np.array(gains), atol=1e-10)
    # a second iteration finds nothing left to improve
    again = ilqg(problem, x0, result.us, ILQGSettings(max_iterations=5, mu_init=0.0))
    assert again.converged and again.iterations == 1
    assert again.cost == pytest.approx(result.cost, rel=1e-12)


def test_box_qp_meets_its_optimality_conditions_inside_the_box():
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = int(rng.integers(1, 9))
        m = rng.normal(size=(n, n))
        h = m @ m.T + 0.1 * np.eye(n)
        g = 3 * rng.normal(size=n)
        lower, upper = -rng.uniform(0.0, 1.0, n), rng.uniform(0.0, 1.0, n)
        res = box_qp(h, g, lower, upper)
        assert res.ok
        x, grad = res.x, g + h @ res.x
        assert np.all(x >= lower) and np.all(x <= upper)
        inside = (x > lower + 1e-9) & (x < upper - 1e-9)
        assert np.all(np.abs(grad[inside]) < 1e-6)  # free: stationary
        assert np.all(grad[x <= lower + 1e-9] > -1e-6)  # at the lower bound: the gradient points out of the box
        assert np.all(grad[x >= upper - 1e-9] < 1e-6)


def test_box_qp_reports_a_hessian_that_is_not_positive_definite():
    assert not box_qp(np.diag([1.0, -1.0]), np.array([1.0, 1.0]), -np.ones(2), np.ones(2)).ok


def _pendulum(n_nodes: int = 60, dt: float = 0.05, limit: float = 2.0):
    """Swing a torque-limited pendulum (theta = 0 hanging) up to theta = pi: nonlinear, limits active."""
    target = np.array([np.pi, 0.0])
    q, r, qf = np.diag([0.1, 0.01]), np.array([[0.01]]), np.diag([100.0, 10.0])

    def step(x, u):
        th, om = x
        return np.array([th + dt * om, om + dt * (-9.81 * np.sin(th) + u[0])])

    def jac(x, u):
        return np.array([[1.0, dt], [-dt * 9.81 * np.cos(x[0]), 1.0]]), np.array([[0.0], [dt]])

    def quadratize(xs, us):
        lxx = np.broadcast_to(2 * q, (n_nodes + 1, 2, 2)).copy()
        lxx[-1] = 2 * qf
        return Quadratic(np.einsum("tij,tj->ti", lxx, xs - target), lxx, 2 * us @ r,
                         np.broadcast_to(2 * r, (n_nodes, 1, 1)).copy(), np.zeros((n_nodes, 1, 2)))

    return StepProblem(step, jac, lambda x, u: (x - target) @ q @ (x - target) + u @ r @ u,
                       lambda x: (x - target) @ qf @ (x - target), quadratize,
                       np.full((n_nodes, 1), -limit), np.full((n_nodes, 1), limit))


def test_on_a_nonlinear_problem_the_cost_never_rises_and_the_limits_hold():
    problem = _pendulum(n_nodes=100, limit=3.0)  # 3 N m against 9.81 N m of gravity: it has to pump
    result = ilqg(problem, np.zeros(2), np.full((100, 1), 0.1), ILQGSettings(max_iterations=100))
    assert not result.failed
    assert len(result.costs) > 3 and np.all(np.diff(result.costs) <= 0.0)
    assert result.costs[-1] < 0.2 * result.costs[0]
    assert np.all(np.abs(result.us) <= 3.0)
    assert np.any(np.abs(result.us) >= 3.0 - 1e-9)  # the limit binds
    assert abs(result.xs[-1, 0] - np.pi) < 0.1


def test_the_feedback_gains_shrink_the_error_after_a_perturbation():
    problem = _pendulum(limit=50.0)  # limits far away: the gains act on every control
    result = ilqg(problem, np.zeros(2), np.zeros((60, 1)), ILQGSettings(max_iterations=200))
    assert result.converged
    zero_k = np.zeros_like(result.k)
    for dx in ([0.05, 0.0], [0.0, -0.2], [-0.03, 0.1]):
        start = np.array(dx)
        closed, _ = problem.rollout(start, result.xs, result.us, zero_k, result.K, 0.0)
        opened, _ = problem.rollout(start, result.xs, result.us, zero_k, np.zeros_like(result.K), 0.0)
        err_closed = np.abs(closed[-1] - result.xs[-1]).max()
        err_open = np.abs(opened[-1] - result.xs[-1]).max()
        assert err_closed < 0.3 * err_open


def test_the_compiled_backward_pass_equals_the_box_qp_one():
    from locobench.controllers.ilqg_solver import CompiledBackwardPass, backward_pass

    n_nodes = 20
    problem, _ = _lq_problem(n_nodes)
    rng = np.random.default_rng(5)
    xs = rng.normal(size=(n_nodes + 1, 4))
    us = rng.normal(scale=0.1, size=(n_nodes, 2))
    A, B = problem.linearize(xs, us)
    quad = problem.quadratize(xs, us)
    fast = CompiledBackwardPass(4, 2, n_nodes, codegen=False)
    lower, upper = problem.lower.copy(), problem.upper.copy()
    lower[3, 1] = upper[3, 1] = us[3, 1]  # a fixed control: no step, no gains
    got = fast(A, B, quad, us, lower, upper, 1e-3)
    ref = backward_pass(A, B, quad, us, lower, upper, 1e-3)
    assert got is not None and ref is not None
    for a, b in zip(got, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    assert got[0][3, 1] == 0.0 and np.all(got[1][3, 1] == 0.0)
    k = ref[0]
    tight = upper.copy()
    tight[7, 0] = us[7, 0] + 0.5 * k[7, 0] if k[7, 0] > 0 else tight[7, 0]
    lower_tight = lower.copy()
    lower_tight[7, 0] = us[7, 0] + 0.5 * k[7, 0] if k[7, 0] < 0 else lower_tight[7, 0]
    # the step crosses that bound: held there, the pass runs again and gives the box QPs' answer
    held = fast(A, B, quad, us, lower_tight, tight, 1e-3)
    boxed = backward_pass(A, B, quad, us, lower_tight, tight, 1e-3)
    assert held is not None and boxed is not None
    for a, b in zip(held, boxed, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
    assert held[0][7, 0] == pytest.approx(0.5 * k[7, 0]) and np.all(held[1][7, 0] == 0.0)
    one_try = CompiledBackwardPass(4, 2, n_nodes, codegen=False, attempts=1)
    assert one_try(A, B, quad, us, lower_tight, tight, 1e-3) is None  # out of passes: the caller's box QPs


def test_the_compiled_pass_frees_a_held_control_the_optimum_pulls_back_inside():
    """Coupled controls: both unconstrained steps cross the box, but at the optimum only one rests
    on its bound. Holding both is not the box QP's answer (the KKT sign of one is wrong): the pass
    frees that one and runs again, or, out of passes, hands over to the box QPs."""
    from locobench.controllers.ilqg_solver import CompiledBackwardPass, backward_pass

    h = np.array([[1.0, 0.9], [0.9, 1.0]])
    g = -h @ np.array([1.5, -3.0])  # unconstrained optimum (1.5, -3)
    zeros2 = np.zeros((1, 2, 2))
    quad = Quadratic(lx=np.zeros((2, 2)), lxx=np.zeros((2, 2, 2)), lu=g[None], luu=h[None], lux=zeros2)
    A, B = np.eye(2)[None], zeros2
    us, lower, upper = np.zeros((1, 2)), -np.ones((1, 2)), np.ones((1, 2))
    exact = backward_pass(A, B, quad, us, lower, upper, 0.0)
    np.testing.assert_allclose(exact[0][0], [-0.3, -1.0], atol=1e-9)  # box_qp: only the second control held
    got = CompiledBackwardPass(2, 2, 1, codegen=False)(A, B, quad, us, lower, upper, 0.0)
    assert got is not None
    for a, b in zip(got, exact, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)
    # crossing (pass 1), both held (pass 2): a third pass is needed to free the first again
    plain = CompiledBackwardPass(2, 2, 1, codegen=False, attempts=2, local_iterations=0)
    assert plain(A, B, quad, us, lower, upper, 0.0) is None
    # where the node settles its own active set, the second pass frees it at once
    settling = CompiledBackwardPass(2, 2, 1, codegen=False, attempts=2)
    got = settling(A, B, quad, us, lower, upper, 0.0)
    assert got is not None and settling.passes == 2
    for a, b in zip(got, exact, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_nodes_that_settle_their_own_active_sets_take_fewer_passes_to_the_same_bits():
    """Tight bounds on an LQ problem hold 37 of its 40 controls: the whole-horizon loop takes 8
    passes, the nodes that update their own active sets 2 (3 from a plain first pass), and both end
    at the same bits, box_qp's answer."""
    from locobench.controllers.ilqg_solver import CompiledBackwardPass, backward_pass

    n_nodes = 20
    problem, _ = _lq_problem(n_nodes, bound=0.05)
    xs = np.random.default_rng(0).normal(size=(n_nodes + 1, 4))
    us = np.zeros((n_nodes, 2))
    A, B = problem.linearize(xs, us)
    quad = problem.quadratize(xs, us)
    args = (A, B, quad, us, problem.lower, problem.upper, 1e-6)
    plain = CompiledBackwardPass(4, 2, n_nodes, codegen=False, attempts=30, local_iterations=0)
    settling = CompiledBackwardPass(4, 2, n_nodes, codegen=False, attempts=30)
    ref, first = plain(*args), settling(*args)  # a first call starts plain, and settles from its second pass
    exact = backward_pass(*args)
    assert ref is not None and first is not None and plain.passes == 8 and settling.passes == 3
    assert np.sum(np.abs(exact[0]) >= 0.05 - 1e-9) == 37
    for a, b, c in zip(ref, first, exact, strict=True):
        assert np.array_equal(a, b)
        np.testing.assert_allclose(a, c, rtol=1e-9, atol=1e-12)
    settling.forget()  # from nothing held again, now settling from the first pass: the same bits
    again = settling(*args)
    assert settling.passes == 2 and all(np.array_equal(a, b) for a, b in zip(ref, again, strict=True))


@pytest.mark.parametrize("codegen", [False, True])
def test_a_sparse_structure_gives_the_dense_pass_bit_for_bit(codegen):
    """Leaving out the products with entries a Structure declares zero changes no bit, nor does
    settling the nodes' active sets first: in CasADi's virtual machine and compiled."""
    from locobench.controllers.ilqg_solver import CompiledBackwardPass, Structure

    n, m, n_nodes = 4, 3, 6
    rng = np.random.default_rng(2)
    masks = {"a": rng.random((n, n)) < 0.6, "b": rng.random((n, m)) < 0.6, "lxx": np.eye(n, dtype=bool),
             "luu": np.eye(m, dtype=bool) | np.eye(m, k=1, dtype=bool) | np.eye(m, k=-1, dtype=bool),
             "lux": np.zeros((m, n), dtype=bool)}
    A = np.eye(n) * masks["a"] + rng.normal(scale=0.2, size=(n_nodes, n, n)) * masks["a"]
    B = rng.normal(scale=0.3, size=(n_nodes, n, m)) * masks["b"]
    lxx = np.broadcast_to(np.diag(rng.uniform(0.5, 2.0, n)), (n_nodes + 1, n, n)).copy()
    luu = np.broadcast_to(np.diag([1.0, 2.0, 1.5]) + 0.3 * (np.eye(m, k=1) + np.eye(m, k=-1)), (n_nodes, m, m)).copy()
    quad = Quadratic(rng.normal(size=(n_nodes + 1, n)), lxx, rng.normal(size=(n_nodes, m)), luu,
                     np.zeros((n_nodes, m, n)))
    us, lower, upper = np.zeros((n_nodes, m)), np.full((n_nodes, m), -0.4), np.full((n_nodes, m), 0.4)
    args = (A, B, quad, us, lower, upper, 1e-4)
    dense = CompiledBackwardPass(n, m, n_nodes, codegen=codegen, local_iterations=0)(*args)
    sparse_pass = CompiledBackwardPass(n, m, n_nodes, codegen=codegen, structure=Structure.of(**masks))
    sparse_pass._use_settling = True  # its nodes settle their active sets from the first pass
    sparse = sparse_pass(*args)
    assert dense is not None and sparse is not None
    assert np.any(np.abs(dense[0]) >= 0.4 - 1e-12)  # a bound binds: the active-set loop ran
    assert all(np.array_equal(a, b) for a, b in zip(dense, sparse, strict=True))
    with pytest.raises(ValueError, match="structure is for n=4, m=3"):
        CompiledBackwardPass(5, 3, n_nodes, codegen=False, structure=Structure.of(**masks))
    with pytest.raises(ValueError, match=r"A has shape \(5, 4, 4\), expected \(6, 4, 4\)"):
        sparse_pass(A[:5], *args[1:])  # one node short: the flat gathers would not notice


def test_the_compiled_pass_starts_from_the_last_active_set_and_any_start_gives_the_box_qp_answer():
    """The active set the last call ended with is the next call's start: the same problem again needs
    one pass. A wrong start (every control held at its upper bound) still ends at the box QPs'
    answer, and a shift beyond the horizon forgets it."""
    from locobench.controllers.ilqg_solver import CompiledBackwardPass, backward_pass

    h = np.array([[1.0, 0.9], [0.9, 1.0]])
    g = -h @ np.array([1.5, -3.0])
    zeros2 = np.zeros((1, 2, 2))
    quad = Quadratic(lx=np.zeros((2, 2)), lxx=np.zeros((2, 2, 2)), lu=g[None], luu=h[None], lux=zeros2)
    A, B = np.eye(2)[None], zeros2
    us, lower, upper = np.zeros((1, 2)), -np.ones((1, 2)), np.ones((1, 2))
    exact = backward_pass(A, B, quad, us, lower, upper, 0.0)
    fast = CompiledBackwardPass(2, 2, 1, codegen=False)
    assert fast(A, B, quad, us, lower, upper, 0.0) is not None  # three passes, from nothing held
    fast.attempts = 1
    again = fast(A, B, quad, us, lower, upper, 0.0)
    assert again is not None
    np.testing.assert_allclose(again[0], exact[0], atol=1e-9)
    fast.shift(5)  # past the horizon: nothing remembered, and one pass is not enough from nothing held
    assert fast(A, B, quad, us, lower, upper, 0.0) is None
    fast.attempts = 4
    fast._active = (np.ones((1, 2), bool), np.zeros((1, 2), bool))  # both held at their upper bounds: wrong
    wrong = fast(A, B, quad, us, lower, upper, 0.0)
    assert wrong is not None
    for a, b in zip(wrong, exact, strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)


def test_shifting_the_active_set_moves_it_to_earlier_nodes_as_the_controls_move():
    from locobench.controllers.ilqg_solver import CompiledBackwardPass

    fast = CompiledBackwardPass(2, 2, 4, codegen=False)
    held = np.zeros((4, 2), bool)
    held[2, 1] = held[3, 0] = True
    fast._active = (held, held.copy())
    fast.shift(1)  # a plan one node later: what node 2 held, node 1 holds; the last node repeats
    expected = np.zeros((4, 2), bool)
    expected[1, 1] = expected[2, 0] = expected[3, 0] = True
    np.testing.assert_array_equal(fast._active[0], expected)
    np.testing.assert_array_equal(fast._active[1], expected)
    fast.shift(0)
    np.testing.assert_array_equal(fast._active[0], expected)
    fast.forget()
    assert fast._active is None
