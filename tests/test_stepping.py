"""The stepping stack on its own: any ForcePlanner runs on it, failures fall back, profiles are per robot."""

import math

import numpy as np
import pytest
from locobench.controllers import make_controller
from locobench.controllers.gait import BIPED_GAITS
from locobench.controllers.profiles import (
    _REGISTERED,
    ControllerProfile,
    profile_for,
    register_profile,
    scaled_profile,
)
from locobench.controllers.srb import GRAVITY
from locobench.controllers.stepping import (
    ForcePlan,
    PlanFailed,
    PlannerContext,
    PlanRequest,
    SteppingConfig,
    SteppingStack,
    lateral_partners,
)
from locobench.envs import load_robot
from locobench.eval.runner import run_episode


class WeightSharing:
    """A planner written here: the weight shared by the feet on the ground, every 0.02 s."""

    name = "weight_sharing"
    period = step_dt = 0.02
    horizon = 5

    def __init__(self, fail: bool = False, gains: np.ndarray | None = None):
        self.fail, self.gains, self.requests = fail, gains, []

    def reset(self, context: PlannerContext) -> None:
        self.weight = context.srb.params.mass * GRAVITY
        self.per_foot = context.srb.per_foot

    def plan(self, request: PlanRequest) -> ForcePlan:
        self.requests.append(request)
        if self.fail:
            raise PlanFailed("diverged")
        down = request.contact[0] & request.landed
        forces = np.zeros((len(down), self.per_foot))
        forces[down, 2] = self.weight / max(int(down.sum()), 1)
        x_pred = None if self.gains is None else request.x0.copy()
        return ForcePlan(forces, True, 1, gains=self.gains, x_pred=x_pred, mu=0.5, fz_max=400.0, torsion_mu=0.02)


def test_a_planner_written_here_stands_the_quadruped_on_the_stack():
    spec = load_robot("quadruped")
    planner = WeightSharing()
    stack = SteppingStack(spec, planner, SteppingConfig(gait="stand"))
    r = run_episode(spec, stack, "flat:vx=0,duration=2", seed=0)
    assert r["success"] and r["solver_failures"] == 0
    ticks = len(stack.stats.act_ms)
    assert len(planner.requests) == pytest.approx(ticks / stack.plan_ticks, abs=1)  # at its own rate
    req = planner.requests[-1]
    assert req.x_ref.shape == (5, 13) and req.contact.shape == (5, 4) and req.contact.all()
    np.testing.assert_allclose(req.x_ref[:, 5], req.ground_z + spec.nominal_height + spec.com_offset_home[2])
    assert req.x0[12] == -GRAVITY and abs(req.x0[5] - req.x_ref[0, 5]) < 0.02  # standing at the CoM height


def test_a_planner_bug_is_not_mistaken_for_a_solver_failure():
    class Broken(WeightSharing):
        def plan(self, request):
            raise IndexError("a bug")

    spec = load_robot("quadruped")
    r = run_episode(spec, SteppingStack(spec, Broken(), SteppingConfig(gait="stand")), "flat:vx=0,duration=0.1", seed=0)
    assert not r["success"] and "IndexError: a bug" in r["error"]  # the episode says so; not a solver failure
    assert r["solver_failures"] == 0


def test_a_planner_that_raises_is_counted_and_answered_with_the_weight_shared():
    spec = load_robot("quadruped")
    stack = SteppingStack(spec, WeightSharing(fail=True), SteppingConfig(gait="stand"))
    r = run_episode(spec, stack, "flat:vx=0,duration=1", seed=0)
    assert r["solver_failures"] == len(stack.planner.requests) > 0
    np.testing.assert_allclose(stack._forces[:, 2], spec.total_mass * GRAVITY / 4)
    assert r["success"]


