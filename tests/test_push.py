"""Pushes are physically what they claim: an impulse of m_total * dv on the torso, in the commanded
heading-frame direction. Measured on the whole robot's linear momentum in free flight (gravity off,
no contacts), where the push is the only external force."""

import math

import mujoco
import numpy as np
import pytest
from locobench.envs import LocomotionEnv, Push, PushConfig
from locobench.eval.runner import run_episode

ROBOTS = ("quadruped", "biped")
CASES = [  # dv (m/s), direction in the heading frame (deg), robot yaw (deg), start (s), duration (s)
    (0.5, 0.0, 0.0, 0.1, 0.1),
    (1.0, 90.0, 30.0, 0.06, 0.1),
    (0.75, 225.0, -60.0, 0.013, 0.05),  # starts between control steps, shorter than one
    (2.0, 180.0, 90.0, 0.2, 0.2),
]


def _momentum(m: mujoco.MjModel, d: mujoco.MjData, body: int) -> np.ndarray:
    mujoco.mj_subtreeVel(m, d)
    return m.body_subtreemass[body] * d.subtree_linvel[body].copy()


@pytest.mark.parametrize("robot", ROBOTS)
@pytest.mark.parametrize("dv,direction,yaw,start,duration", CASES)
def test_push_impulse_size_and_direction(robot, dv, direction, yaw, start, duration):
    push = PushConfig(pushes=(Push(dv=dv, dir_deg=direction, start_s=start, duration_s=duration),))
    env = LocomotionEnv(robot=robot, task="push", push=push, action_mode="motor", control_dt=0.02)
    env.reset(seed=0)
    m, d, spec = env.model, env.data, env.robot
    m.opt.gravity[:] = 0.0
    d.qpos[2] += 1.0  # in the air: no contact forces
    d.qpos[3:7] = [math.cos(math.radians(yaw) / 2), 0, 0, math.sin(math.radians(yaw) / 2)]
    mujoco.mj_forward(m, d)
    limp = np.zeros(5 * spec.n_joints)  # kp = kd = tau = 0: the joints carry no commanded torque
    p0 = _momentum(m, d, spec.torso_id)
    peak = 0.0
    while env.time < start + duration + 0.05:
        _, _, _, _, info = env.step(limp)
        peak = max(peak, float(np.linalg.norm(info["push_force"])))
    dp = _momentum(m, d, spec.torso_id) - p0
    impulse = spec.total_mass * dv
    assert np.linalg.norm(dp) == pytest.approx(impulse, rel=0.02)
    want = math.radians(yaw + direction)
    got = math.atan2(dp[1], dp[0])
    assert abs(math.degrees(math.atan2(math.sin(got - want), math.cos(got - want)))) < 2.0
    # horizontal push: no vertical impulse. The limp biped (dcmotors, implicitfast) shows up to
    # 2.3e-3 of it while its legs swing (measured; not its friction loss, not its armature)
    assert abs(dp[2]) < 5e-3 * impulse
    # the force is m dv / duration while it acts (the window rounds to whole physics steps)
    n_steps = max(1, round(duration / env.core.physics_dt))
    assert peak == pytest.approx(impulse / (n_steps * env.core.physics_dt), rel=1e-9)


def test_random_pushes_follow_their_config():
    cfg = PushConfig(random=True, interval_s=(0.5, 1.0), dv_range=(0.05, 0.15), duration_s=0.1)
    env = LocomotionEnv(robot="quadruped", task="push", push=cfg, max_episode_s=10.0)
    env.reset(seed=5)
    mass = env.robot.total_mass
    forces, starts, was_on = [], [], False
    for _ in range(500):
        _, _, term, _, info = env.step(np.zeros(12))
        on = bool(np.any(info["push_force"]))
        if on and not was_on:
            starts.append(info["time"])
            forces.append(np.linalg.norm(info["push_force"]))
        was_on = on
        if term:
            break
    assert len(starts) >= 3
    gaps = np.diff(starts)
    assert np.all(gaps >= 0.5 + 0.1 - 0.021) and np.all(gaps <= 1.0 + 0.1 + 0.021)
    dvs = np.array(forces) * 0.1 / mass
    assert np.all((dvs >= 0.05 - 1e-9) & (dvs <= 0.15 + 1e-9))


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["convex_mpc", "ilqg"])
def test_the_bipeds_legs_do_not_pass_through_each_other_after_a_sideways_push(controller):
    """Left and right legs collide: after a 0.5 m/s leftward push the stepping controllers passed one
    leg up to 43 mm through the other (and were scored as recovering) when they did not. A robot
    that recovers keeps its legs apart within 1 mm; one that falls tangles them by a few at most."""
    for seed in (0, 1):
        record = run_episode("biped", controller, "push:dv=0.5,dir=90", seed=seed)
        assert record["error"] is None
        assert record["leg_penetration_max_mm"] <= (1.0 if record["success"] else 5.0), (seed, record["failure"])
