"""The G1-class biped (assets/biped.xml): spec, controller tuning, training recipe and benchmark."""

from __future__ import annotations

from typing import TYPE_CHECKING

from locobench.assets import asset_path
from locobench.envs.robots import RobotSpec

if TYPE_CHECKING:
    from locobench.controllers.profiles import ControllerProfile
    from locobench.eval.robot_benchmark import RobotBenchmark
    from locobench.training.recipe import RobotTraining

LEGS = ("L", "R")
JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
# a G1-class biped's first stair is 1 cm (nobody climbed the shared ladder's 3 cm first step, so it
# ranked nothing)
STAIRS = (0.01, 0.02, 0.03, 0.05, 0.08, 0.10, 0.12, 0.15)


def spec() -> RobotSpec:
    """A flat-footed 12-DoF biped on a Unitree G1's legs."""
    return RobotSpec(
        name="biped",
        mjcf=str(asset_path("biped.xml")),
        torso_body="pelvis",
        joint_names=tuple(f"{leg}_{j}" for leg in LEGS for j in JOINTS),
        leg_names=LEGS,
        foot_sites=tuple(f"{leg}_foot" for leg in LEGS),
        foot_geoms=tuple(f"{leg}_foot" for leg in LEGS),
        foot_type="flat",
        kp=(100.0, 100.0, 100.0, 150.0, 40.0, 40.0) * 2,
        kd=(2.0, 2.0, 2.0, 4.0, 2.0, 2.0) * 2,
        # actions are clipped to [-1, 1]: with 0.25 rad the knee could not bend enough to lift a
        # foot and PPO learnt to shuffle in place (feet_clearance ~0, measured)
        action_scale=0.5,
        command_ranges=((-0.5, 0.8), (-0.3, 0.3), (-0.8, 0.8)),
        command_limits=((-1.0, 2.0), (-0.5, 0.5), (-1.5, 1.5)),
    )


def control() -> ControllerProfile:
    """Walk: 0.6 s cycles and velocity integral action at every speed (0.3 m/s: vel RMSE 0.116 ->
    0.089 m/s over 30 s, and the 0.3 m/s sideways push is survived). With its 0.3 m shank, 8 cm
    swings put the hip roll and knee on their speed limits 5 % of the time and the vx 0.3 RMSE at
    0.126; 5 cm swings: 0.087 and 0 % (measured). Swing gains: the heavier legs (7.2 kg each) lagged
    their swing at 400 N/m and reached planned touch-down 2-4 cm in the air; at 1500 N/m, 40 N s/m
    they land on time. MPC roll weight: it rolled 0.3 rad stepping out of a 0.3 m/s sideways push
    with 0.25 and fell; at 1 it passes that push, 0.35 m/s and the walking cases (2 and 4 fail some,
    measured)."""
    from locobench.controllers.leg_control import SwingGains
    from locobench.controllers.profiles import ControllerProfile

    return ControllerProfile(
        gait_table="biped",
        default_gait="walk",
        gaits={"walk": {"period": 0.6, "velocity_ki": 0.5, "quick_steps_above": 0.0, "swing_height": 0.05}},
        state_weights={planner: (1.0, 1.0, 10.0, 2.0, 2.0, 50.0, 0.0, 0.0, 0.3, 0.5, 0.5, 0.1)
                       for planner in ("convex_mpc", "nmpc", "ilqg")},
        lip_scheme="dcm",
        swing=SwingGains(kp=(1500.0, 1500.0, 1500.0), kd=(40.0, 40.0, 40.0)),
        swing_height=0.08,
        quick_steps_above=0.5,
        foothold_limit=0.3,
        late_reach=0.02,
    )


def training() -> RobotTraining:
    """The walk's gait clock; narrower commands and pushes than the quadruped's, and a curriculum
    of small steps (see RobotTraining for the reward weights' reasons)."""
    from locobench.training.curriculum import TerrainCurriculum
    from locobench.training.recipe import RobotTraining

    return RobotTraining(
        gait="walk", command_ranges=((-0.3, 0.6), (-0.2, 0.2), (-0.5, 0.5)), clearance=0.10, push_dv=(0.1, 0.4),
        curriculum=TerrainCurriculum(size_min=(0.0, 0.01, 2.0, 0.02, 0.02), size_max=(0.0, 0.03, 8.0, 0.05, 0.04)),
        tracking_sigma=0.10, gait_weights=(1.5, 1.0),
        card_scenarios=("flat:vx=0.3", "flat:vx=0", "push:dv=0.3,dir=90", "push:dv=0.3,dir=270"),
        check_scenario="flat:vx=0.3,duration=10",
    )


def benchmark() -> RobotBenchmark:
    """Two steps a 0.6 s cycle; pushes at 0.2 m/s, crossings at 0.25 m/s, mismatch walks at 0.3 m/s.
    A G1's legs are ~0.8 m: stairs or a hidden step beyond ~40 % of the leg are a climb; gaps and
    stone gaps up to 1 m."""
    from locobench.eval.robot_benchmark import RobotBenchmark

    return RobotBenchmark(gait_cycle_s=0.6, push_vx=0.2, terrain_vx=0.25, mismatch_vx=0.3, stair_tread=0.35,
                          terrain_highs={"deg": 45.0, "rise": 0.30, "amp": 0.15, "height": 0.30, "width": 1.0,
                                         "gap": 1.0, "mu": 2.0},
                          ladders={"stairs_up": STAIRS, "stairs_down": STAIRS})
