"""The RL gait clock: its schedule, what the actor sees of it, and the rewards that use it."""

import numpy as np
import pytest
from locobench.controllers.gait import BIPED_GAITS, QUADRUPED_GAITS
from locobench.envs.gait_clock import GaitClock
from locobench.envs.locomotion_env import LocomotionEnv
from locobench.envs.observations import actor_obs_from_state
from locobench.envs.rewards import OTHER_TERMS, SQUARED_TERMS, RewardConfig

TROT = QUADRUPED_GAITS["trot"]
TROT_CLOCK = GaitClock(TROT.period, TROT.offsets, TROT.duty)


def test_trot_clock_alternates_the_diagonals():
    t = np.array([0.0, 0.1, 0.24, 0.25, 0.4, 0.5])
    contact = TROT_CLOCK.desired_contact(t)  # legs FL, FR, RL, RR
    first, second = [True, False, False, True], [False, True, True, False]
    np.testing.assert_array_equal(contact, [first, first, first, second, second, first])
    np.testing.assert_allclose(TROT_CLOCK.features(np.array([0.125]))[0], [1.0, 0.0], atol=1e-12)


def test_biped_clock_has_double_support_and_never_flies():
    walk = BIPED_GAITS["walk"]
    clock = GaitClock(walk.period, walk.offsets, walk.duty)
    contact = clock.desired_contact(np.linspace(0, 2 * walk.period, 801))
    assert contact.any(axis=1).all()  # one foot always down
    both = contact.all(axis=1).mean()
    assert both == pytest.approx(2 * walk.duty - 1, abs=0.01)  # stances overlap by 2 duty - 1 of the cycle


@pytest.mark.parametrize("kwargs", [{"period": 0.0}, {"duty": 1.5}, {"offsets": (1.2, 0.0, 0.0, 0.0)}])
def test_bad_clock_is_refused_naming_the_value(kwargs):
    args = {"period": 0.5, "offsets": (0.0, 0.5, 0.5, 0.0), "duty": 0.5, **kwargs}
    bad = next(iter(kwargs.values()))
    with pytest.raises(ValueError, match=str(bad).replace("(", r"\(").replace(")", r"\)").replace(".", r"\.")):
        GaitClock(**args)


def test_clock_with_wrong_leg_count_is_refused():
    with pytest.raises(ValueError, match="2 legs"):
        LocomotionEnv(robot="biped", gait_clock=TROT_CLOCK)


def test_clock_observation_matches_the_controller_side():
    """The env appends (sin, cos) of the phase; the ppo controller rebuilds it from state.time."""
    env = LocomotionEnv(robot="quadruped", task="push", gait_clock=TROT_CLOCK, command={"sample": True})
    plain = LocomotionEnv(robot="quadruped", task="push")
    assert env.observation_space.shape[0] == plain.observation_space.shape[0] + 2
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    for _ in range(30):
        action = rng.uniform(-1, 1, 12)
        obs, *_ = env.step(action)
        state = env.robot_state()
        np.testing.assert_allclose(obs[-2:], TROT_CLOCK.features(np.array([state.time]))[0], atol=1e-6)
        rebuilt = actor_obs_from_state(env.config.observation, env.robot.q_home, state, action, env.command,
                                       TROT_CLOCK)
        np.testing.assert_allclose(rebuilt, obs, atol=1e-6)


def test_standing_on_four_feet_matches_half_a_trot_schedule():
    """All feet down while the trot asks for two in the air: contact term 0.5; the swing feet sit at
    their sphere radius, so clearance is radius / target."""
    only = {name: 0.0 for name in SQUARED_TERMS + OTHER_TERMS}
    reward = RewardConfig(**{**only, "gait_contact": 1.0, "feet_clearance": 1.0}, clearance_target=0.1,
                          only_positive=False)
    env = LocomotionEnv(robot="quadruped", gait_clock=TROT_CLOCK, reward=reward)
    env.reset(seed=0)
    for _ in range(25):
        env.step(np.zeros(12))
    terms = dict(zip(SQUARED_TERMS + OTHER_TERMS, env.core.reward_terms[0], strict=True))
    assert env.core.foot_contact[0].all()
    assert terms["gait_contact"] == pytest.approx(0.5)
    radius = env.robot.foot_size[0][0]
    assert terms["feet_clearance"] == pytest.approx(radius / 0.1, abs=0.03)  # soft contact: mm of penetration


