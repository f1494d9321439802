"""iLQG (controllers/ilqg_solver.py) on a problem of your own: swing a torque-limited pendulum up.

The solver takes any TrajectoryProblem; StepProblem builds one from a step function, its
Jacobians and a cost with its derivatives. 3 N m cannot hold the pendulum level against 9.81 N m of
gravity, so the plan has to pump, with the torque limit binding.
"""

import numpy as np
from locobench.controllers.ilqg_solver import ILQGSettings, Quadratic, StepProblem, ilqg

N, DT, LIMIT = 100, 0.05, 3.0
TARGET = np.array([np.pi, 0.0])  # upright, at rest (theta = 0 hangs down)
Q, R, QF = np.diag([0.1, 0.01]), np.array([[0.01]]), np.diag([100.0, 10.0])


def step(x, u):
    return np.array([x[0] + DT * x[1], x[1] + DT * (-9.81 * np.sin(x[0]) + u[0])])


def jacobians(x, u):
    return np.array([[1.0, DT], [-DT * 9.81 * np.cos(x[0]), 1.0]]), np.array([[0.0], [DT]])


def quadratize(xs, us):
    """Derivatives of sum (x - x*)'Q(x - x*) + u'Ru + (x_N - x*)'Q_f(x_N - x*) along a trajectory."""
    lxx = np.broadcast_to(2 * Q, (N + 1, 2, 2)).copy()
    lxx[-1] = 2 * QF
    return Quadratic(lx=np.einsum("tij,tj->ti", lxx, xs - TARGET), lxx=lxx, lu=2 * us @ R,
                     luu=np.broadcast_to(2 * R, (N, 1, 1)).copy(), lux=np.zeros((N, 1, 2)))


problem = StepProblem(step, jacobians,
                      running=lambda x, u: (x - TARGET) @ Q @ (x - TARGET) + u @ R @ u,
                      terminal=lambda x: (x - TARGET) @ QF @ (x - TARGET),
                      quadratize_fn=quadratize, lower=np.full((N, 1), -LIMIT), upper=np.full((N, 1), LIMIT))
result = ilqg(problem, x0=np.zeros(2), us=np.full((N, 1), 0.1), settings=ILQGSettings(max_iterations=100))
print(f"{result.iterations} iterations, converged: {result.converged}; cost {result.costs[0]:.1f} -> {result.cost:.2f}")
print(f"final angle {result.xs[-1, 0]:.3f} rad (target {np.pi:.3f}), largest torque {np.abs(result.us).max():.2f} N m")
off_limit = np.flatnonzero(np.abs(result.us[:, 0]) < LIMIT - 1e-6)  # at its limit a control has no gains
if len(off_limit):
    t = int(off_limit[0])
    print(f"first node with the torque off its limit: {t}, its feedback gains {result.K[t].ravel().round(2)}")
