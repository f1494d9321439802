"""The whole-body inverse-dynamics QP (controllers/whole_body_qp.py): its model is the physics' model,
its forces carry the robot, its torques stay inside the motors' envelope, and the biped's swing sole
clears the ground by what the plan asks."""

import mujoco
import numpy as np
import pytest
from locobench.controllers.leg_control import LegKinematics
from locobench.controllers.mpc_qp import ForceQPConfig
from locobench.controllers.srb import GRAVITY
from locobench.controllers.whole_body_qp import WholeBodyQP, WholeBodyTasks, WholeBodyWeights
from locobench.envs import JointCommand, LocomotionEnv
from locobench.envs.robots import load_robot


def _env_at(base_z: float, seed: int = 0, speed: float = 1.0) -> LocomotionEnv:
    """The biped at home with its base at `base_z` and random joint speeds up to `speed` (rad/s)."""
    env = LocomotionEnv(robot="biped", action_mode="motor", control_dt=0.002)
    env.reset(seed=seed)
    slot = env.core.slots[0]
    m, d = slot.model, slot.data
    d.qpos[2] = base_z
    rng = np.random.default_rng(seed)
    d.qvel[:] = 0.0
    d.qvel[6:] = rng.uniform(-speed, speed, m.nv - 6)
    d.qvel[3:6] = rng.uniform(-0.3 * speed, 0.3 * speed, 3)
    mujoco.mj_forward(m, d)
    return env


def _qp(spec, kin: LegKinematics) -> WholeBodyQP:
    half = spec.foot_size[0]
    cfg = ForceQPConfig(horizon=1, n_feet=2, per_foot=6, mu=0.6, fz_max=2.0 * spec.total_mass * GRAVITY,
                        sole_half_length=float(half[0]), sole_half_width=float(half[1]),
                        weight=spec.total_mass * GRAVITY, input_scale=10.0)
    return WholeBodyQP(kin, cfg, WholeBodyWeights())


def _tasks(stance, feet=None) -> WholeBodyTasks:
    return WholeBodyTasks(np.asarray(stance), np.zeros(3), np.zeros(3),
                          np.zeros((2, 6)) if feet is None else feet, np.zeros(12))


@pytest.mark.parametrize("speed", [0.0, 1.0])
def test_in_flight_its_torques_give_the_accelerations_it_predicts(speed):
    """Torques applied to the physics model (frictionloss off: the QP leaves dry friction out) give
    the QP's joint accelerations, and at rest the CoM falls at g whatever the tasks ask."""
    spec = load_robot("biped")
    env = _env_at(2.0, speed=speed)
    state = env.robot_state()
    kin = LegKinematics(spec)
    kin.update(state)
    qp = _qp(spec, kin)
    feet = np.array([[0.0, 0.0, 5.0, 0.0, 0.0, 0.0], [1.0, 0.0, 3.0, 0.0, 0.0, 0.0]])
    low, high = spec.torque_envelope(state.dq)
    result = qp.solve(state, _tasks([False, False], feet), low, high)
    assert result.ok
    raw_forces = qp._last[0][qp.nv:] * qp.cfg.input_scale  # OSQP's own solution, before the stance mask
    assert np.abs(raw_forces).max() < 0.05  # nothing to push on: the fz bounds zero every component
    m = mujoco.MjModel.from_xml_path(spec.mjcf)
    m.dof_frictionloss[:] = 0.0
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_ACTUATION
    d = mujoco.MjData(m)
    src = env.core.slots[0].data
    d.qpos[:], d.qvel[:] = src.qpos, src.qvel
    d.qfrc_applied[spec.dof_idx] = result.tau
    mujoco.mj_forward(m, d)
    assert d.ncon == 0
    np.testing.assert_allclose(result.qacc, d.qacc, atol=0.05 + 0.01 * np.abs(d.qacc).max())
    com_jac, com_bias = qp._com_terms()  # the CoM falls at g: J_com qdd + Jdot qd (exact, at any speed)
    np.testing.assert_allclose(com_jac @ result.qacc + com_bias, [0.0, 0.0, -GRAVITY], atol=0.02)
    if speed > 0.0:
        assert np.abs(com_bias).max() > 0.05  # the bias term is exercised, not zero


