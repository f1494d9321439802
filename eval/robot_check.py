"""`locobench robot check`: whether a robot's MJCF and spec are sound before anything is scored.

Each finding here is a mistake that passed silently once, measured on a real conversion (Menagerie's
Go2): a leg order that turned a trot into a pace, a `home` with the feet in the floor, foot geoms
whose own contact settings replaced the scenario's ground friction, and a `dcmotor` default
inherited from a parent class that compiled to another motor than the class names. Errors make
the check fail; warnings name what a benchmark would quietly get wrong.
"""

from __future__ import annotations

import copy
import dataclasses
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np
from locobench.envs.metering import MeterSummary
from locobench.envs.motors import VMAX, K, R
from locobench.envs.robots import RobotSpec
from locobench.envs.terrain import TERRAIN_PRIORITY

FOOT_IN_FLOOR_M = 0.002  # a foot this far below z = 0 at `home` starts the episode in the ground
FOOT_ABOVE_FLOOR_M = 0.005  # ... and this far above it drops the robot at reset
SPEED_TOLERANCE = 0.01  # relative: a compiled no-load speed this far from the MJCF's `nominal`
REACH_SAMPLES = 1000  # joint configurations drawn to see whether two legs can meet
REACH_FRACTION = 0.01  # legs that interpenetrate in this share of the samples can reach each other


@dataclass
class RobotCheck:
    """What the check found: facts to print, errors (the robot is not usable) and warnings."""

    facts: list[tuple[str, str]] = field(default_factory=list)
    errors: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return not self.errors


DROP_HEIGHT_M = 0.05


def drop_test(spec: RobotSpec, height: float = DROP_HEIGHT_M, duration_s: float = 1.0) -> MeterSummary:
    """The robot released `height` above flat ground at `home`, its motors holding the home pose:
    what the landing does to the contact (per foot the peak normal force over the robot's weight
    and the touch-down impulse; penetration; touch-downs counted from the release)."""
    from locobench.envs.locomotion_env import LocomotionEnv

    env = LocomotionEnv(robot=spec, action_mode="motor", measure_energy=True, max_episode_s=duration_s + 1.0)
    env.reset(seed=0)
    slot = env.core.slots[0]
    slot.data.qpos[2] += height
    mujoco.mj_forward(slot.model, slot.data)
    slot.meter = dataclasses.replace(slot.meter, settle_s=0.0)
    for _ in range(round(duration_s / env.config.control_dt)):
        env.hold()
    summary = env.contact_metrics()
    env.close()
    return summary


def check_robot(spec: RobotSpec, seed: int = 0) -> RobotCheck:
    """Every static check of the robot (no episode is run; the CLI adds smoke episodes)."""
    out = RobotCheck()
    try:
        model = spec.model
    except (ValueError, FileNotFoundError) as exc:  # the spec's own validation: names, motors, keyframe
        out.errors.append(str(exc))
        return out
    _facts(spec, model, out)
    _feet_at_ground(spec, model, out)
    _leg_order(spec, out)
    _foot_contact_settings(spec, model, out)
    _keyframe_ctrl(spec, model, out)
    _motor_speeds(spec, model, out)
    _legs_collide(spec, model, out, seed)
    drop = drop_test(spec)
    peak = ", ".join(f"{f:.1f}" for f in drop.peak_force_bw)
    impulse = "–" if drop.touchdown_impulse_median is None else f"{drop.touchdown_impulse_median:.2f} N s"
    out.facts.append((f"{100 * DROP_HEIGHT_M:.0f} cm drop", f"{drop.touchdown_count} touch-downs; peak normal force "
                      f"per foot {peak} x weight; touch-down impulse (median, first 20 ms) {impulse}; "
                      f"penetration max {drop.penetration_max_mm:.1f} mm"))
    return out


def _facts(spec: RobotSpec, model: mujoco.MjModel, out: RobotCheck) -> None:
    mass = spec.total_mass
    leg_mass = [float(model.body_mass[list(b)].sum()) for b in spec.leg_bodies]
    inertia = np.diag(spec.composite_inertia_home)
    out.facts += [
        ("MJCF", spec.mjcf),
        ("mass", f"{mass:.2f} kg; legs {sum(leg_mass):.2f} kg ({100 * sum(leg_mass) / mass:.0f} %), "
                 f"each {', '.join(f'{m:.2f}' for m in leg_mass)} kg"),
        ("inertia at home", f"Ixx {inertia[0]:.4f}, Iyy {inertia[1]:.4f}, Izz {inertia[2]:.4f} kg m^2 (about the CoM)"),
        ("home height", f"{spec.nominal_height:.3f} m (base above the ground)"),
        ("leg order", ", ".join(f"{name} hip ({p[0]:+.3f}, {p[1]:+.3f}) m"
                                for name, p in zip(spec.leg_names, spec.hip_pos, strict=True))),
    ]
    g = model.actuator_gainprm[spec.actuator_idx]
    limit = spec.torque_limit
    full_to = np.maximum(g[:, VMAX] - limit * g[:, R] / g[:, K], 0.0) / g[:, K]  # where the voltage line meets it
    k = spec.n_joints // spec.n_legs
    for j in range(k):  # the first leg's joints: the others have the same motors in every shipped robot
        flat = f" up to {full_to[j]:.1f} rad/s" if full_to[j] > 0.01 else " at rest"
        out.facts.append((f"motor {spec.joint_names[j]}",
                          f"{limit[j]:.2f} N m{flat}, falling linearly to 0 at the no-load {spec.speed_limit[j]:.2f} "
                          f"rad/s; range {spec.joint_range[j, 0]:+.2f} .. {spec.joint_range[j, 1]:+.2f} rad"))


