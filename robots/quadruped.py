"""The Go1-class quadruped (assets/quadruped.xml): spec, controller tuning, training recipe and benchmark."""

from __future__ import annotations

from typing import TYPE_CHECKING

from locobench.assets import asset_path
from locobench.envs.robots import RobotSpec

if TYPE_CHECKING:
    from locobench.controllers.profiles import ControllerProfile
    from locobench.eval.robot_benchmark import RobotBenchmark
    from locobench.training.recipe import RobotTraining

LEGS = ("FL", "FR", "RL", "RR")


def spec() -> RobotSpec:
    """A Unitree Go1 (Playground Go1 PD gains)."""
    return RobotSpec(
        name="quadruped",
        mjcf=str(asset_path("quadruped.xml")),
        torso_body="trunk",
        joint_names=tuple(f"{leg}_{j}" for leg in LEGS for j in ("hip_abd", "hip_pitch", "knee")),
        leg_names=LEGS,
        foot_sites=tuple(f"{leg}_foot" for leg in LEGS),
        foot_geoms=tuple(f"{leg}_foot" for leg in LEGS),
        foot_type="point",
        kp=(35.0,) * 12,
        kd=(0.5,) * 12,
        action_scale=0.5,
        contact_ok_bodies=tuple(f"{leg}_calf" for leg in LEGS),
        command_ranges=((-1.0, 1.0), (-0.5, 0.5), (-1.0, 1.0)),
    )


def control() -> ControllerProfile:
    """Per-gait settings, found on this robot (options override them): pacing on one side needs
    quick steps with the feet under the body, bounding no flight phase; the footsteps use MIT's
    0.03 s velocity feedback (the capture-point gain, ~0.17 s here, made the trot sway: vel RMSE
    0.10 -> 0.07 m/s at 0.5 m/s). Trot above 0.5 m/s: quicker steps (0.5 s cycle up to 0.5 m/s,
    0.35 s at 1 m/s) and integral action on velocity (1 m/s: vel RMSE 0.156 -> 0.09 m/s); below, the
    0.5 s cycle and the integral clamped to a quarter of the command (SteppingConfig
    .slow_integral_fraction; without it nmpc walked 0.45 m/s at 0.5, with the full clamp the stairs
    climb at 0.4 m/s lost its balance). Every gait has that integral action: without it the bound,
    the pronk and the walk trailed 0.5 m/s by 11 %, 11 % and 3 % (1 m/s: 10 % for the walk).

    MPC weights: the Mini Cheetah's, with vx, vy 0.2 -> 0.5 and r 4e-5 -> 1e-5 (measured mean speed
    at 1 m/s 0.83 -> 0.89 m/s; r weights the deviation from the shared weight). NMPC: roll and
    pitch 0.25 -> 1. With 0.25 its (converged, SQP too) plan let the pitch grow to 0.35 rad while
    accelerating to 1 m/s and it fell at 0.9 s; at 1: vel RMSE 0.060 at 1 m/s, 0.072 at 0.5 m/s
    (0.053 with 0.25), seed 0, 6 s. ilqg plans the same problem in other coordinates and shares
    NMPC's weights (not tuned apart: every acceptance case held with them).

    Swing gains: MIT's (700, 700, 150) / 7 with the acceleration fed forward; a stiffer, better
    damped vertical axis halved the touch-down speed (0.59 -> 0.31 m/s median at 0.5 m/s) and kept
    the 1 m/s trot up (measured, convex_mpc)."""
    from locobench.controllers.leg_control import SwingGains
    from locobench.controllers.profiles import ControllerProfile

    return ControllerProfile(
        gait_table="quadruped",
        default_gait="trot",
        gaits={
            "trot": {"feedback_gain": 0.03, "period_per_speed": 0.3, "velocity_ki": 1.0},
            "walk": {"feedback_gain": 0.03, "velocity_ki": 1.0},
            "pace": {"period": 0.3, "stance_width": 0.3, "feedback_gain": 0.03, "velocity_ki": 1.0},
            "bound": {"period": 0.3, "duty": 0.5, "feedback_gain": 0.03, "velocity_ki": 1.0},
            # 0.4 duty (flights of 0.24 s) fell
            "pronk": {"period": 0.3, "duty": 0.6, "feedback_gain": 0.03, "velocity_ki": 1.0},
        },
        state_weights={"convex_mpc": (0.25, 0.25, 10.0, 2.0, 2.0, 50.0, 0.0, 0.0, 0.3, 0.5, 0.5, 0.1),
                       **dict.fromkeys(("nmpc", "ilqg"),
                                       (1.0, 1.0, 10.0, 2.0, 2.0, 50.0, 0.0, 0.0, 0.3, 0.5, 0.5, 0.1))},
        lip_scheme="lip_zmp",
        swing=SwingGains(kp=(700.0, 700.0, 400.0), kd=(10.0, 10.0, 15.0)),
        swing_height=0.08,
        quick_steps_above=0.5,
        foothold_limit=0.3,
        late_reach=0.02,
    )


def training() -> RobotTraining:
    """The trot's gait clock, commands about the benchmark's, pushes above its 0.5 m/s cases, and
    stairs crossed head-on (see RobotTraining for the reward weights' reasons)."""
    from locobench.training.curriculum import TerrainCurriculum
    from locobench.training.recipe import RobotTraining

    return RobotTraining(
        gait="trot", command_ranges=((-0.5, 1.0), (-0.3, 0.3), (-0.8, 0.8)), clearance=0.12, push_dv=(0.1, 0.7),
        curriculum=TerrainCurriculum(crossing_types=("stairs_up", "stairs_down")), tracking_sigma=0.15,
        gait_weights=(0.6, 0.6), swing_height=-30.0, stumble=-1.0,
        card_scenarios=("flat:vx=0.5", "push:dv=0.5,dir=0", "push:dv=0.5,dir=90", "push:dv=0.5,dir=180",
                        "push:dv=0.5,dir=270", "terrain:type=rough,amp=0.02", "terrain:type=slope,deg=10",
                        "terrain:type=stairs_up,rise=0.05"),
        check_scenario="flat:vx=0.5,duration=10",
    )


def benchmark() -> RobotBenchmark:
    """The trot's 0.5 s cycle; pushes at 0.3 m/s, crossings at 0.4 m/s, mismatch walks at 0.5 m/s.
    A Go1's legs are ~0.42 m: stairs or a hidden step beyond ~60 % of the leg are a climb, not a
    step; rough ground beyond 0.15 m is rubble; a gap beyond about a body length cannot be stepped
    over (gaps, and the gaps between stepping stones)."""
    from locobench.eval.robot_benchmark import RobotBenchmark

    return RobotBenchmark(gait_cycle_s=0.5, push_vx=0.3, terrain_vx=0.4, mismatch_vx=0.5, stair_tread=0.30,
                          terrain_highs={"deg": 45.0, "rise": 0.25, "amp": 0.15, "height": 0.25, "width": 0.8,
                                         "gap": 0.8, "mu": 2.0})