def test_a_plan_whose_feedback_gains_are_not_finite_is_a_failed_plan():
    """NaN gains would put NaN in every tick's forces and end the episode in an error: the stack
    counts the plan as failed and walks on with the weight shared."""
    spec = load_robot("quadruped")
    gains = np.full((12, 13), np.nan)
    stack = SteppingStack(spec, WeightSharing(gains=gains), SteppingConfig(gait="stand"))
    r = run_episode(spec, stack, "flat:vx=0,duration=1", seed=0)
    assert r["error"] is None and r["success"]
    assert r["solver_failures"] == len(stack.planner.requests) > 0


def test_feedback_that_turns_non_finite_between_plans_is_a_failed_plan(monkeypatch):
    """Checked gains can still give NaN forces at a tick between plans (an overflow in the feedback
    term, here forced): that plan is counted as failed once and the weight shared answers; the
    episode walks on with finite commands."""
    spec = load_robot("quadruped")
    stack = SteppingStack(spec, WeightSharing(gains=np.zeros((12, 13))), SteppingConfig(gait="stand"))
    forces_now = stack._forces_now

    def overflowing(state, stance):
        forces = forces_now(state, stance)
        return np.full_like(forces, np.nan) if stack._feedback is not None else forces

    monkeypatch.setattr(stack, "_forces_now", overflowing)
    r = run_episode(spec, stack, "flat:vx=0,duration=1", seed=0)
    assert r["error"] is None and r["success"]
    assert 0 < r["solver_failures"] <= len(stack.planner.requests)


def test_feedback_gains_correct_the_forces_between_plans():
    """u = u_plan + K (x - x_pred): a gain on the CoM height pushes harder when the body sits low,
    within the friction pyramid and never pulling."""
    from locobench.envs import LocomotionEnv

    spec = load_robot("quadruped")
    gains = np.zeros((12, 13))
    gains[2::3, 5] = -500.0  # fz of each foot against the height error
    gains[0::3, 9] = -5000.0  # a huge fx on vx error: must be cut to the pyramid
    stack = SteppingStack(spec, WeightSharing(gains=gains), SteppingConfig(gait="stand"))
    env = LocomotionEnv(robot=spec, action_mode="motor", control_dt=stack.control_dt, command={"vx": 0.0})
    env.reset(seed=0)
    state = env.robot_state()
    stack.reset(spec, state)
    stack.act(state, env.command)  # plans here, predicting the state it was planned from
    base = stack._forces.copy()
    state.base_pos[2] -= 0.01  # 1 cm low
    state.base_lin_vel_world[0] = 0.1
    stack.kin.update(state)
    forces = stack._forces_now(state, np.ones(4, bool))
    np.testing.assert_allclose(forces[:, 2], base[:, 2] + 5.0, rtol=1e-6)  # 500 N/m x 1 cm
    np.testing.assert_allclose(np.abs(forces[:, 0]), 0.5 * forces[:, 2], rtol=1e-9)
    assert np.all(forces[:, 0] < 0)


def test_corrected_sole_moments_keep_the_centre_of_pressure_in_the_sole():
    from locobench.envs import LocomotionEnv

    spec = load_robot("biped")
    gains = np.zeros((12, 13))
    gains[3::6, 0] = gains[4::6, 1] = 1e4  # huge roll and pitch moments against an attitude error
    gains[5::6, 2] = 1e4  # and torsion against yaw
    stack = SteppingStack(spec, WeightSharing(gains=gains), SteppingConfig(gait="stand"))
    env = LocomotionEnv(robot=spec, action_mode="motor", control_dt=stack.control_dt, command={"vx": 0.0})
    env.reset(seed=0)
    state = env.robot_state()
    turn = 0.7  # the soles turned: the bounds hold in each sole's frame
    rot = np.array([[np.cos(turn), -np.sin(turn), 0.0], [np.sin(turn), np.cos(turn), 0.0], [0.0, 0.0, 1.0]])
    state.foot_rot = rot @ state.foot_rot
    stack.reset(spec, state)
    stack.act(state, env.command)
    gains, x0, x_step, *rest = stack._feedback  # x_step: the plan's x_pred - x0
    moved = np.r_[0.1, -0.1, 0.1, np.zeros(10)]  # the plan started from another attitude: a large error now
    stack._feedback = (gains, x0 + moved, x_step - moved, *rest)
    wrench = stack._forces_now(state, np.ones(2, bool))
    half = spec.foot_size[:, :2]
    yaw = np.arctan2(state.foot_rot[:, 1, 0], state.foot_rot[:, 0, 0])
    c, s = np.cos(yaw), np.sin(yaw)
    fz = wrench[:, 2]
    roll, pitch = c * wrench[:, 3] + s * wrench[:, 4], -s * wrench[:, 3] + c * wrench[:, 4]
    assert np.all(np.abs(roll) <= half[:, 1] * fz + 1e-9) and np.all(np.abs(pitch) <= half[:, 0] * fz + 1e-9)
    assert np.all(np.abs(wrench[:, 5]) <= 0.02 * fz + 1e-9)
    # cut back to the edge, not zeroed
    assert np.allclose(np.abs(roll), half[:, 1] * fz) and np.allclose(np.abs(wrench[:, 5]), 0.02 * fz)


