"""`locobench bench`: env overhead against raw mj_step on the same model, measured in one run.

Every figure is the median over `repeats` timed blocks; each ratio compares two things timed in the
same process, one right after the other (this machine's timings are noisy).
"""

from __future__ import annotations

import time
from collections.abc import Callable

import gymnasium as gym
import mujoco
import numpy as np
from locobench.envs.locomotion_env import LocomotionEnv
from locobench.envs.registration import ENV_IDS


def _rate(fn: Callable[[], int]) -> float:
    """Work units done by fn per second."""
    t0 = time.perf_counter()
    n = fn()
    return n / (time.perf_counter() - t0)


def _raw_stepper(env: LocomotionEnv, steps: int) -> Callable[[], int]:
    """Raw mj_step on a copy of the env's own model, holding the home pose like a zero action."""
    model, data = env.model, mujoco.MjData(env.model)
    spec = env.robot
    ctrl = np.asarray(spec.kp) * spec.q_home

    def run() -> int:
        for k in range(steps):
            if k % 500 == 0:  # back to home every second, so the robot stays in its standing regime
                mujoco.mj_resetData(model, data)
                data.qpos[:] = spec.home_qpos
                data.ctrl[spec.actuator_idx] = ctrl
            mujoco.mj_step(model, data)
        return steps

    return run


def bench_robot(robot: str, num_envs: int = 64, repeats: int = 5, scale: float = 1.0) -> dict[str, float]:
    """Raw physics rate and the three env costs the foundation issue targets, for one robot."""
    env_id = next(k for k, v in ENV_IDS.items() if v["robot"] == robot and v["task"] == "flat")
    single = LocomotionEnv(robot=robot, command={"vx": 0.0})
    single.reset(seed=0)
    raw = _raw_stepper(single, int(4000 * scale))
    zero = np.zeros(single.action_space.shape)

    def single_steps() -> int:
        n = int(400 * scale)
        for _ in range(n):
            _, _, term, trunc, _ = single.step(zero)
            if term or trunc:
                single.reset()
        return n

    vec = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", command={"vx": 0.0})
    vec.reset(seed=0)
    vzero = np.zeros(vec.action_space.shape)

    def vec_steps() -> int:
        n = int(30 * scale)
        for _ in range(n):
            vec.step(vzero)
        return n * num_envs

    spec = single.robot
    hold = np.concatenate([spec.q_home, np.zeros(spec.n_joints), spec.kp, spec.kd, np.zeros(spec.n_joints)])

    def motor_stepper(**options) -> Callable[[], int]:
        env = LocomotionEnv(robot=robot, action_mode="motor", control_dt=0.002, command={"vx": 0.0}, **options)
        env.reset(seed=0)

        def run() -> int:
            n = int(4000 * scale)
            for _ in range(n):
                _, _, term, trunc, _ = env.step(hold)
                if term or trunc:
                    env.reset()
            return n

        return run

    motor_steps = motor_stepper()
    loop_steps = motor_stepper(reward=None)  # as run_episode configures it: no RL reward

    substeps = single.core.n_substeps
    timed = {"raw_steps_per_s": raw, "single_steps_per_s": single_steps, "vec_env_steps_per_s": vec_steps,
             "motor_steps_per_s": motor_steps, "loop_steps_per_s": loop_steps}
    out: dict[str, list[float]] = {k: [] for k in timed}
    for _ in range(repeats):  # interleaved, so drift in machine load hits all of them alike
        for name, fn in timed.items():
            out[name].append(_rate(fn))
    med = {k: float(np.median(v)) for k, v in out.items()}
    vec.close()
    raw_rate = med["raw_steps_per_s"]
    return {
        **med,
        "substeps": substeps,
        "vec_physics_fraction": med["vec_env_steps_per_s"] * substeps / raw_rate,
        "single_cost_ratio": (1.0 / med["single_steps_per_s"]) / (substeps / raw_rate),
        "motor_cost_ratio": raw_rate / med["motor_steps_per_s"],
        "loop_cost_ratio": raw_rate / med["loop_steps_per_s"],
    }


def bench_markdown(results: dict[str, dict[str, float]], num_envs: int) -> str:
    lines = [
        f"| robot | raw mj_step/s | batched N={num_envs} env steps/s (physics fraction, target >= 0.70) | "
        "single step() (cost / its raw steps, target <= 1.5) | motor step() at 0.002 s (cost / 1 raw step, "
        "target <= 3) | same, reward=None (the eval runner's loop) |",
        "|---|---|---|---|---|---|",
    ]
    for robot, r in results.items():
        lines.append(
            f"| {robot} | {r['raw_steps_per_s']:,.0f} | {r['vec_env_steps_per_s']:,.0f} "
            f"({r['vec_physics_fraction']:.2f}) | {r['single_steps_per_s']:,.0f}/s "
            f"({r['single_cost_ratio']:.2f}x) | {r['motor_steps_per_s']:,.0f}/s ({r['motor_cost_ratio']:.2f}x) | "
            f"{r['loop_steps_per_s']:,.0f}/s ({r['loop_cost_ratio']:.2f}x) |"
        )
    return "\n".join(lines)
