"""Contacts that do not stomp: standing robots barely sink in, and convex MPC lands its feet softly."""

import pytest
from locobench.eval.runner import run_episode


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_a_standing_robot_penetrates_at_most_2_mm(robot):
    record = run_episode(robot, "stand", "flat:vx=0,duration=3")
    assert record["success"]
    assert record["penetration_max_mm"] <= 2.0
    assert record["slip_speed_median"] < 1e-3  # the feet stay where they are


def test_convex_mpc_trot_touches_down_below_half_a_metre_per_second():
    """A planned-stance foot still in the air keeps reaching down instead of being pushed: its
    landing is the swing's own (it was 2.9 m/s median when the stance force hit airborne feet)."""
    record = run_episode("quadruped", "convex_mpc", "flat:vx=0.5,duration=6")
    assert record["success"]
    assert record["touchdown_speed_median"] <= 0.5
    assert record["penetration_max_mm"] <= 10.0


@pytest.mark.parametrize("robot", ["quadruped", "biped", "go2"])
def test_a_5_cm_drop_lands_hard_without_sinking_and_counts_one_touch_down_per_foot_landing(robot, monkeypatch):
    """The contact is stiff enough to show an impact: MuJoCo's default 20 ms time constant cushioned
    a 1 m/s landing over 6-7 mm of penetration; the terrain's own sinks less than half as far and
    pushes back half as hard again."""
    from locobench.envs import terrain
    from locobench.envs.robots import load_robot
    from locobench.eval.robot_check import drop_test

    spec = load_robot(robot)
    drop = drop_test(spec)
    assert drop.penetration_max_mm <= 3.0  # measured 2.55-2.86 mm
    assert sum(drop.peak_force_bw) >= 3.0  # the feet's peaks summed: several times the weight
    assert spec.n_legs <= drop.touchdown_count <= 2 * spec.n_legs  # each foot lands, a bounce at most once more
    momentum = spec.total_mass * (2 * 9.81 * 0.05) ** 0.5  # N s the ground must take out of the fall
    assert 0.3 * momentum / spec.n_legs <= drop.touchdown_impulse_median <= 2.0 * momentum

    monkeypatch.setattr(terrain, "TERRAIN_SOLREF", (0.02, 1.0))  # MuJoCo's default
    soft = drop_test(load_robot(robot))
    assert drop.penetration_max_mm < 0.5 * soft.penetration_max_mm
    assert sum(drop.peak_force_bw) > 1.5 * sum(soft.peak_force_bw)


def test_walking_feet_sink_at_most_3_mm_at_the_95th_percentile():
    record = run_episode("quadruped", "convex_mpc", "flat:vx=0.5,duration=4")
    assert record["success"]
    assert record["penetration_p95_mm"] <= 3.0 and record["penetration_max_mm"] <= 5.0
    assert len(record["peak_force_bw"]) == 4 and max(record["peak_force_bw"]) > 0.25


def test_the_electrical_energy_is_mechanical_power_plus_copper_loss_with_no_regeneration(monkeypatch):
    """Recomputed from every physics step's torques and speeds: per joint, mechanical power plus
    copper loss, clipped at zero (a braking joint's power covers its copper loss; none is returned)."""
    import numpy as np
    from locobench.envs import metering
    from locobench.envs.motors import heating_coefficient

    samples = []
    step = metering.ContactMeter.step

    def logged(self, d):
        samples.append((d.actuator_force[self.actuators].copy(), d.qvel[self.dofs].copy(), self.dt))
        step(self, d)

    monkeypatch.setattr(metering.ContactMeter, "step", logged)
    meters = []
    summary = metering.ContactMeter.summary

    def kept(self):
        meters.append(self)
        return summary(self)

    monkeypatch.setattr(metering.ContactMeter, "summary", kept)
    record = run_episode("quadruped", "convex_mpc", "flat:vx=0.5,duration=2")
    meter = meters[-1]
    h = heating_coefficient(meter.model, meter.actuators)
    power = [tau * dq + h * tau * tau for tau, dq, _ in samples]
    dt = samples[0][2]
    clipped = sum(float(np.maximum(p, 0.0).sum()) for p in power) * dt
    assert meter.electrical == pytest.approx(clipped, rel=1e-9)
    assert meter.heat == pytest.approx(sum(float((h * tau * tau).sum()) for tau, _, _ in samples) * dt, rel=1e-9)
    regenerating = sum(float(np.minimum(p, 0.0).sum()) for p in power) * dt
    assert regenerating < -0.01 * clipped  # joints do brake: clipping them is a choice that matters
    assert meter.electrical > meter.heat and record["electrical_cost_of_transport"] > 0


def test_the_terrains_contact_settings_are_its_own_whatever_the_robots_mjcf_defaults():
    """A geom added to a robot's spec takes that MJCF's default class: the biped's hard leg shells
    (its default solimp) must not become the ground's, nor a robot's default margin the floor's."""
    import mujoco
    import numpy as np
    from locobench.envs import LocomotionEnv, terrain

    for robot in ("biped", "quadruped"):
        env = LocomotionEnv(robot=robot)
        env.reset(seed=0)
        model = env.core.slots[0].model
        floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "terrain_floor")
        foot = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, env.core.spec.foot_geoms[0])
        np.testing.assert_allclose(model.geom_solimp[floor], terrain.TERRAIN_SOLIMP)
        np.testing.assert_allclose(model.geom_solref[floor], terrain.TERRAIN_SOLREF)
        assert model.geom_margin[floor] == 0.0 and model.geom_gap[floor] == 0.0
        if robot == "biped":  # the legs' own settings differ, so the test can tell where the floor's come from
            assert not np.allclose(model.geom_solimp[foot], terrain.TERRAIN_SOLIMP)
        env.close()


def test_a_touch_down_impulse_window_of_one_physics_step_is_still_recorded(monkeypatch):
    """An impulse window shorter than a physics step rounds to one step: that step's impulse is the
    landing's (it used to be dropped, and the drop reported no impulse at all)."""
    from locobench.envs import metering
    from locobench.envs.robots import load_robot
    from locobench.eval.robot_check import drop_test

    monkeypatch.setattr(metering, "IMPACT_S", 0.0005)  # a quarter of the 2 ms step
    spec = load_robot("quadruped")
    drop = drop_test(spec)
    assert drop.touchdown_count >= spec.n_legs
    assert drop.touchdown_impulse_median is not None and drop.touchdown_impulse_median > 0.0
