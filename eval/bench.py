"""`locobench bench`: env step costs against raw mj_step on the same model and the same states.

Before every timed env step, each env's MjData is copied into a spare one and the raw physics of
that step (the same number of `mj_step`s, same model, same ctrl) is timed on the copy. The two
timings are interleaved step by step, so they see the same robot states (standing, falling, lying)
and the same machine load; the ratio is what the env adds. Figures are medians over `repeats`
blocks (this machine's timings are noisy).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from locobench.envs.core import LocomotionCore
from locobench.envs.locomotion_env import LocomotionEnv
from locobench.envs.types import JointCommand
from locobench.envs.vector_env import LocomotionVectorEnv


@dataclass
class Timing:
    env_s: float = 0.0
    raw_s: float = 0.0
    env_steps: int = 0

    @property
    def ratio(self) -> float:
        return self.env_s / self.raw_s


def _interleaved(core: LocomotionCore, step: Callable[[], object], steps: int) -> Timing:
    """Time `steps` calls of step() against raw mj_step on copies of every slot's data."""
    spares = [mujoco.MjData(slot.model) for slot in core.slots]
    timing = Timing()
    pc = time.perf_counter
    k = core.n_substeps
    for _ in range(steps):
        for i, slot in enumerate(core.slots):
            if spares[i].model is not slot.model:  # a reset onto new terrain swaps the model
                spares[i] = mujoco.MjData(slot.model)
            mujoco.mj_copyData(spares[i], slot.model, slot.data)
        t0 = pc()
        for slot, spare in zip(core.slots, spares, strict=True):
            mujoco.mj_step(slot.model, spare, k)
        t1 = pc()
        step()
        t2 = pc()
        timing.raw_s += t1 - t0
        timing.env_s += t2 - t1
        timing.env_steps += core.num_envs
    return timing


def _single(robot: str, action_mode: str, control_dt: float, loop: bool = False
            ) -> tuple[LocomotionCore, Callable[[], None]]:
    """A single env and a step function that holds home (and resets after a fall); `loop` uses the
    control-loop path advance() instead of step()."""
    env = LocomotionEnv(robot=robot, action_mode=action_mode, control_dt=control_dt, command={"vx": 0.0})
    env.reset(seed=0)
    spec = env.robot
    if action_mode == "position":
        action = np.zeros(spec.n_joints)
    else:  # hold home with the default gains, like a zero position action
        action = np.concatenate([spec.q_home, np.zeros(spec.n_joints), spec.kp, spec.kd, np.zeros(spec.n_joints)])
    command = JointCommand.from_flat(action, spec.n_joints) if loop else None

    def step() -> None:
        term, trunc = env.advance(command) if loop else env.step(action)[2:4]
        if term or trunc:
            env.reset()

    return env.core, step


def bench_robot(robot: str, num_envs: int = 64, repeats: int = 5, scale: float = 1.0) -> dict[str, float]:
    """The three env costs with targets (README, BENCHMARKS.md) and the runner's loop, for one robot."""
    vec = LocomotionVectorEnv(num_envs=num_envs, robot=robot, task="flat", command={"vx": 0.0})  # any robot
    vec.reset(seed=0)
    vzero = np.zeros(vec.action_space.shape)
    cases = {
        "vec": (vec.core, lambda: vec.step(vzero), int(20 * scale)),
        "single": (*_single(robot, "position", 0.02), int(300 * scale)),
        "motor": (*_single(robot, "motor", 0.002), int(3000 * scale)),
        "loop": (*_single(robot, "motor", 0.002, loop=True), int(3000 * scale)),
    }
    results: dict[str, list[Timing]] = {name: [] for name in cases}
    for _ in range(repeats):  # interleaved blocks: drift in machine load hits every case alike
        for name, (core, step, steps) in cases.items():
            results[name].append(_interleaved(core, step, steps))
    vec.close()
    out: dict[str, float] = {}
    for name, timings in results.items():
        out[f"{name}_ratio"] = float(np.median([t.ratio for t in timings]))
        out[f"{name}_steps_per_s"] = float(np.median([t.env_steps / t.env_s for t in timings]))
        out[f"{name}_raw_steps_per_s"] = float(np.median(
            [t.env_steps * cases[name][0].n_substeps / t.raw_s for t in timings]))
    out["vec_physics_fraction"] = 1.0 / out["vec_ratio"]
    return out


