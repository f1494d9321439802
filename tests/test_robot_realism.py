"""The robots follow their named references (Go1; Unitree G1's legs) on the compiled models."""

import mujoco
import numpy as np
import pytest
from locobench.envs.robots import load_robot

# Unitree Go1, MuJoCo Menagerie unitree_go1/go1.xml: whole-body inertia at a standing pose about
# the CoM (roll, pitch, yaw), kg m^2 (REFERENCES.md)
GO1_INERTIA = np.array([0.127, 0.394, 0.423])

# Unitree Go2, MuJoCo Menagerie unitree_go2/go2.xml: masses (kg); per leg hip, thigh, calf
GO2_TRUNK_MASS = 6.921
GO2_LEG_MASSES = (0.678, 1.152, 0.241352)
GO2_TORQUE = (23.7, 23.7, 45.43)  # N m (Menagerie's ctrlrange)
GO2_SPEED = (30.1, 30.1, 15.7)  # rad/s (Unitree's Go2 joint velocity limits)

# Unitree G1 rev 1.0 (MuJoCo Menagerie unitree_g1/g1.xml), legs in our chain order from the hip:
# link masses (kg) of the first hip link, second hip link, thigh, shank, ankle link, foot
G1_LEG_MASSES = (1.35, 1.52, 1.702, 1.932, 0.074, 0.608)
G1_MASS = 33.34  # kg, the whole robot (arms, waist and torso included)
G1_THIGH, G1_SHANK, G1_ANKLE_TO_SOLE = 0.3366, 0.3000, 0.0526  # m
G1_SOLE = (0.17, 0.06)  # m, contact span heel to toe, and width
# per joint of a leg in our order: hip yaw, roll, pitch, knee, ankle pitch, roll
G1_TORQUE = (88.0, 139.0, 88.0, 139.0, 50.0, 50.0)  # N m
G1_SPEED = (32.0, 20.0, 32.0, 20.0, 37.0, 37.0)  # rad/s
G1_ARMATURE = (0.0102, 0.0251, 0.0102, 0.0251, 0.0072, 0.0072)  # kg m^2 (Menagerie's g1_mjx.xml)
# the G1 links' principal moments (kg m^2) in our chain order, and the joint ranges (left leg)
G1_LINK_INERTIA = ((0.00181517, 0.00153422, 0.00116212), (0.00254986, 0.00241169, 0.00148755),
                   (0.00776166, 0.00717575, 0.00160139), (0.0113804, 0.0112778, 0.00146458),
                   (1.89e-05, 1.40805e-05, 6.9195e-06), (0.00167218, 0.0016161, 0.000217621))
G1_LEFT_RANGES = ((-2.7576, 2.7576), (-0.5236, 2.9671), (-2.5307, 2.8798), (-0.087267, 2.8798),
                  (-0.87267, 0.5236), (-0.2618, 0.2618))
# whole-robot inertia about the CoM (roll, pitch, yaw) at the G1's stand keyframe, and its waist,
# torso and arms as one body, computed from Menagerie's inertials
G1_INERTIA = (3.717, 3.293, 0.492)
G1_UPPER_INERTIA = (0.5442, 0.2982, 0.2691)
G1_PELVIS_INERTIA = (0.010549, 0.0093089, 0.0079184)


def within(value, reference, tol):
    return np.all(np.abs(np.asarray(value) - np.asarray(reference)) <= tol * np.abs(np.asarray(reference)))


def test_quadruped_legs_carry_a_go1_share_of_the_mass():
    spec = load_robot("quadruped")
    m = spec.model
    legs = sum(m.body_subtreemass[m.body(f"{leg}_hip").id] for leg in spec.leg_names)
    assert 0.50 <= legs / spec.total_mass <= 0.65
    assert spec.total_mass == pytest.approx(12.74, rel=0.15)


def test_quadruped_composite_inertia_is_the_go1s_within_15_percent():
    inertia = np.diag(load_robot("quadruped").composite_inertia_home)
    assert within(inertia, GO1_INERTIA, 0.15), inertia


def test_go2_links_motors_and_ranges_are_menageries_go2():
    spec = load_robot("go2")
    m = spec.model
    assert m.body_mass[spec.torso_id] == pytest.approx(GO2_TRUNK_MASS)
    for leg in spec.leg_names:
        masses = [m.body(f"{leg}_{link}").mass[0] for link in ("hip", "thigh", "calf")]
        assert masses == pytest.approx(GO2_LEG_MASSES)
    assert spec.total_mass == pytest.approx(GO2_TRUNK_MASS + 4 * sum(GO2_LEG_MASSES))
    hips = [[x, y] for x in (0.1934, -0.1934) for y in (0.0465, -0.0465)]
    assert spec.hip_pos[:, :2] == pytest.approx(np.array(hips))
    assert spec.torque_limit == pytest.approx(GO2_TORQUE * 4)
    assert spec.speed_limit == pytest.approx(GO2_SPEED * 4)
    front, rear = spec.joint_range[1], spec.joint_range[7]
    assert front == pytest.approx([-1.5708, 3.4907]) and rear == pytest.approx([-0.5236, 4.5379])
    assert spec.joint_range[0] == pytest.approx([-1.0472, 1.0472])
    assert spec.joint_range[2] == pytest.approx([-2.7227, -0.83776])