def _lowest_point(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> float:
    """The lowest world z of a geom (its shape, posed)."""
    kind, size = model.geom_type[geom], model.geom_size[geom]
    pos, rot = data.geom_xpos[geom], data.geom_xmat[geom].reshape(3, 3)
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(pos[2] - size[0])
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return float(pos[2] - np.abs(rot[2]) @ size)
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return float(pos[2] - abs(rot[2, 2]) * size[1] - size[0])
    if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
        return float(pos[2] - abs(rot[2, 2]) * size[1] - np.hypot(rot[2, 0], rot[2, 1]) * size[0])
    if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
        return float(pos[2] - np.linalg.norm(rot[2] * size))
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        mesh = model.geom_dataid[geom]
        start, n = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        vertices = model.mesh_vert[start:start + n]
        return float((pos + vertices @ rot.T)[:, 2].min())
    return float(pos[2] - model.geom_rbound[geom])


def _feet_at_ground(spec: RobotSpec, model: mujoco.MjModel, out: RobotCheck) -> None:
    data = spec.home_data
    for name, geom in zip(spec.foot_geoms, spec.foot_geom_ids, strict=True):
        z = _lowest_point(model, data, int(geom))
        if z < -FOOT_IN_FLOOR_M:
            out.errors.append(f"foot {name!r} is {-1e3 * z:.1f} mm in the floor at keyframe {spec.home_key!r}: "
                              f"raise the base (qpos z) or bend the legs so that the soles rest on z = 0")
        elif z > FOOT_ABOVE_FLOOR_M:
            out.errors.append(f"foot {name!r} is {1e3 * z:.1f} mm above the floor at keyframe {spec.home_key!r}: "
                              f"every episode would start with a drop")


def _leg_order(spec: RobotSpec, out: RobotCheck) -> None:
    """The legs in the order the robot's gait table's phase offsets assume (its LEG_PLACES)."""
    from locobench.controllers.gait import LEG_PLACES
    from locobench.controllers.profiles import profile_for

    try:
        table = profile_for(spec).gait_table
    except ValueError as exc:
        out.errors.append(f"no gait table for the robot's legs: {exc}")
        return
    rule = LEG_PLACES[table]
    if len(rule) != spec.n_legs:
        out.errors.append(f"the controller profile's gait table {table!r} is for {len(rule)} legs; the robot has "
                          f"{spec.n_legs}")
        return
    for (where, sx, sy), name, hip in zip(rule, spec.leg_names, spec.hip_pos, strict=True):
        if (sx and np.sign(hip[0]) != sx) or np.sign(hip[1]) != sy:
            expected = ", ".join(w for w, _, _ in rule)
            out.errors.append(f"leg {name!r} is listed as the {where} leg but its hip is at x {hip[0]:+.3f}, "
                              f"y {hip[1]:+.3f} m: legs must be listed {expected} (the gaits' phase offsets "
                              f"assume that order)")


def _foot_contact_settings(spec: RobotSpec, model: mujoco.MjModel, out: RobotCheck) -> None:
    for name, geom in zip(spec.foot_geoms, spec.foot_geom_ids, strict=True):
        priority = int(model.geom_priority[geom])
        if priority >= TERRAIN_PRIORITY:
            out.errors.append(f"foot geom {name!r} has priority {priority} (the terrain's is {TERRAIN_PRIORITY}): "
                              f"its own friction {model.geom_friction[geom, 0]:g} and contact settings would "
                              f"replace the scenario's ground friction; drop its priority")
        margin, gap = float(model.geom_margin[geom]), float(model.geom_gap[geom])
        if margin != 0.0 or gap != 0.0:  # MuJoCo takes the larger of two geoms' margins, whatever the priority
            out.errors.append(f"foot geom {name!r} has margin {margin:g} and gap {gap:g}: a contact's margin is the "
                              f"larger of its two geoms', so the foot would touch the ground "
                              f"{1e3 * (margin - gap):.1f} mm above it; set both to 0")
    feet = set(int(g) for g in spec.foot_geom_ids)
    for p in range(model.npair):
        if int(model.pair_geom1[p]) in feet or int(model.pair_geom2[p]) in feet:
            out.errors.append(f"an explicit <pair> sets a foot's contact (pair {p}): its friction would replace "
                              f"the scenario's ground friction")


def _keyframe_ctrl(spec: RobotSpec, model: mujoco.MjModel, out: RobotCheck) -> None:
    key = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, spec.home_key)
    if model.nu and np.any(model.key_ctrl[key] != 0):
        out.warnings.append(f"keyframe {spec.home_key!r} sets ctrl: the env ignores it (every episode starts "
                            f"holding the home joint angles with the spec's gains)")


