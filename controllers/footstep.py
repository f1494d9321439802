"""Footstep planner: Raibert heuristic + capture-point velocity feedback + centrifugal term.

Foothold (world xy) for a leg that touches down after `t_swing_left` and then stands for
`t_stance`, as in the MIT Cheetah controllers (REFERENCES.md):

    p = hip(t_touchdown) + t_stance/2 * v + k (v - v_des) + (z / (2 g)) v x w_des,

with the hip position predicted from the commanded velocity and yaw rate, k = sqrt(z / g) (the
capture-point gain) unless given, and the offset from the hip clamped to the leg's reach.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from locobench.controllers.options import check
from locobench.controllers.srb import GRAVITY, rot_z

DEFAULT_MAX_OFFSET = 0.3  # m, the Go1's foothold clamp: ControllerProfile's default, and where no profile is given


@dataclass(frozen=True)
class FootstepConfig:
    feedback_gain: float | None = None  # s; None: capture point sqrt(z / g)
    # m, foothold offset from the hip's touch-down position (xy), per axis; None: the robot profile's
    max_offset: float | None = None

    def __post_init__(self) -> None:
        check("footstep", "feedback_gain", self.feedback_gain, 0.0, 2.0, optional=True)
        check("footstep", "max_offset", self.max_offset, 0.0, 2.0, optional=True)


def predicted_hip(hip_body: np.ndarray, base_pos: np.ndarray, yaw: float, v_des_world: np.ndarray,
                  yaw_rate_des: float, t_swing_left: float, t_stance: float) -> np.ndarray:
    """Where the hip (xy, world) will be at touch-down, moving at the commanded velocity, turned by
    the commanded yaw rate up to the middle of the coming stance (MIT's yaw correction)."""
    yaw_mid_stance = yaw + yaw_rate_des * (t_swing_left + 0.5 * t_stance)
    return base_pos[:2] + v_des_world[:2] * t_swing_left + (rot_z(yaw_mid_stance) @ hip_body)[:2]


def plan_foothold(hip_at_touchdown: np.ndarray, v_world: np.ndarray, v_des_world: np.ndarray,
                  yaw_rate_des: float, height: float, t_stance: float,
                  cfg: FootstepConfig = FootstepConfig()) -> np.ndarray:
    """(x, y) foothold: hip + Raibert + velocity feedback + centrifugal, clamped around the hip."""
    k = math.sqrt(height / GRAVITY) if cfg.feedback_gain is None else cfg.feedback_gain
    # per axis in floats (the same operations as on 2-vectors, at a fraction of numpy's per-call cost)
    (vx, vy), (dx, dy) = np.asarray(v_world[:2], float).tolist(), np.asarray(v_des_world[:2], float).tolist()
    half_stance, lever = 0.5 * t_stance, 0.5 * height / GRAVITY
    limit = DEFAULT_MAX_OFFSET if cfg.max_offset is None else cfg.max_offset
    ox = half_stance * vx + k * (vx - dx) + lever * (vy * yaw_rate_des)
    oy = half_stance * vy + k * (vy - dy) + lever * (-vx * yaw_rate_des)
    hx, hy = np.asarray(hip_at_touchdown[:2], float).tolist()
    return np.array([hx + min(max(ox, -limit), limit), hy + min(max(oy, -limit), limit)])