def bench_markdown(results: dict[str, dict[str, float]], num_envs: int) -> str:
    lines = [
        f"| robot | raw mj_step/s | batched N={num_envs}, position, 0.02 s: env steps/s (fraction of raw physics, "
        "target >= 0.70) | single step(), position, 0.02 s (cost / its 10 raw steps, target <= 1.5) | "
        "single step(), motor, 0.002 s (cost / 1 raw step, target <= 3) | advance(), motor, 0.002 s: no obs/reward "
        "(the eval runner's control loop) |",
        "|---|---|---|---|---|---|",
    ]
    for robot, r in results.items():
        lines.append(
            f"| {robot} | {r['motor_raw_steps_per_s']:,.0f} | {r['vec_steps_per_s']:,.0f} "
            f"({r['vec_physics_fraction']:.2f}) | {r['single_steps_per_s']:,.0f}/s ({r['single_ratio']:.2f}x) | "
            f"{r['motor_steps_per_s']:,.0f}/s ({r['motor_ratio']:.2f}x) | "
            f"{r['loop_steps_per_s']:,.0f}/s ({r['loop_ratio']:.2f}x) |"
        )
    return "\n".join(lines)


# the controllers of the controller table, each timed walking on flat ground at its robot's
# nominal speed (RobotBenchmark.mismatch_vx); `ppo` only where a default policy ships
BENCH_CONTROLLERS = ("convex_mpc", "lip_dcm", "nmpc", "ilqg", "ppo")


def controller_cases(robots: list[str]) -> list[tuple[str, str, str]]:
    """The (robot, controller, scenario) cases of the controller table for these robots (shipped or
    a user's), robot by robot."""
    from locobench.controllers.ppo import shipped_policy
    from locobench.envs.robots import load_robot
    from locobench.eval.robot_benchmark import benchmark_of

    cases = []
    for robot in robots:
        spec = load_robot(robot)
        scenario = f"flat:vx={benchmark_of(spec).mismatch_vx:g},duration=10"
        cases += [(robot, c, scenario) for c in BENCH_CONTROLLERS if c != "ppo" or shipped_policy(spec).exists()]
    return cases


def _controller_run(robot: str, controller: str, scenario: str, seed: int) -> dict[str, float]:
    """One episode's solve and act() timings and its real-time factor (physics + control)."""
    from locobench.controllers.registry import make_controller
    from locobench.eval.runner import run_episode

    ctrl = make_controller(controller, robot)  # built (and its C compiled) before the episode's clock starts
    record = run_episode(robot, ctrl, scenario, seed=seed)
    s = ctrl.stats
    return {
        "solve_ms_median": float(np.median(s.solve_ms)) if s.solve_ms else float("nan"),
        "solve_ms_p95": float(np.percentile(s.solve_ms, 95)) if s.solve_ms else float("nan"),
        "tick_act_ms_median": float(np.median(s.solve_tick_act_ms)) if s.solve_tick_act_ms else float("nan"),
        "tick_act_ms_p95": (float(np.percentile(s.solve_tick_act_ms, 95)) if s.solve_tick_act_ms
                            else float("nan")),
        "act_ms_median": float(np.median(s.act_ms)),
        "act_ms_p95": float(np.percentile(s.act_ms, 95)),
        "real_time_factor": record["duration_s"] / record["wall_s"],
        "success": float(record["success"]),
    }


def bench_controllers(cases: list[tuple[str, str, str]], repeats: int = 3) -> list[dict[str, float]]:
    """Per (robot, controller, scenario) case: the medians over `repeats` episodes (seeds 0, 1, ...)
    of its solve and act() timings and real-time factor, and the real-time factor's lowest and
    highest episode.

    The episodes run in rounds, round r being seed r of every case in turn: this machine's speed
    drifts by up to 2x within minutes, and back-to-back repeats of one case put a slow spell on
    that row alone, where rounds spread it over every row."""
    runs: list[list[dict[str, float]]] = [[] for _ in cases]
    for seed in range(repeats):
        for i, (robot, controller, scenario) in enumerate(cases):
            runs[i].append(_controller_run(robot, controller, scenario, seed))
    out = []
    for case_runs in runs:
        row = {k: float(np.median([r[k] for r in case_runs])) for k in case_runs[0]}
        rtf = [r["real_time_factor"] for r in case_runs]
        row["real_time_factor_low"], row["real_time_factor_high"] = min(rtf), max(rtf)
        out.append(row)
    return out


