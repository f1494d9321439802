"""ilqg's trajectory problem as one nonlinear program, for IPOPT: the bounding seed's SQP comparison.

The same transcription as ilqg's (controllers/ilqg.py): the centroidal model's RK4 step per node,
the box coordinates v of the foot inputs with their bounds, the same cost. Multiple shooting: the
states x_1..x_N are variables too, tied by the dynamics as equality constraints, so IPOPT solves
the problem to convergence where iLQG takes a few iterations of its own. Built once per robot and
horizon; everything that changes per plan (x_0, the reference, the heuristic forces, the feet, the
bounds) is a parameter or a bound.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass
class NLPSolution:
    xs: np.ndarray  # (N + 1, n)
    vs: np.ndarray  # (N, m)
    cost: float
    iterations: int
    ok: bool  # IPOPT reports success (or an acceptable level)
    status: str
    solve_ms: float


class CentroidalNLP:
    """min sum_{k>=1} |x_k - x_ref_k|^2_W + r |g(w_k) - u_ref_k|^2 + |w_k|^2_ratio over x_1..x_N, w_0..w_{N-1},
    s.t. x_{k+1} = step(x_k, w_k, g(w_k), feet_k, land_k, dt), lower <= w <= upper. `step` is ilqg's
    node step (PlanFunctions.step: with footholds, x carries the feet's offsets and w their deltas)
    and `forces(w, yaw)` the foot forces g(w)."""

    def __init__(self, step: ca.Function, forces, n_feet: int, n_control: int, horizon: int, weights: np.ndarray,
                 r_weight: float, tol: float = 1e-8, max_iter: int = 500):
        n, m, h = len(weights), n_control, horizon
        self.n, self.m, self.horizon = n, m, h
        xs, vs = ca.SX.sym("x", n, h), ca.SX.sym("v", m, h)  # x_1..x_N and w_0..w_{N-1}
        feet, yaw = ca.SX.sym("feet", 3 * n_feet, h), ca.SX.sym("yaw", n_feet, h)
        n_u = forces(vs[:, 0], yaw[:, 0]).shape[0]
        x0, x_ref, u_ref = ca.SX.sym("x0", n), ca.SX.sym("x_ref", n, h), ca.SX.sym("u_ref", n_u, h)
        land, ratio, dt = ca.SX.sym("land", n_feet, h), ca.SX.sym("ratio", m, h), ca.SX.sym("dt")
        w = ca.DM(np.asarray(weights, dtype=np.float64))
        cost, gaps = 0, []
        prev = x0
        for k in range(h):
            u = forces(vs[:, k], yaw[:, k])
            gaps.append(xs[:, k] - step(prev, vs[:, k], u, feet[:, k], land[:, k], dt))
            dx = xs[:, k] - x_ref[:, k]
            du = u - u_ref[:, k]
            cost += ca.dot(w * dx, dx) + r_weight * ca.dot(du, du) + ca.dot(ratio[:, k] * vs[:, k], vs[:, k])
            prev = xs[:, k]
        z = ca.vertcat(ca.vec(xs), ca.vec(vs))
        p = ca.vertcat(x0, ca.vec(x_ref), ca.vec(u_ref), ca.vec(feet), ca.vec(yaw), ca.vec(land), ca.vec(ratio), dt)
        opts = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0, "ipopt.tol": tol,
                "ipopt.max_iter": max_iter, "ipopt.hessian_approximation": "exact"}
        self._solver = ca.nlpsol("centroidal_nlp", "ipopt", {"x": z, "f": cost, "g": ca.vertcat(*gaps), "p": p}, opts)
        self._cost = ca.Function("cost", [z, p], [cost])

    def solve(self, x0: np.ndarray, x_ref: np.ndarray, u_ref: np.ndarray, feet: np.ndarray, yaw: np.ndarray,
              land: np.ndarray, ratio: np.ndarray, dt: float, lower: np.ndarray, upper: np.ndarray,
              guess: tuple[np.ndarray, np.ndarray]) -> NLPSolution:
        """x_ref (N, n) for x_1..x_N; u_ref (N, n_u); ratio, lower, upper (N, m); feet (3 n_feet, N);
        yaw and land (n_feet, N); guess (x_1..x_N (N, n), w (N, m))."""
        n, h = self.n, self.horizon
        p = np.concatenate([x0, x_ref.ravel(), u_ref.ravel(), feet.T.ravel(), yaw.T.ravel(), land.T.ravel(),
                            ratio.ravel(), [dt]])
        z0 = np.concatenate([guess[0].ravel(), np.clip(guess[1], lower, upper).ravel()])
        free = np.full(n * h, np.inf)
        t0 = time.perf_counter()
        out = self._solver(x0=z0, p=p, lbg=0.0, ubg=0.0, lbx=np.concatenate([-free, lower.ravel()]),
                           ubx=np.concatenate([free, upper.ravel()]))
        ms = (time.perf_counter() - t0) * 1e3
        stats = self._solver.stats()
        z = out["x"].full().ravel()
        xs = np.vstack([x0, z[: n * h].reshape(h, n)])
        vs = z[n * h :].reshape(h, self.m)
        ok = bool(stats["success"]) or stats["return_status"] == "Solved_To_Acceptable_Level"
        return NLPSolution(xs, vs, float(out["f"]), int(stats["iter_count"]), ok, str(stats["return_status"]), ms)