def test_a_robot_without_a_profile_gets_the_go1s_scaled_to_it_and_a_registered_one_wins():
    go1 = profile_for(load_robot("quadruped"))
    same = load_robot("quadruped").with_changes(name="copy")  # built in place: no module, no profile
    assert scaled_profile(same).swing.kp == pytest.approx(go1.swing.kp, rel=1e-3)  # the Go1's size: its gains
    assert scaled_profile(same).swing_height == pytest.approx(go1.swing_height, rel=1e-3)
    big = load_robot("biped").with_changes(name="tall")
    scaled = profile_for(big)
    s = big.leg_length / load_robot("quadruped").leg_length
    assert scaled.gait_table == "biped" and scaled.lip_scheme == "dcm"  # what its legs and soles fit
    assert scaled.swing_height == pytest.approx(0.08 * s, rel=1e-3)
    assert scaled.swing.kp[0] == pytest.approx(700.0 * big.leg_mass / 1.885, rel=1e-3)
    assert scaled.gaits["walk"]["period"] == pytest.approx(BIPED_GAITS["walk"].period * s ** 0.5, rel=1e-3)
    own = ControllerProfile(gait_table="quadruped", default_gait="walk", gaits={}, state_weights=go1.state_weights,
                            lip_scheme="lip_zmp")
    register_profile("copy", own)
    try:
        ctrl = make_controller("convex_mpc", same)
        assert ctrl.profile is own and ctrl.gait.name == "walk"  # its own default, not the Go1's trot
    finally:
        _REGISTERED.pop("copy")
    assert make_controller("convex_mpc", same, profile="quadruped").profile == go1  # reuse, on purpose
    with pytest.raises(ValueError, match="unknown setting"):
        ControllerProfile(gait_table="quadruped", default_gait="trot", gaits={"trot": {"perod": 0.3}},
                          state_weights={}, lip_scheme="lip_zmp")
    with pytest.raises(ValueError, match="not in the 'biped' table"):
        ControllerProfile(gait_table="biped", default_gait="trot", gaits={}, state_weights={}, lip_scheme="dcm")
    assert profile_for(load_robot("biped")).lip_scheme == "dcm"
    with pytest.raises(ValueError, match="point feet"):
        make_controller("lip_dcm", "biped", profile="quadruped")  # the LIP/ZMP planner on soles: named


def test_options_go_to_the_stack_or_the_planner_and_meaningless_ones_are_refused():
    ctrl = make_controller("convex_mpc", "quadruped", horizon=12, swing_height=0.06)
    assert ctrl.planner.config.horizon == 12 and ctrl.config.swing_height == 0.06
    lip = make_controller("lip_dcm", "quadruped", replan_ticks=5, gait="walk")
    assert lip.planner.config.replan_ticks == 5 and lip.gait.name == "walk"
    with pytest.raises(ValueError, match="lip_dcm: unknown option.*horizon"):
        make_controller("lip_dcm", "quadruped", horizon=20)  # convex MPC's, meaningless to the LIP/ZMP planner
    with pytest.raises(ValueError, match="convex_mpc: stepping: gait_period must be"):
        make_controller("convex_mpc", "quadruped", gait_period=-1.0)


