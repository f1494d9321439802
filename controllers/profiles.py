"""Per-robot tuning of the stepping controllers, kept by robot name instead of by number of legs.

A profile holds what was found by measurement on one robot: its default gait and per-gait
settings, swing-foot gains, the MPC state weights and which `lip_dcm` scheme suits it. A robot
without a profile gets a clear error, never another robot's tuning in silence: pass
`profile="quadruped"` to a controller to reuse one on purpose (a heavier copy of the Go1, say), or
`register_profile()` a new one.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from locobench.controllers.leg_control import SwingGains
from locobench.controllers.options import check_each
from locobench.envs.robots import RobotSpec

# what a gait's entry may set; each is overridden by the controller's own option where given
GAIT_KEYS = ("period", "duty", "stance_width", "feedback_gain", "period_per_speed", "velocity_ki",
             "quick_steps_above", "swing_height")
LIP_SCHEMES = ("dcm", "lip_zmp")


@dataclass(frozen=True)
class ControllerProfile:
    """The tuning the stepping controllers take for one robot."""

    default_gait: str
    gaits: Mapping[str, Mapping[str, float]]  # gait name -> GAIT_KEYS settings differing from the gait table
    # per planner: roll, pitch, yaw, x, y, z, wx, wy, wz, vx, vy, vz (the MPC tracking weights)
    state_weights: Mapping[str, tuple[float, ...]]
    lip_scheme: str  # what `lip_dcm` is on this robot: "dcm" (biped walker) or "lip_zmp" (two-stage)
    swing: SwingGains = field(default_factory=SwingGains)

    def __post_init__(self) -> None:
        for gait, settings in self.gaits.items():
            unknown = sorted(set(settings) - set(GAIT_KEYS))
            if unknown:
                raise ValueError(f"profile: gait {gait!r} has unknown setting(s) {unknown}; expected some of: "
                                 f"{', '.join(GAIT_KEYS)}")
        for planner, weights in self.state_weights.items():
            check_each("profile", f"state_weights[{planner!r}]", weights, 12, 0.0)
        if self.lip_scheme not in LIP_SCHEMES:
            raise ValueError(f"profile: lip_scheme must be one of {LIP_SCHEMES}, got {self.lip_scheme!r}")

    def gait_settings(self, gait: str) -> Mapping[str, float]:
        return self.gaits.get(gait, {})

    def weights_for(self, planner: str) -> tuple[float, ...]:
        """The state weights tuned for `planner` on this robot; a planner never tuned here is an error."""
        if planner not in self.state_weights:
            raise ValueError(f"the robot profile has no state weights for {planner!r} (it has "
                             f"{', '.join(self.state_weights) or 'none'}); give q_weights=(...) or add them to it")
        return self.state_weights[planner]


# The Go1-class quadruped. Per-gait settings (found on it; options override them): pacing on one
# side needs quick steps with the feet under the body, bounding no flight phase; the footsteps use
# MIT's 0.03 s velocity feedback (the capture-point gain, ~0.17 s here, made the trot sway: vel RMSE
# 0.10 -> 0.07 m/s at 0.5 m/s). Trot above 0.5 m/s: quicker steps (0.5 s cycle up to 0.5 m/s,
# 0.35 s at 1 m/s) and integral action on velocity (1 m/s: vel RMSE 0.156 -> 0.09 m/s); below, the
# 0.5 s cycle and the integral clamped to a quarter of the command (SteppingConfig
# .slow_integral_fraction; without it nmpc walked 0.45 m/s at 0.5, with the full clamp the stairs
# climb at 0.4 m/s lost its balance). Every gait has that integral action: without it the bound,
# the pronk and the walk trailed 0.5 m/s by 11 %, 11 % and 3 % (1 m/s: 10 % for the walk). MPC
# weights: the Mini Cheetah's, with vx, vy 0.2 -> 0.5 and r 4e-5 -> 1e-5 (measured mean speed at
# 1 m/s 0.83 -> 0.89 m/s; r weights the deviation from the shared weight).
# NMPC: roll and pitch 0.25 -> 1. With 0.25 its (converged, SQP too) plan let the pitch grow to
# 0.35 rad while accelerating to 1 m/s and it fell at 0.9 s; at 1: vel RMSE 0.060 at 1 m/s, 0.072
# at 0.5 m/s (0.053 with 0.25), seed 0, 6 s. ilqg plans the same problem in other coordinates and
# shares NMPC's weights (not tuned apart: every Done-when case held with them).
QUADRUPED = ControllerProfile(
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
                   **dict.fromkeys(("nmpc", "ilqg"), (1.0, 1.0, 10.0, 2.0, 2.0, 50.0, 0.0, 0.0, 0.3, 0.5, 0.5, 0.1))},
    lip_scheme="lip_zmp",
)

# The G1-class biped. Walk: 0.6 s cycles and velocity integral action at every speed (0.3 m/s: vel
# RMSE 0.116 -> 0.089 m/s over 30 s, and the 0.3 m/s sideways push is survived). With its 0.3 m
# shank, 8 cm swings put the hip roll and knee on their speed limits 5 % of the time and the vx 0.3
# RMSE at 0.126; 5 cm swings: 0.087 and 0 % (measured). Swing gains: the heavier legs (7.2 kg
# each) lagged their swing at 400 N/m and reached planned touch-down 2-4 cm in the air; at
# 1500 N/m, 40 N s/m they land on time. MPC roll weight: it rolled 0.3 rad stepping out of a
# 0.3 m/s sideways push with 0.25 and fell; at 1 it passes that push, 0.35 m/s and the walking
# cases (2 and 4 fail some, measured).
BIPED = ControllerProfile(
    default_gait="walk",
    gaits={"walk": {"period": 0.6, "velocity_ki": 0.5, "quick_steps_above": 0.0, "swing_height": 0.05}},
    state_weights={planner: (1.0, 1.0, 10.0, 2.0, 2.0, 50.0, 0.0, 0.0, 0.3, 0.5, 0.5, 0.1)
                   for planner in ("convex_mpc", "nmpc", "ilqg")},
    lip_scheme="dcm",
    swing=SwingGains(kp=(1500.0, 1500.0, 1500.0), kd=(40.0, 40.0, 40.0)),
)

# The Go2 walks, turns and takes pushes on the Go1's tuning: the controllers read its mass,
# inertia and legs from the spec (convex_mpc, nmpc and ilqg at 0.5 m/s and a 0.5 m/s sideways push
# with no change, measured on Menagerie's model).
PROFILES: dict[str, ControllerProfile] = {"quadruped": QUADRUPED, "biped": BIPED, "go2": QUADRUPED}


def register_profile(robot: str, profile: ControllerProfile) -> None:
    """Tuning for the robot whose RobotSpec is named `robot` (replacing any before it)."""
    if not isinstance(profile, ControllerProfile):
        raise TypeError(f"register_profile: need a ControllerProfile, got {type(profile).__name__}")
    PROFILES[robot] = profile


def profile_for(spec: RobotSpec, profile: str | ControllerProfile | None = None) -> ControllerProfile:
    """The profile named (or given), else the one registered under the spec's name."""
    if isinstance(profile, ControllerProfile):
        return profile
    name = spec.name if profile is None else profile
    if not isinstance(name, str) or name not in PROFILES:
        given = f"profile {profile!r}" if profile is not None else f"robot {spec.name!r}"
        raise ValueError(f"no controller profile for {given}; known: {', '.join(PROFILES)}. Reuse one with "
                         f"profile=NAME (e.g. convex_mpc:profile=quadruped) or register_profile(name, ...)")
    return PROFILES[name]
