"""One OSQP problem of fixed sparsity, set up on the first solve and updated in place after.

Every QP of the model-based controllers (convex MPC's force QP, the wrench QP, step adjustment, the
ZMP plan) keeps its matrix pattern and changes only values, q and bounds between solves: this is
the setup / update / warm start / status check they all need, written once.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sparse

OSQP_OK = (1, 2)  # solved, solved inaccurate


def upper_triangle_csc(n: int) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of every entry of an n x n upper triangle in CSC order (by column, then row):
    the fixed pattern of a dense Hessian whose values change every solve."""
    rows, cols = np.triu_indices(n)
    order = np.lexsort((rows, cols))
    return rows[order], cols[order]


@dataclass
class OSQPSolution:
    x: np.ndarray
    y: np.ndarray
    ok: bool  # solved (or solved inaccurate) with a finite solution; a failure is counted by the caller
    iterations: int


class OSQPWorkspace:
    """`build(a_values, p_values) -> (P, A)` makes the sparse matrices for the first solve; later
    solves pass the new values in the same (CSC) order, P's only where P changes."""

    def __init__(self, build: Callable[[np.ndarray, np.ndarray | None], tuple[sparse.csc_matrix, sparse.csc_matrix]],
                 **settings):
        self._build = build
        self._settings = {"verbose": False, **settings}
        self._solver: osqp.OSQP | None = None
        self._failed = False

    def solve(self, q: np.ndarray, lower: np.ndarray, upper: np.ndarray, a_values: np.ndarray,
              p_values: np.ndarray | None = None,
              warm: tuple[np.ndarray, np.ndarray] | None = None) -> OSQPSolution:
        if not _valid(q, lower, upper, a_values, p_values):
            # OSQP would reject the data, and its Python interface ignores that: osqp 1.1 prints "Problem
            # data validation" and solves the previous q and bounds with the new matrices. A failure here.
            self._failed = True
            return OSQPSolution(np.zeros(len(q)), np.zeros(len(lower)), False, 0)
        if self._solver is None:
            p, a = self._build(a_values, p_values)
            self._solver = osqp.OSQP()
            self._solver.setup(p, q, a, lower, upper, **self._settings)
            if warm is not None:  # a first guess of the solution
                self._solver.warm_start(x=warm[0], y=warm[1])
        else:
            update = {"Ax": a_values, "q": q, "l": lower, "u": upper}
            if p_values is not None:
                update["Px"] = p_values
            self._solver.update(**update)
            if warm is not None:
                self._solver.warm_start(x=warm[0], y=warm[1])
            elif self._failed:  # OSQP would start from the failed iterate (maybe not finite): from zero
                self._solver.warm_start(x=np.zeros(len(q)), y=np.zeros(len(lower)))
        res = self._solver.solve(raise_error=False)
        ok = res.info.status_val in OSQP_OK and bool(np.all(np.isfinite(res.x)))
        self._failed = not ok
        return OSQPSolution(res.x, res.y, ok, int(res.info.iter))


def _valid(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, a_values: np.ndarray,
           p_values: np.ndarray | None) -> bool:
    """What OSQP validates of an update: finite costs and matrix values, bounds that are numbers with
    lower <= upper (infinite bounds are allowed)."""
    return bool(np.isfinite(q).all() and np.isfinite(a_values).all()
                and (p_values is None or np.isfinite(p_values).all())
                and not (np.isnan(lower).any() or np.isnan(upper).any()) and (lower <= upper).all())