def test_a_plans_foothold_offsets_move_where_the_swing_feet_land():
    """A planner that moves the footholds (ForcePlan.foothold_offsets) moves the landings by as much:
    the same walk with every swing foot's target 3 cm forward and 1.5 cm left lands there."""
    def landings(offset):
        ctrl = make_controller("convex_mpc", "quadruped")
        plan, act, raw_of = ctrl.planner.plan, ctrl.act, ctrl._footholds
        swing_target, out = np.zeros((4, 2)), []  # each foot's own (stack) foothold at its last swing tick

        def moved(request):
            p = plan(request)
            if offset is not None:
                p.foothold_offsets = np.tile(offset, (4, 1))
            return p

        def footholds(state, command, stance, progress):
            raw = raw_of(state, command, stance, progress)
            swing_target[~stance] = raw[~stance, :2]
            return raw

        def acting(state, command):
            before = ctrl._landed().copy()
            result = act(state, command)
            for i in np.flatnonzero(ctrl._landed() & ~before):  # touched down at this tick
                out.append(state.foot_pos[i, :2] - swing_target[i])
            return result

        ctrl.planner.plan, ctrl._footholds, ctrl.act = moved, footholds, acting
        record = run_episode("quadruped", ctrl, "flat:vx=0.5,duration=3", seed=0)
        assert not record["fell"]
        return np.median(np.array(out), axis=0), len(out)

    base, n_base = landings(None)
    shifted, n_shifted = landings(np.array([0.03, 0.015]))
    assert n_base > 10 and n_shifted > 10
    np.testing.assert_allclose(shifted - base, [0.03, 0.015], atol=0.008)


def test_a_plan_with_bad_foothold_offsets_is_refused():
    """A NaN offset is a failed plan (counted, the fallback answers); a wrong shape is a bug, named
    in the episode's error."""
    ctrl = make_controller("convex_mpc", "quadruped")
    plan = ctrl.planner.plan

    def nan_offsets(request):
        p = plan(request)
        p.foothold_offsets = np.full((4, 2), np.nan)
        return p

    ctrl.planner.plan = nan_offsets
    record = run_episode("quadruped", ctrl, "flat:vx=0.3,duration=0.5", seed=0)
    assert record["solver_failures"] > 0 and record["error"] is None

    def wrong_shape(request):
        p = plan(request)
        p.foothold_offsets = np.zeros(3)
        return p

    ctrl.planner.plan = wrong_shape
    record = run_episode("quadruped", ctrl, "flat:vx=0.3,duration=0.5", seed=0)  # the runner records a bug
    assert "foothold_offsets must have shape (4, 2), got (3,)" in record["error"]


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, -2.5])
def test_a_swing_foothold_across_its_partner_is_moved_back_to_its_own_side(yaw):
    ctrl = make_controller("convex_mpc", "biped")
    assert lateral_partners(ctrl.spec) == [(0, 1, 1.0), (1, 0, -1.0)]
    left_axis = np.array([-math.sin(yaw), math.cos(yaw)])
    forward = np.array([math.cos(yaw), math.sin(yaw)])
    footholds = np.zeros((2, 3))
    footholds[0, :2] = 0.1 * forward - 0.05 * left_axis  # the left foot planned 5 cm right of the right one
    stance = np.array([False, True])
    ctrl._keep_sides(yaw, footholds, stance)
    across = footholds[0, :2] @ left_axis
    assert across == pytest.approx(ctrl._crossing_gap)  # on its side, the gap apart
    assert footholds[0, :2] @ forward == pytest.approx(0.1)  # fore and aft untouched
    ok = footholds.copy()
    ctrl._keep_sides(yaw, ok, stance)
    assert np.allclose(ok, footholds)  # a foothold already on its side stays where it is
