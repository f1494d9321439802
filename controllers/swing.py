"""Swing-foot trajectory: lift-off to touch-down with an apex, zero velocity at both ends.

Horizontal: a smooth step s = 3u^2 - 2u^3 from start to end. Vertical: a smooth step up to the
apex over the first half and down to the end height over the second, so the foot leaves and lands
with zero vertical velocity (no stubbing, no impact from the plan itself).
"""

from __future__ import annotations

import numpy as np


def _smooth(u: float) -> tuple[float, float, float]:
    """s, ds/du, d2s/du2 of 3u^2 - 2u^3 on [0, 1]."""
    u = min(1.0, max(0.0, u))
    return 3 * u * u - 2 * u**3, 6 * u - 6 * u * u, 6 - 12 * u


def swing_point(start: np.ndarray, end: np.ndarray, apex: float, duration: float,
                t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(position, velocity, acceleration) at time t in [0, duration] of a swing from start to end
    (world, 3-D) whose highest point is `apex` above the higher of the two."""
    u = t / duration
    s, ds, dds = _smooth(u)
    (x0, y0, z_start), (x1, y1, z_end) = start.tolist(), end.tolist()  # floats: numpy costs ~1 us an op on 3-vectors
    dx, dy = x1 - x0, y1 - y0
    top = max(z_start, z_end) + apex
    if u < 0.5:
        z0, z1, w = z_start, top, 2 * u
    else:
        z0, z1, w = top, z_end, 2 * u - 1
    sz, dsz, ddsz = _smooth(w)
    vel_scale, acc_scale = ds / duration, dds / duration**2
    pos = np.array([x0 + s * dx, y0 + s * dy, z0 + sz * (z1 - z0)])
    vel = np.array([vel_scale * dx, vel_scale * dy, dsz * 2 / duration * (z1 - z0)])
    acc = np.array([acc_scale * dx, acc_scale * dy, ddsz * 4 / duration**2 * (z1 - z0)])
    return pos, vel, acc
