"""A family cell's number: the level at which a controller's success probability crosses 0.8,
with a 95 % interval, fitted over every level it ran.

The model is a logistic curve falling with the level index x (levels are ordered easiest first):

    logit p(x) = logit(0.8) + beta * (theta - x),   beta >= 0,

so theta is, by construction, where p = 0.8. It is fitted by penalised maximum likelihood over a
grid of (theta, beta): a weak normal prior on log beta (centred on a fall from 95 % to 5 % over
two levels, sd 2 in log units) keeps the fit finite where the outcomes separate perfectly (every
seed passes one level and fails the next), which is the common case. The interval is the
profile-likelihood one: every theta whose best penalised log-likelihood over beta is within
chi2(1, 0.95) / 2 = 1.92 of the maximum (a likelihood-ratio test inverted, not a bootstrap). With
5/5 at one level and 0/5 at the next, it spans about that gap; more seeds narrow it.

theta is searched one level beyond each end of the ladder. An interval that reaches the bottom
edge is a floor ("below the first level": the easiest level already fails too often); one that
reaches the top edge a ceiling ("at or above the top of the sweep").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache

import numpy as np

CRITERION = 0.8  # the success probability a level must have to count as passed
LOGIT_CRITERION = math.log(CRITERION / (1.0 - CRITERION))
CHI2_95_HALF = 1.920729410347062  # chi2 quantile (1 dof, 0.95) / 2
PRIOR_LOG_BETA = math.log(math.log(19.0))  # logit 0.95 - logit 0.05 = 2 log 19: that fall over two levels
PRIOR_SD = 2.0
THETA_STEP = 0.02  # grid resolution, in levels
BETAS = np.geomspace(0.05, 60.0, 72)  # per level: the beta grid


@dataclass(frozen=True)
class LevelCount:
    """What was run at one level: its index on the ladder and the successes of n episodes."""

    index: int
    successes: int
    n: int


@dataclass(frozen=True)
class Threshold:
    """Where p = CRITERION, in level-index units (fractional), and its 95 % interval."""

    estimate: float
    low: float
    high: float
    floor: bool  # the interval reaches below the first level
    ceiling: bool  # the interval reaches above the last level

    def straddles(self, index: int) -> bool:
        """Whether the data cannot yet say on which side of the threshold a level lies."""
        return self.low < index - 1e-9 and index + 1e-9 < self.high


@dataclass(frozen=True)
class _Grid:
    """The (theta, beta) grid of one ladder length, with each level's log p and log(1 - p) at every
    grid point: a fit is then one matrix product of the counts with these tables."""

    theta: np.ndarray  # (T,)
    n_betas: int
    log_p: np.ndarray  # (levels, T * B)
    log_q: np.ndarray
    penalty: np.ndarray  # (T * B,)

    def profile(self, k: np.ndarray, n: np.ndarray) -> np.ndarray:
        """(R, T): the best penalised log-likelihood over beta at each theta, for R count vectors
        (k, n: successes and episodes per level, shape (R, levels))."""
        ll = k @ self.log_p + (n - k) @ self.log_q - self.penalty
        return ll.reshape(len(k), len(self.theta), self.n_betas).max(axis=2)


@cache
def _grid(n_levels: int, step: float = THETA_STEP, n_betas: int = len(BETAS)) -> _Grid:
    theta = np.arange(-1.0, n_levels + 1e-9, step)
    betas = np.geomspace(BETAS[0], BETAS[-1], n_betas)
    x = np.arange(n_levels, dtype=np.float64)
    z = LOGIT_CRITERION + betas[None, :, None] * (theta[:, None, None] - x[None, None, :])  # (T, B, levels)
    # log p = -log(1 + e^-z), log(1 - p) = -log(1 + e^z), stable for large |z|
    log_p = -np.logaddexp(0.0, -z).reshape(-1, n_levels).T
    log_q = -np.logaddexp(0.0, z).reshape(-1, n_levels).T
    penalty = np.tile(0.5 * ((np.log(betas) - PRIOR_LOG_BETA) / PRIOR_SD) ** 2, len(theta))
    return _Grid(theta, n_betas, np.ascontiguousarray(log_p), np.ascontiguousarray(log_q), penalty)


def _counts(counts: list[LevelCount], n_levels: int) -> tuple[np.ndarray, np.ndarray]:
    k, n = np.zeros((1, n_levels)), np.zeros((1, n_levels))
    for c in counts:
        k[0, c.index] += c.successes
        n[0, c.index] += c.n
    return k, n


def profile(counts: list[LevelCount], n_levels: int) -> tuple[np.ndarray, np.ndarray]:
    """(theta grid, best penalised log-likelihood over beta at each theta)."""
    grid = _grid(n_levels)
    return grid.theta, grid.profile(*_counts(counts, n_levels))[0]


def fit_threshold(counts: list[LevelCount], n_levels: int) -> Threshold | None:
    """The threshold of a ladder of `n_levels` from what was run on it (None: nothing was run)."""
    counts = [c for c in counts if c.n > 0]
    if not counts:
        return None
    theta, prof = profile(counts, n_levels)
    best = prof.max()
    inside = theta[prof >= best - CHI2_95_HALF]
    top = theta[prof >= best - 1e-9]
    estimate = 0.5 * float(top.min() + top.max())  # the middle of a flat maximum
    low, high = float(inside.min()), float(inside.max())
    return Threshold(estimate, low, high, floor=bool(low <= theta[0] + 1e-9), ceiling=bool(high >= theta[-1] - 1e-9))


RESAMPLE_STEP = 0.05  # a coarser grid for the many fits of a resampling test
RESAMPLE_BETAS = 36
CHUNK = 256


def estimates(k: np.ndarray, n: np.ndarray) -> np.ndarray:
    """Point estimates (level-index units) for R count vectors at once (k, n: shape (R, levels));
    NaN where a vector holds no episode."""
    grid = _grid(k.shape[1], RESAMPLE_STEP, RESAMPLE_BETAS)
    out = np.empty(len(k))
    for start in range(0, len(k), CHUNK):
        prof = grid.profile(k[start:start + CHUNK], n[start:start + CHUNK])
        top = prof >= prof.max(axis=1, keepdims=True) - 1e-9
        first = top.argmax(axis=1)
        last = top.shape[1] - 1 - top[:, ::-1].argmax(axis=1)
        out[start:start + CHUNK] = 0.5 * (grid.theta[first] + grid.theta[last])
    out[n.sum(axis=1) == 0] = np.nan
    return out


def index_to_value(index: float, values: tuple[float, ...]) -> float:
    """A fractional level index as a physical value, linear between levels and one level's spacing
    beyond each end (ladders may run down, as stone sizes and friction do)."""
    v = np.asarray(values, dtype=np.float64)
    if len(v) == 1:
        return float(v[0])
    xs = np.arange(len(v), dtype=np.float64)
    if index < 0:
        return float(v[0] + index * (v[1] - v[0]))
    if index > len(v) - 1:
        return float(v[-1] + (index - (len(v) - 1)) * (v[-1] - v[-2]))
    return float(np.interp(index, xs, v))
