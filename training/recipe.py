"""RobotTraining: the per-robot choices of the PPO training distribution, and the default a new
robot gets (the Go1's recipe scaled to its size). A robot's module (locobench.robots) gives its own."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from locobench.envs.robots import REFERENCE_ROBOT, RobotSpec, load_robot, own_or_scaled, size_scale
from locobench.training.curriculum import TerrainCurriculum


@dataclass(frozen=True)
class RobotTraining:
    """Per-robot choices of the training distribution."""

    gait: str  # the controllers' gait (controllers/gait.py) whose schedule the gait clock follows
    command_ranges: tuple[tuple[float, float], ...]  # vx, vy, yaw rate: about the benchmark's commands
    clearance: float  # m, swing height target of the foot site
    push_dv: tuple[float, float]  # m/s, random training pushes: above the benchmark's pushes for the robot
    curriculum: TerrainCurriculum  # --task rough
    # velocity-tracking kernel width (m^2/s^2). legged_gym's 0.25 pays a standing biped 70 % of the
    # tracking reward under the sampled commands, and it learnt to stand (measured: 0.06 m in 20 s at
    # vx 0.3 after 1,400 iterations); a narrower kernel makes moving pay
    tracking_sigma: float = 0.25
    # weights of gait_contact and feet_clearance. Standing matches the biped's walk clock 60 % of the
    # time (duty 0.6), so (0.6, 0.3) paid stepping 0.24/s over standing and it shuffled (feet_clearance
    # sum 0.15 per episode, measured); the quadruped's (0.6, 0.6) is its shipped policy's. Raising its
    # feet_clearance to 1.2 did not get it up 5 cm stairs; the squared swing-height error (swing_height,
    # with crossing commands and stumbles) did. On the flat at 0.4 m/s its feet now peak at 4-5 cm
    # (front) and 8-9 cm (hind) against 3-4 and 5 cm before (foot sites, measured)
    gait_weights: tuple[float, float] = (0.6, 0.3)
    base_height: float = 0.0  # weight of the squared base-height error (RewardConfig.base_height)
    swing_height: float = 0.0  # weight (<= 0) of the squared swing-height error (RewardConfig.feet_swing_height)
    stumble: float = 0.0  # weight of feet touching risers (RewardConfig.feet_stumble)
    # the episodes a shipped policy's card reports (training/card.py), and the short look at the end
    # of `locobench train`
    card_scenarios: tuple[str, ...] = ("flat:vx=0.5",)
    check_scenario: str = "flat:vx=0.5,duration=10"


def scaled_training(spec: RobotSpec) -> RobotTraining:
    """The Go1's recipe for a robot without one: speeds by the square root of its leg length over the
    Go1's (equal Froude numbers), the swing clearance by the leg length, on the controllers' default
    gait for its legs; the reward weights and the curriculum as the Go1's."""
    from locobench.controllers.profiles import profile_for

    go1 = training_of(load_robot(REFERENCE_ROBOT))
    s = size_scale(spec)
    f = math.sqrt(s)
    vx = round(0.5 * f, 2)
    (vx_low, vx_high), (vy_low, vy_high), yaw = go1.command_ranges
    return replace(
        go1,
        gait=profile_for(spec).default_gait,
        command_ranges=((vx_low * f, vx_high * f), (vy_low * f, vy_high * f), yaw),
        clearance=go1.clearance * s,
        push_dv=(go1.push_dv[0] * f, go1.push_dv[1] * f),
        card_scenarios=(f"flat:vx={vx:g}", f"push:dv={vx:g},dir=90", f"push:dv={vx:g},dir=270"),
        check_scenario=f"flat:vx={vx:g},duration=10",
    )


def training_of(spec: RobotSpec) -> RobotTraining:
    """The robot's own recipe (its module's `training()`), else the scaled default."""
    return own_or_scaled(spec, "training", RobotTraining, scaled_training)