def test_biped_masses_lengths_limits_and_sole_follow_the_g1():
    spec = load_robot("biped")
    m = spec.model
    assert within(spec.total_mass, G1_MASS, 0.15)
    for leg, joints in zip(spec.leg_names, spec.leg_joint_slices, strict=True):
        bodies = m.jnt_bodyid[spec.joint_ids[joints]]
        assert within(m.body_mass[bodies], G1_LEG_MASSES, 0.15), m.body_mass[bodies]
        d = mujoco.MjData(m)
        mujoco.mj_forward(m, d)  # zero pose: the leg straight
        hip, knee, ankle = (d.xanchor[spec.joint_ids[joints][k]] for k in (2, 3, 4))
        sole = d.site_xpos[spec.foot_site_ids[spec.leg_names.index(leg)]]
        assert within(hip[2] - knee[2], G1_THIGH, 0.15)
        assert within(knee[2] - ankle[2], G1_SHANK, 0.15)
        assert within(ankle[2] - sole[2], G1_ANKLE_TO_SOLE, 0.15)
    per_leg = spec.n_joints // spec.n_legs
    assert within(spec.torque_limit, G1_TORQUE * spec.n_legs, 0.15)
    assert within(spec.speed_limit, G1_SPEED * spec.n_legs, 0.15)
    assert within(m.dof_armature[spec.dof_idx], G1_ARMATURE * spec.n_legs, 0.15)
    assert per_leg == 6
    half = spec.foot_size[:, :2]
    assert within(2 * half[:, 0], G1_SOLE[0], 0.15) and within(2 * half[:, 1], G1_SOLE[1], 0.15)


def _motor_bench(robot: str) -> tuple[mujoco.MjModel, object]:
    """The robot with its base fixed, no gravity, no joint limits and no contacts (a spinning leg
    would strike the other): every motor runs unloaded."""
    spec = load_robot(robot)
    ms = spec.mjspec()
    base = ms.body(spec.torso_body)
    for joint in base.joints:
        ms.delete(joint)
    for joint in ms.joints:
        joint.limited = mujoco.mjtLimited.mjLIMITED_FALSE
    for key in ms.keys:
        ms.delete(key)
    ms.option.gravity = [0.0, 0.0, 0.0]
    ms.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return ms.compile(), spec


def _dofs(model: mujoco.MjModel, spec) -> np.ndarray:
    return np.array([model.jnt_dofadr[model.joint(name).id] for name in spec.joint_names])


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_an_unloaded_motor_at_full_command_settles_at_its_rated_speed(robot):
    model, spec = _motor_bench(robot)
    per_leg = spec.n_joints // spec.n_legs
    for j in range(per_leg):  # one leg's joints: the other legs are mirror images
        d = mujoco.MjData(model)
        ctrl = d.ctrl.reshape(model.nactuator, 3)
        act = spec.actuator_idx[j]
        model.actuator_gainprm[:, 4], model.actuator_gainprm[:, 6] = 0.0, 0.0
        # the other joints frozen (a huge rotor inertia): a compliant neighbour, shaken by the spinning
        # link, would be a load the motor has to feed
        dofs = _dofs(model, spec)
        model.dof_armature[dofs] = 1e6
        model.dof_armature[dofs[j]] = spec.model.dof_armature[spec.dof_idx[j]]
        ctrl[act, 2] = 10 * spec.torque_limit[j]  # far beyond what the motor can give
        speeds = []
        for _ in range(1000):  # 2 s
            mujoco.mj_step(model, d)
            speeds.append(d.qvel[dofs[j]])
        rated = spec.speed_limit[j]
        assert abs(speeds[-1] - rated) <= 0.05 * rated, (spec.joint_names[j], speeds[-1], rated)
        assert max(speeds) <= 1.05 * rated


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_at_half_the_rated_speed_the_motor_gives_half_its_torque(robot):
    """The envelope: full torque at rest, falling linearly to zero at the rated speed; braking
    (against the motion) stays available in full."""
    model, spec = _motor_bench(robot)
    d = mujoco.MjData(model)
    ctrl = d.ctrl.reshape(model.nactuator, 3)
    model.actuator_gainprm[:, 4], model.actuator_gainprm[:, 6] = 0.0, 0.0
    dofs = _dofs(model, spec)
    for sign in (1.0, -1.0):
        d.qvel[dofs] = sign * 0.5 * spec.speed_limit
        ctrl[spec.actuator_idx, 2] = sign * 10 * spec.torque_limit
        mujoco.mj_forward(model, d)
        given = np.abs(d.actuator_force[spec.actuator_idx])
        np.testing.assert_allclose(given, 0.5 * spec.torque_limit, rtol=0.10)
        ctrl[spec.actuator_idx, 2] *= -1  # braking
        mujoco.mj_forward(model, d)
        np.testing.assert_allclose(np.abs(d.actuator_force[spec.actuator_idx]), spec.torque_limit, rtol=1e-9)


def test_biped_link_inertias_and_joint_ranges_are_the_g1s_within_15_percent():
    spec = load_robot("biped")
    m = spec.model
    for leg, joints in zip(spec.leg_names, spec.leg_joint_slices, strict=True):
        bodies = m.jnt_bodyid[spec.joint_ids[joints]]
        for body, reference in zip(bodies, G1_LINK_INERTIA, strict=True):
            assert within(sorted(m.body_inertia[body]), sorted(reference), 0.15), m.body(body).name
        ranges = spec.joint_range[joints]
        mirror = 1.0 if leg == "L" else -1.0
        for k, (low, high) in enumerate(G1_LEFT_RANGES):
            want = (low, high) if k not in (1, 5) or mirror > 0 else (-high, -low)  # roll mirrored on the right
            assert within(ranges[k], want, 0.15), (leg, k, ranges[k], want)
    assert within(sorted(m.body("pelvis").inertia), sorted(G1_PELVIS_INERTIA), 0.15)
    assert within(m.body("upper_body").inertia.sum(), sum(G1_UPPER_INERTIA), 0.15)
    assert within(np.diag(spec.composite_inertia_home), G1_INERTIA, 0.15), np.diag(spec.composite_inertia_home)