def declared_speeds(mjcf: str | Path) -> dict[str, float]:
    """The no-load speed (nominal's third value) each named dcmotor of an MJCF file is given, by its
    own attributes or its class's (nearest class up the default tree that sets one). Only this file
    is read (not its <include>s)."""
    root = ET.parse(mjcf).getroot()
    nominal: dict[str, str | None] = {}
    parent: dict[str, str | None] = {}

    def walk(node: ET.Element, cls: str, up: str | None) -> None:
        parent[cls] = up
        motor = node.find("dcmotor")
        nominal[cls] = motor.get("nominal") if motor is not None else None
        for child in node.findall("default"):
            walk(child, child.get("class", "main"), cls)

    for top in root.findall("default"):
        walk(top, top.get("class", "main"), None)
    speeds: dict[str, float] = {}
    for section in root.findall("actuator"):
        for motor in section.findall("dcmotor"):
            text, cls = motor.get("nominal"), motor.get("class", "main")
            while text is None and cls is not None:
                text, cls = nominal.get(cls), parent.get(cls)
            values = text.split() if text else []
            if motor.get("name") and len(values) == 3:
                speeds[motor.get("name")] = float(values[2])
    return speeds


def _motor_speeds(spec: RobotSpec, model: mujoco.MjModel, out: RobotCheck) -> None:
    declared = declared_speeds(spec.mjcf)
    for joint, actuator, speed in zip(spec.joint_names, spec.actuator_idx, spec.speed_limit, strict=True):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_ACTUATOR, int(actuator))
        want = declared.get(name or "")
        if want is not None and abs(speed - want) > SPEED_TOLERANCE * want:
            out.warnings.append(f"motor {name!r} ({joint}) compiles to a no-load speed of {speed:.2f} rad/s, but its "
                                f"MJCF names {want:g} (nominal): a dcmotor default inherited from a parent class, or "
                                f"a controller Vmax other than the nominal voltage; set the motor in one class")


def _legs_collide(spec: RobotSpec, model: mujoco.MjModel, out: RobotCheck, seed: int) -> None:
    """Legs that interpenetrate in sampled joint configurations can reach each other; if the model
    lets no geom of one collide with a geom of the other, a controller may pass a leg through the
    other and be scored as if it had not."""
    legs = spec.leg_bodies
    geoms = [[g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in bodies] for bodies in legs]
    test = copy.deepcopy(model)  # every geom colliding with every other (parent and child still excluded)
    for mask in (test.geom_contype, test.geom_conaffinity, test.body_contype, test.body_conaffinity):
        mask[:] = 1  # the bodies' masks too: the broad phase reads those
    data = mujoco.MjData(test)
    rng = np.random.default_rng(seed)
    low, high = spec.joint_range[:, 0], spec.joint_range[:, 1]
    hits = np.zeros((spec.n_legs, spec.n_legs))
    leg_of = {g: i for i, gs in enumerate(geoms) for g in gs}
    for _ in range(REACH_SAMPLES):
        data.qpos[:] = spec.home_qpos
        data.qpos[spec.qpos_idx] = rng.uniform(low, high)
        mujoco.mj_forward(test, data)
        met = set()
        for (g1, g2), dist in zip(data.contact.geom[: data.ncon].tolist(), data.contact.dist[: data.ncon].tolist(),
                                  strict=True):
            a, b = leg_of.get(g1), leg_of.get(g2)
            if a is not None and b is not None and a != b and dist < 0:
                met.add((min(a, b), max(a, b)))
        for a, b in met:
            hits[a, b] += 1
    for a in range(spec.n_legs):
        for b in range(a + 1, spec.n_legs):
            share = hits[a, b] / REACH_SAMPLES
            if share >= REACH_FRACTION and not _can_collide(model, geoms[a], geoms[b]):
                out.warnings.append(f"legs {spec.leg_names[a]!r} and {spec.leg_names[b]!r} can reach each other "
                                    f"({100 * share:.0f} % of sampled joint angles) but none of their geoms collide "
                                    f"(contype/conaffinity): a leg can pass through the other unscored")


def _can_collide(model: mujoco.MjModel, first: list[int], second: list[int]) -> bool:
    for a in first:
        for b in second:
            types, affinities = model.geom_contype, model.geom_conaffinity
            if (types[a] & affinities[b]) or (types[b] & affinities[a]):
                return True
    return False