def test_base_height_term_is_the_squared_height_error_over_the_terrain():
    only = {name: 0.0 for name in SQUARED_TERMS + OTHER_TERMS}
    env = LocomotionEnv(robot="quadruped", reward=RewardConfig(**{**only, "base_height": -1.0}, only_positive=False))
    env.reset(seed=0)
    _, reward, *_ = env.step(np.zeros(12))
    core = env.core
    err = core.qpos[0, 2] - core.base_terrain_height[0] - env.robot.nominal_height
    terms = dict(zip(SQUARED_TERMS + OTHER_TERMS, core.reward_terms[0], strict=True))
    assert terms["base_height"] == pytest.approx(err * err) and err != 0.0
    assert reward == pytest.approx(-err * err * core.control_dt)


def test_coarser_training_physics_step():
    env = LocomotionEnv(robot="quadruped", physics_dt=0.004)
    assert env.core.n_substeps == 5 and env.model.opt.timestep == 0.004
    env.reset(seed=0)
    for _ in range(50):
        _, _, terminated, _, _ = env.step(np.zeros(12))
        assert not terminated
    with pytest.raises(ValueError, match="-0.001"):
        LocomotionEnv(robot="quadruped", physics_dt=-0.001)


def test_swing_reference_rises_to_the_apex_mid_swing_and_is_zero_in_stance():
    period, duty = TROT.period, TROT.duty
    t = np.array([0.0, 0.5 * duty * period, (duty + 0.5 * (1 - duty)) * period, (duty + 0.25 * (1 - duty)) * period])
    ref = TROT_CLOCK.swing_height(t, apex=0.1)[:, 0]  # leg FL: stance from phase 0, then swing
    np.testing.assert_allclose(ref, [0.0, 0.0, 0.1, 0.1 * np.sin(np.pi / 4)], atol=1e-12)
    stance = TROT_CLOCK.desired_contact(t)
    assert (TROT_CLOCK.swing_height(t, 0.1)[stance] == 0.0).all()


def test_swing_height_term_is_the_squared_error_of_the_swing_feet():
    from locobench.envs.rewards import reward_terms

    only = {name: 0.0 for name in SQUARED_TERMS + OTHER_TERMS}
    cfg = RewardConfig(**{**only, "feet_swing_height": -1.0})
    n, z = 3, np.zeros((3, 12))
    desired = np.array([[True, False, False, True]] * n)  # FR and RL swing
    reference = np.array([[0.0, 0.08, 0.08, 0.0]] * n)
    clearance = np.array([[0.0, 0.08, 0.08, 0.0], [0.5, 0.03, 0.08, 0.5], [0.0, 0.03, 0.13, 0.0]])
    terms = reward_terms(cfg, lin_vel_heading=np.zeros((n, 3)), ang_vel_body=np.zeros((n, 3)), yaw_rate=np.zeros(n),
                         gravity_body=np.zeros((n, 3)), command=np.zeros((n, 3)), tau_rel=z, dq=z, dq_prev=z,
                         action=z, action_prev=z, air_time_at_touchdown=np.zeros((n, 4)),
                         touchdown=np.zeros((n, 4), bool), n_collisions=np.zeros(n), fell=np.zeros(n), dt=0.02,
                         foot_contact=desired, desired_contact=desired, foot_clearance=clearance,
                         swing_reference=reference)
    got = dict(zip(SQUARED_TERMS + OTHER_TERMS, terms.T, strict=True))["feet_swing_height"]
    # stance feet do not count (row 1's are 0.5 m off); 5 cm low costs as much as 5 cm high
    np.testing.assert_allclose(got, [0.0, 0.05**2, 2 * 0.05**2], rtol=1e-12)
