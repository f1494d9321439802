"""The JointCommand motor law is applied at every physics step, clipped to the motor's torque-speed envelope."""

import mujoco
import numpy as np
import pytest
from locobench.envs import JointCommand, LocomotionEnv

ROBOTS = ("quadruped", "biped")


@pytest.mark.parametrize("robot", ROBOTS)
def test_actuator_force_is_the_clipped_pd_law_at_every_physics_step(robot):
    """Install a command the way env.step does, then check each physics step of the interval."""
    env = LocomotionEnv(robot=robot, action_mode="motor", control_dt=0.01)  # 5 physics steps per command
    env.reset(seed=0)
    spec, d, slot = env.robot, env.data, env.core.slots[0]
    rng = np.random.default_rng(1)
    clipped = 0
    for _ in range(20):
        n = spec.n_joints
        cmd = JointCommand(spec.q_home + rng.uniform(-0.5, 0.5, n), rng.uniform(-2, 2, n), rng.uniform(0, 300, n),
                           rng.uniform(0, 5, n), rng.uniform(-30, 30, n))
        env.core.step(cmd.flat()[None])  # installs the command (and runs one control step)
        for _ in range(env.core.n_substeps):
            q, dq = d.qpos[spec.qpos_idx].copy(), d.qvel[spec.dof_idx].copy()
            mujoco.mj_step(env.model, d)
            want = cmd.kp * (cmd.q_des - q) + cmd.kd * (cmd.dq_des - dq) + cmd.tau_ff
            low, high = spec.torque_envelope(dq)
            clipped += int(np.sum((want < low) | (want > high)))
            np.testing.assert_allclose(d.actuator_force[spec.actuator_idx], np.clip(want, low, high), atol=1e-9)
        assert slot.ctrl is d.ctrl or np.shares_memory(slot.ctrl, d.ctrl)
    assert clipped > 0  # the draw exercised the torque limits


@pytest.mark.parametrize("robot", ROBOTS)
def test_env_step_applies_the_command_it_was_given(robot):
    """Through env.step: after one 0.002 s step the applied torque is the law at the old state."""
    env = LocomotionEnv(robot=robot, action_mode="motor", control_dt=0.002)
    env.reset(seed=0)
    spec, d = env.robot, env.data
    rng = np.random.default_rng(2)
    for _ in range(50):
        q, dq = d.qpos[spec.qpos_idx].copy(), d.qvel[spec.dof_idx].copy()
        cmd = JointCommand(spec.q_home + rng.uniform(-0.2, 0.2, spec.n_joints), np.zeros(spec.n_joints),
                           rng.uniform(20, 200, spec.n_joints), rng.uniform(0, 3, spec.n_joints),
                           rng.uniform(-10, 10, spec.n_joints))
        env.advance(cmd)
        want = np.clip(cmd.kp * (cmd.q_des - q) - cmd.kd * dq + cmd.tau_ff, *spec.torque_envelope(dq))
        np.testing.assert_allclose(d.actuator_force[spec.actuator_idx], want, atol=1e-9)


@pytest.mark.parametrize("flat_to", [0.0, 0.7])
def test_the_torque_speed_shape_is_the_line_or_flat_to_a_fraction_of_no_load_speed(flat_to):
    """Asked for more than any motor gives, at a fraction s of each motor's no-load speed: the
    published line gives (1 - s) of the peak torque, the flat shape the whole peak up to flat_to
    and the line from there to zero at the no-load speed."""
    from locobench.envs.motors import INPUTS, KD, KP, rated_speed

    env = LocomotionEnv(robot="quadruped", action_mode="motor", motor_flat_to=flat_to)
    env.reset(seed=0)
    m, d, a = env.model, env.data, env.robot.actuator_idx
    m.actuator_gainprm[a, KP] = m.actuator_gainprm[a, KD] = 0.0  # the feed-forward torque alone
    peak, no_load = m.actuator_forcerange[a, 1], rated_speed(m, a)
    d.ctrl[:] = 0.0
    d.ctrl[INPUTS * a + 2] = 10.0 * peak
    for s in (0.5, 0.85):
        d.qvel[env.robot.dof_idx] = s * no_load
        mujoco.mj_forward(m, d)
        line = np.clip((1.0 - s) / (1.0 - flat_to), 0.0, 1.0) * peak
        np.testing.assert_allclose(d.actuator_force[a], line, rtol=1e-9)


def test_a_motor_shape_past_the_no_load_speed_is_refused():
    with pytest.raises(ValueError, match="motor_flat_to must be in"):
        LocomotionEnv(robot="quadruped", motor_flat_to=0.95)
