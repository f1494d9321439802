"""Per-robot tuning of the stepping controllers, kept by robot instead of by number of legs.

A profile holds what was found by measurement on one robot: its gait table and default gait,
per-gait settings, swing-foot gains, the MPC state weights, which `lip_dcm` scheme suits it, and
the size-dependent defaults of the stepping stack (swing height, quick-step speed, foothold
limit, late-foot reach). A robot's module gives its own (`control()` in locobench.robots); a robot
without one gets the Go1's tuning scaled to its size (`scaled_profile`), never another robot's in
silence. Pass `profile="quadruped"` to a controller to reuse a robot's tuning on purpose, or
`register_profile()` one in a running process.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from locobench.controllers.gait import GAIT_TABLES, default_table
from locobench.controllers.leg_control import SwingGains
from locobench.controllers.options import check, check_each
from locobench.controllers.footstep import DEFAULT_MAX_OFFSET
from locobench.envs.robots import REFERENCE_ROBOT, RobotSpec, load_robot, own_or_scaled, robot_part, size_scale

# what a gait's entry may set; each is overridden by the controller's own option where given
GAIT_KEYS = ("period", "duty", "stance_width", "feedback_gain", "period_per_speed", "velocity_ki",
             "quick_steps_above", "swing_height")
LIP_SCHEMES = ("dcm", "lip_zmp")


@dataclass(frozen=True)
class ControllerProfile:
    """The tuning the stepping controllers take for one robot."""

    gait_table: str  # controllers/gait.py GAIT_TABLES: the contact patterns for this robot's legs
    default_gait: str
    gaits: Mapping[str, Mapping[str, float]]  # gait name -> GAIT_KEYS settings differing from the gait table
    # per planner: roll, pitch, yaw, x, y, z, wx, wy, wz, vx, vy, vz (the MPC tracking weights)
    state_weights: Mapping[str, tuple[float, ...]]
    lip_scheme: str  # what `lip_dcm` is on this robot: "dcm" (biped walker) or "lip_zmp" (two-stage)
    swing: SwingGains = field(default_factory=SwingGains)
    swing_height: float = 0.08  # m above the higher end of the swing, for gaits that set none
    quick_steps_above: float = 0.5  # m/s, for gaits that set none (SteppingConfig.quick_steps_above)
    foothold_limit: float = DEFAULT_MAX_OFFSET  # m, foothold offset from the hip's touch-down position, per axis
    late_reach: float = 0.02  # m: a foot late for its touch-down keeps reaching this far below itself
    # m between a swing foot's foothold and its partner's foot across the body, beyond the feet's width
    crossing_margin: float = 0.02

    def __post_init__(self) -> None:
        if self.gait_table not in GAIT_TABLES:
            raise ValueError(f"profile: unknown gait_table {self.gait_table!r}; expected one of: "
                             f"{', '.join(GAIT_TABLES)}")
        table = GAIT_TABLES[self.gait_table]
        for gait in (self.default_gait, *self.gaits):
            if gait not in table:
                raise ValueError(f"profile: gait {gait!r} is not in the {self.gait_table!r} table "
                                 f"({', '.join(table)})")
        for gait, settings in self.gaits.items():
            unknown = sorted(set(settings) - set(GAIT_KEYS))
            if unknown:
                raise ValueError(f"profile: gait {gait!r} has unknown setting(s) {unknown}; expected some of: "
                                 f"{', '.join(GAIT_KEYS)}")
        for planner, weights in self.state_weights.items():
            check_each("profile", f"state_weights[{planner!r}]", weights, 12, 0.0)
        if self.lip_scheme not in LIP_SCHEMES:
            raise ValueError(f"profile: lip_scheme must be one of {LIP_SCHEMES}, got {self.lip_scheme!r}")
        check("profile", "swing_height", self.swing_height, 0.0, 0.5)
        check("profile", "quick_steps_above", self.quick_steps_above, 0.0)
        check("profile", "foothold_limit", self.foothold_limit, 0.0, 2.0)
        check("profile", "late_reach", self.late_reach, 0.0, 0.2)
        check("profile", "crossing_margin", self.crossing_margin, 0.0, 0.5)

    def gait_settings(self, gait: str) -> Mapping[str, float]:
        return self.gaits.get(gait, {})

    def weights_for(self, planner: str) -> tuple[float, ...]:
        """The state weights tuned for `planner` on this robot; a planner never tuned here is an error."""
        if planner not in self.state_weights:
            raise ValueError(f"the robot profile has no state weights for {planner!r} (it has "
                             f"{', '.join(self.state_weights) or 'none'}); give q_weights=(...) or add them to it")
        return self.state_weights[planner]


def scaled_profile(spec: RobotSpec) -> ControllerProfile:
    """The Go1's tuning for a robot without a profile, scaled to it: swing gains by its leg mass
    over the Go1's (the same swing accelerations), swing height, foothold limit and reach by its
    leg length, gait periods and the quick-step speed by the square root of that (equal Froude
    numbers). On the Go1's gait table the Go1's gait settings come along; on another (the one its
    legs fit) only the table's periods, scaled. The LIP scheme is the one its feet allow."""
    reference = load_robot(REFERENCE_ROBOT)
    go1 = robot_part(reference, "control")
    s, m = size_scale(spec), spec.leg_mass / reference.leg_mass
    f = math.sqrt(s)
    table = default_table(spec.n_legs)
    gaits: dict[str, dict[str, float]] = {}
    for name, gait in GAIT_TABLES[table].items():
        if name == "stand":
            continue
        settings = dict(go1.gait_settings(name)) if table == go1.gait_table else {}
        settings["period"] = settings.get("period", gait.period) * f
        if "swing_height" in settings:
            settings["swing_height"] *= s
        if "quick_steps_above" in settings:
            settings["quick_steps_above"] *= f
        gaits[name] = settings
    swing = go1.swing
    return ControllerProfile(
        gait_table=table,
        default_gait=go1.default_gait if table == go1.gait_table else next(iter(gaits)),
        gaits=gaits,
        state_weights=dict(go1.state_weights),
        lip_scheme="dcm" if spec.foot_type == "flat" else "lip_zmp",
        swing=SwingGains(kp=tuple(k * m for k in swing.kp), kd=tuple(k * m for k in swing.kd),
                         kp_rot=swing.kp_rot * m, kd_rot=swing.kd_rot * m),
        swing_height=min(go1.swing_height * s, 0.5),
        quick_steps_above=go1.quick_steps_above * f,
        foothold_limit=min(go1.foothold_limit * s, 2.0),
        late_reach=min(go1.late_reach * s, 0.2),
        crossing_margin=min(go1.crossing_margin * s, 0.5),
    )


_REGISTERED: dict[str, ControllerProfile] = {}


def register_profile(robot: str, profile: ControllerProfile) -> None:
    """Tuning for the robot whose RobotSpec is named `robot`, in this process (replacing its own).
    A robot used by worker processes should give it in its module instead (`control()`)."""
    if not isinstance(profile, ControllerProfile):
        raise TypeError(f"register_profile: need a ControllerProfile, got {type(profile).__name__}")
    _REGISTERED[robot] = profile


def profile_for(spec: RobotSpec, profile: str | ControllerProfile | None = None) -> ControllerProfile:
    """The profile given, or that of the robot named `profile` (reuse on purpose), else the robot's
    own: registered in this process, its module's `control()`, or the Go1's scaled to it."""
    if isinstance(profile, ControllerProfile):
        return profile
    if profile is not None:
        if not isinstance(profile, str):
            raise ValueError(f"profile must be a robot name or a ControllerProfile, got {profile!r}")
        try:
            return profile_for(load_robot(profile))
        except ValueError as exc:
            raise ValueError(f"no controller profile {profile!r}: {exc}") from exc
    if spec.name in _REGISTERED:
        return _REGISTERED[spec.name]
    return own_or_scaled(spec, "control", ControllerProfile, scaled_profile)