def bench_controller(robot: str, controller: str, scenario: str, repeats: int = 3) -> dict[str, float]:
    """bench_controllers for one case."""
    return bench_controllers([(robot, controller, scenario)], repeats)[0]


def controller_markdown(results: list[tuple[str, str, str, dict[str, float]]]) -> str:
    lines = [
        "| robot | controller | scenario | QP solve median ms | QP solve p95 ms | "
        "act() median / p95 at solve ticks, ms | act() median / p95 all ticks, ms | "
        "real-time factor (physics + control): median (lowest–highest episode) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for robot, controller, scenario, r in results:
        rtf = f"{r['real_time_factor']:.1f} ({r['real_time_factor_low']:.1f}–{r['real_time_factor_high']:.1f})"
        lines.append(f"| {robot} | {controller} | `{scenario}` | {_ms(r['solve_ms_median'])} | "
                     f"{_ms(r['solve_ms_p95'])} | {_ms(r['tick_act_ms_median'])} / {_ms(r['tick_act_ms_p95'])} | "
                     f"{r['act_ms_median']:.2f} / {r['act_ms_p95']:.2f} | {rtf} |")
    return "\n".join(lines)


def _ms(value: float) -> str:
    """A timing cell: '–' for a controller without that phase (no QP, no solve ticks)."""
    return "–" if np.isnan(value) else f"{value:.2f}"


def bench_training(robot: str, framework: str, num_envs: int = 64, iterations: int = 4) -> dict[str, float]:
    """Collection throughput while training (wall time of learn() minus the PPO updates) against the
    batched env stepped alone with zero actions, in the same process."""
    import torch
    from locobench.training.config import PPOConfig, rsl_rl_train_config
    from locobench.training.train import training_env

    torch.set_num_threads(1)
    ppo = PPOConfig(num_envs=num_envs)
    env_cfg = training_env(robot, "flat")
    updates: list[float] = []

    def timed(update):
        def run(*args, **kwargs):
            t0 = time.perf_counter()
            try:
                return update(*args, **kwargs)
            finally:
                updates.append(time.perf_counter() - t0)
        return run

    if framework == "rsl_rl":
        from locobench.training.rsl_rl_env import LocomotionRslRlVecEnv
        from rsl_rl.runners import OnPolicyRunner

        env = LocomotionRslRlVecEnv(env_cfg, num_envs, seed=0)
        runner = OnPolicyRunner(env, rsl_rl_train_config(ppo), log_dir=None, device="cpu")
        runner.alg.update = timed(runner.alg.update)
        task, learn = env.task, lambda: runner.learn(iterations)
    else:
        from locobench.training.sb3_env import LocomotionSB3VecEnv
        from stable_baselines3 import PPO

        venv = LocomotionSB3VecEnv(env_cfg, num_envs, seed=0)
        model = PPO("MlpPolicy", venv, n_steps=ppo.steps_per_env, batch_size=num_envs * ppo.steps_per_env // 4,
                    n_epochs=ppo.epochs, device="cpu", seed=0,
                    policy_kwargs={"net_arch": list(ppo.hidden), "activation_fn": torch.nn.ELU})
        model.train = timed(model.train)
        task, learn = venv.task, lambda: model.learn(iterations * num_envs * ppo.steps_per_env)
    t0 = time.perf_counter()
    learn()
    total = time.perf_counter() - t0
    steps = iterations * num_envs * ppo.steps_per_env
    collection = steps / (total - sum(updates))
    zero = np.zeros((num_envs, task.core.n_action))
    t0 = time.perf_counter()
    for _ in range(ppo.steps_per_env * 2):
        task.step(zero)
    alone = ppo.steps_per_env * 2 * num_envs / (time.perf_counter() - t0)
    return {"collection_steps_per_s": collection, "env_steps_per_s": alone, "fraction": collection / alone,
            "overall_steps_per_s": steps / total}


def training_markdown(results: list[tuple[str, str, dict[str, float]]], num_envs: int) -> str:
    lines = [f"| robot | framework | collection env steps/s while training (N={num_envs}) | batched env alone | "
             "fraction (target >= 0.60) | overall incl. PPO updates |", "|---|---|---|---|---|---|"]
    for robot, framework, r in results:
        lines.append(f"| {robot} | {framework} | {r['collection_steps_per_s']:,.0f} | {r['env_steps_per_s']:,.0f} | "
                     f"{r['fraction']:.2f} | {r['overall_steps_per_s']:,.0f} |")
    return "\n".join(lines)
