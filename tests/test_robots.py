"""The shipped robots match DESIGN.md: masses, sizes, limits, a standing home keyframe."""

import mujoco
import numpy as np
import pytest
from locobench.envs import LocomotionEnv, RobotSpec, load_robot


def test_quadruped_is_go1_class():
    s = load_robot("quadruped")
    assert 10.8 <= s.total_mass <= 14.6  # Go1 12.7 kg +-15 % (link masses: test_robot_realism.py)
    assert 0.27 <= s.nominal_height <= 0.32
    np.testing.assert_allclose(np.abs(s.hip_pos[:, :2]), [[0.19, 0.05]] * 4)
    np.testing.assert_allclose(s.torque_limit, [23.7, 23.7, 35.55] * 4)
    assert s.foot_size[:, 0] == pytest.approx([0.02] * 4)


def test_biped_is_a_flat_footed_lower_body():
    s = load_robot("biped")
    assert 25 <= s.total_mass <= 40
    com_height = s.nominal_height + s.com_offset_home[2]
    assert 0.65 <= com_height <= 0.85
    np.testing.assert_allclose(2 * s.foot_size[:, :2], [[0.17, 0.06]] * 2)  # a G1's contact span
    assert s.n_joints == 12 and s.foot_type == "flat"


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_inertias_are_positive_and_home_stands_on_the_ground(robot):
    s = load_robot(robot)
    m = s.model
    assert m.opt.timestep == 0.002
    inertia = m.body_inertia[1:]
    assert np.all(inertia > 0) and not np.any(np.all(np.isclose(inertia, 1.0), axis=1))
    assert np.all(np.linalg.eigvalsh(s.composite_inertia_home) > 0)
    # feet touch z = 0 at home: sphere bottoms / sole bottoms within 1 mm
    d = mujoco.MjData(m)
    d.qpos[:] = s.home_qpos
    mujoco.mj_forward(m, d)
    lowest = d.site_xpos[s.foot_site_ids][:, 2] - (s.foot_size[:, 0] if s.foot_type == "point" else 0.0)
    assert np.all(np.abs(lowest) < 1e-3)
    assert np.all(s.joint_range[:, 0] < s.q_home) and np.all(s.q_home < s.joint_range[:, 1])


def test_spec_errors_name_the_missing_part():
    s = load_robot("quadruped")
    bad = s.with_changes(foot_sites=("FL_foot", "FR_foot", "RL_foot", "nope"))
    with pytest.raises(ValueError, match="nope"):
        _ = bad.model


def test_a_variant_spec_runs_in_the_env(tmp_path):
    """Any MJCF robot described by a RobotSpec runs: a heavier quadruped from an edited copy."""
    s = load_robot("quadruped")
    xml = open(s.mjcf).read()
    assert xml.count('mass="5.204"') == 1  # the trunk's inertial
    path = tmp_path / "heavy.xml"
    path.write_text(xml.replace('mass="5.204"', 'mass="7.604"'))
    heavy = s.with_changes(name="heavy", mjcf=str(path))
    assert isinstance(heavy, RobotSpec) and heavy.total_mass == pytest.approx(s.total_mass + 2.4)
    env = LocomotionEnv(robot=heavy)
    env.reset(seed=0)
    env.step(np.zeros(12))
    assert env.robot.total_mass == pytest.approx(s.total_mass + 2.4)


@pytest.mark.parametrize("ttype,height", [("stairs_down", 10 * 0.05), ("gaps", 0.0), ("slope", 0.0)])
def test_robot_spawns_on_the_terrain(ttype, height):
    env = LocomotionEnv(robot="quadruped", task="terrain", terrain={"type": ttype, "level": 1})
    env.reset(seed=0)
    assert env.base_height_above_terrain() == pytest.approx(env.robot.nominal_height, abs=1e-9)
    assert env.data.qpos[2] == pytest.approx(env.robot.nominal_height + height, abs=1e-6)


def test_seeded_terrain_models_are_not_kept_between_episodes():
    env = LocomotionEnv(robot="quadruped", task="terrain")  # rough: a new heightfield every episode
    heights = set()
    for seed in range(5):
        env.reset(seed=seed)
        heights.add(float(env.model.hfield_data.sum()))
    assert len(heights) == 5 and env.core._compiled == {}