def test_jdot_qdot_of_a_sole_is_the_derivative_of_its_velocity_along_the_motion():
    """The bias acceleration the swing and stance tasks subtract: (J(q + qd h) - J(q)) qd / h."""
    spec = load_robot("biped")
    env = _env_at(2.0, speed=2.0)
    state = env.robot_state()
    kin = LegKinematics(spec)
    kin.update(state)
    qp = _qp(spec, kin)
    m, d = kin.model, kin.data
    site, body = spec.foot_site_ids[1], int(m.site_bodyid[spec.foot_site_ids[1]])
    bias = qp._jac_dot_qvel(d.site_xpos[site].copy(), body)
    h = 1e-6
    jac0 = kin.foot_jacobian(1).copy()
    d2 = mujoco.MjData(m)
    d2.qpos[:], d2.qvel[:] = d.qpos, d.qvel
    mujoco.mj_integratePos(m, d2.qpos, d.qvel, h)
    mujoco.mj_forward(m, d2)
    jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
    mujoco.mj_jacSite(m, d2, jacp, jacr, site)
    fd = (np.vstack([jacp, jacr]) - jac0) @ d.qvel / h
    assert np.abs(bias).max() > 0.5  # a real bias at 2 rad/s
    np.testing.assert_allclose(bias, fd, atol=1e-3 * max(1.0, np.abs(fd).max()))


def test_standing_its_forces_carry_the_weight_and_hold_the_robot_still():
    spec = load_robot("biped")
    env = LocomotionEnv(robot="biped", action_mode="motor", control_dt=0.002)
    env.reset(seed=0)
    kin = LegKinematics(spec)
    qp = None
    z0 = env.robot_state().base_pos[2]
    for _ in range(500):  # 1 s
        state = env.robot_state()
        kin.update(state)
        qp = qp or _qp(spec, kin)
        low, high = spec.torque_envelope(state.dq)
        result = qp.solve(state, _tasks([True, True]), low, high)
        assert result.ok
        zeros = np.zeros(spec.n_joints)
        env.advance(JointCommand(state.q.copy(), zeros, zeros, zeros, result.tau))
    state = env.robot_state()
    assert abs(result.forces[:, 2].sum() - spec.total_mass * GRAVITY) < 0.02 * spec.total_mass * GRAVITY
    assert abs(state.base_pos[2] - z0) < 0.005
    assert np.degrees(np.arccos(state.base_rot[2, 2])) < 1.0
    assert np.abs(state.dq).max() < 0.05


def test_its_torques_stay_inside_the_envelope_when_a_task_asks_too_much():
    spec = load_robot("biped")
    env = _env_at(spec.nominal_height)
    state = env.robot_state()
    kin = LegKinematics(spec)
    kin.update(state)
    qp = _qp(spec, kin)
    feet = np.zeros((2, 6))
    feet[1, :3] = [300.0, -200.0, 800.0]  # the right sole flung away
    low, high = spec.torque_envelope(state.dq)
    result = qp.solve(state, _tasks([True, False], feet), low, high)
    assert result.ok
    d = kin.data  # the torques the QP's own solution implies, before solve() clips them
    jc = np.vstack([kin.foot_jacobian(i) for i in range(2)])
    tau = (kin.mass_matrix[spec.dof_idx] @ result.qacc + (d.qfrc_bias - d.qfrc_passive)[spec.dof_idx]
           - jc[:, spec.dof_idx].T @ result.forces.ravel())
    assert np.all(tau <= high + 0.5) and np.all(tau >= low - 0.5)  # OSQP's tolerance on the torque rows
    assert np.isclose(tau, high, atol=0.5).any() or np.isclose(tau, low, atol=0.5).any()  # it did bind
    f = result.forces[0]  # the stance sole: friction pyramid and CoP inside the sole
    assert np.abs(f[:2]).max() <= 0.6 * f[2] + 1e-2
    half = spec.foot_size[0]
    rot = state.foot_rot[0]
    m_sole = rot.T @ f[3:]
    assert abs(m_sole[0]) <= half[1] * f[2] + 1e-2 and abs(m_sole[1]) <= half[0] * f[2] + 1e-2


def test_a_failing_qp_is_counted_and_answered_by_the_fallback():
    """Every 10th whole-body solve fails: each failure is counted, the fallback's torques (weight
    shared by the stance soles, Cartesian swing PD) carry that tick, and the biped keeps walking."""
    from locobench.controllers.registry import make_controller
    from locobench.controllers.whole_body_qp import WholeBodyResult
    from locobench.eval.runner import run_episode

    ctrl = make_controller("lip_dcm", "biped")
    reset = ctrl.reset
    failed = []

    def reset_with_a_failing_qp(spec, state):
        reset(spec, state)
        solve = ctrl.wbc.solve

        def sometimes_failing(*args):
            result = solve(*args)
            if len(ctrl.stats.solve_ms) % 10 == 9:
                failed.append(1)
                return WholeBodyResult(np.full(12, np.nan), result.forces, result.qacc, False, result.iterations)
            return result

        ctrl.wbc.solve = sometimes_failing

    ctrl.reset = reset_with_a_failing_qp
    record = run_episode("biped", ctrl, "flat:vx=0.3,duration=4", seed=0)
    assert record["success"], record
    assert record["solver_failures"] == len(failed) > 100
