"""`locobench train`: PPO on the batched env with stable-baselines3 or rsl-rl-lib.

Writes into OUT: the framework's checkpoints (resumable), TensorBoard logs, `policy.pt` (the
framework-neutral checkpoint the `ppo` controller loads) and `train.json` (config, steps, wall time,
final evaluation).
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from locobench.controllers.ppo import ACTIVATIONS, save_policy
from locobench.envs.core import EnvConfig
from locobench.envs.gait_clock import GaitClock
from locobench.envs.observations import ObservationConfig, actor_size
from locobench.envs.rewards import RewardConfig
from locobench.envs.robots import load_robot
from locobench.envs.tasks import CommandConfig, PushConfig
from locobench.envs.terrain import TerrainConfig
from locobench.training.config import PPOConfig, rsl_rl_train_config
from locobench.training.curriculum import TerrainCurriculum
from locobench.training.overrides import apply, check_assignments
from locobench.training.recipe import RobotTraining, training_of
from tqdm import tqdm

FRAMEWORKS = ("sb3", "rsl_rl")
TASKS = ("flat", "rough")


@dataclass(frozen=True)
class TrainConfig:
    robot: str
    framework: str = "rsl_rl"
    task: str = "flat"
    steps: int = 10_000_000  # environment steps (all envs together)
    seed: int = 0
    ppo: PPOConfig = field(default_factory=PPOConfig)
    # `--set section.field=value` (training/overrides.py): applied over the recipe's defaults, and
    # recorded with the run so a resumed segment can be checked against the same recipe
    overrides: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        check_assignments(self.overrides)
        object.__setattr__(self, "overrides", tuple(self.overrides))
        object.__setattr__(self, "ppo", apply(self.ppo, "ppo", self.overrides))
        if self.framework not in FRAMEWORKS:
            raise ValueError(f"unknown framework {self.framework!r}; expected one of: {', '.join(FRAMEWORKS)}")
        if self.task not in TASKS:
            raise ValueError(f"unknown training task {self.task!r}; expected one of: {', '.join(TASKS)}")
        if self.steps < 1:
            raise ValueError(f"steps must be >= 1, got {self.steps}")
        load_robot(self.robot)
        training_env(self.robot, self.task, self.overrides)  # every other section's fields, checked now
        apply(robot_training(self.robot, self.overrides).curriculum, "curriculum", self.overrides)  # any task


# s: the benchmark's own step. At 0.004 s (MuJoCo Playground's) riser contacts differed from the
# benchmark's: one checkpoint covered 4.46 m at 0.004 s against 3.54 m at 0.002 s on 5 cm stairs
TRAINING_PHYSICS_DT = 0.002
TRAINING_REWARD = RewardConfig(feet_air_time=0.0)  # gait_contact, feet_clearance: per robot (RobotTraining)


def training_env(robot: str, task: str, overrides: Sequence[str] = ()) -> EnvConfig:
    """The training distribution: sampled commands, a gait clock, random pushes through the
    benchmark's push mechanism, and domain randomisation of friction, torso payload (+-8 % of the
    mass) and motor strength (legged_gym's ranges, REFERENCES.md). The ground is flat; `rough`
    adds the terrain curriculum (`training_curriculum`), which sets each episode's terrain.

    The gait clock (envs/gait_clock.py) is what makes stepping learnable on two CPU cores; the
    physics step is the benchmark's, so the policy meets the contacts it is evaluated on."""
    from locobench.controllers.gait import GAIT_TABLES
    from locobench.controllers.profiles import profile_for

    spec = load_robot(robot)
    mass = spec.total_mass
    choice = robot_training(robot, overrides)
    gaits = GAIT_TABLES[profile_for(spec).gait_table]
    if choice.gait not in gaits:
        raise ValueError(f"training.gait {choice.gait!r} is not a gait of {spec.name!r}; expected one of: "
                         f"{', '.join(gaits)}")
    gait = gaits[choice.gait]
    if task not in TASKS:
        raise ValueError(f"unknown training task {task!r}; expected one of: {', '.join(TASKS)}")
    reward = replace(TRAINING_REWARD, clearance_target=choice.clearance, tracking_sigma=choice.tracking_sigma,
                     gait_contact=choice.gait_weights[0], feet_clearance=choice.gait_weights[1],
                     base_height=choice.base_height, feet_swing_height=choice.swing_height,
                     feet_stumble=choice.stumble)
    env = EnvConfig(
        robot=robot, task="push", control_dt=0.02, physics_dt=TRAINING_PHYSICS_DT, max_episode_s=20.0,
        command=CommandConfig(sample=True, resample_s=5.0, ranges=choice.command_ranges, ramp_s=0.5),
        push=PushConfig(random=True, interval_s=(4.0, 8.0), dv_range=choice.push_dv, duration_s=0.1),
        terrain=TerrainConfig(type="flat"), friction=(0.5, 1.25), added_mass=(-0.08 * mass, 0.08 * mass),
        motor_strength=(0.9, 1.1),
        init_joint_noise=0.05, gait_clock=GaitClock(gait.period, gait.offsets, gait.duty),
        reward=apply(reward, "reward", overrides),
    )
    return apply(env, "env", overrides)


def robot_training(robot: str, overrides: Sequence[str] = ()) -> RobotTraining:
    """The robot's training choices (its module's `training()`, or the scaled default:
    training/recipe.py) with any `training.*` overrides."""
    return apply(training_of(load_robot(robot)), "training", overrides)


def training_curriculum(robot: str, task: str, overrides: Sequence[str] = ()) -> TerrainCurriculum | None:
    """The terrain curriculum of `rough` (training/curriculum.py); `flat` has none."""
    if task != "rough":
        return None
    return apply(robot_training(robot, overrides).curriculum, "curriculum", overrides)


class _Progress:
    """A tqdm bar over environment steps, advanced by the adapters' step hook."""

    def __init__(self, total: int, initial: int = 0):
        self.bar = tqdm(total=total, initial=initial, unit="step", desc="training", unit_scale=True)

    def __call__(self, n: int) -> None:
        self.bar.update(n)

    def close(self) -> None:
        self.bar.close()


def train(cfg: TrainConfig, out: Path, resume: Path | None = None, evaluate: bool = True) -> dict[str, Any]:
    """Train, export policy.pt, evaluate it briefly; returns (and writes) the run's summary.

    Ctrl-C (or SIGTERM through the CLI) ends training early without losing it: the last iteration
    is checkpointed and exported as usual, and the summary says `interrupted`."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file; give a directory for the run")
    if resume is not None and not Path(resume).is_file():
        raise FileNotFoundError(f"no checkpoint to resume at {resume}")
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(cfg.seed)
    torch.set_num_threads(1)
    env_cfg = training_env(cfg.robot, cfg.task, cfg.overrides)
    per_iteration = cfg.ppo.num_envs * cfg.ppo.steps_per_env
    iterations = max(1, math.ceil(cfg.steps / per_iteration))
    run = _train_rsl_rl if cfg.framework == "rsl_rl" else _train_sb3
    network, done_iterations, metrics, wall, interrupted = run(cfg, env_cfg, out, resume, iterations)
    meta = policy_meta(cfg.robot, cfg.framework, cfg.task, done_iterations, per_iteration, cfg.seed, wall, metrics,
                       cfg.overrides)
    save_policy(out / "policy.pt", network, meta)
    summary: dict[str, Any] = {**meta, "config": _jsonable(asdict(cfg)), "policy": str(out / "policy.pt"),
                               "resumed_from": None if resume is None else str(resume), "interrupted": interrupted}
    if evaluate and not interrupted:
        summary["evaluation"] = _evaluate(cfg.robot, out / "policy.pt")
    (out / "train.json").write_text(json.dumps(summary, indent=2))
    return summary


def policy_meta(robot: str, framework: str, task: str, iterations: int, per_iteration: int, seed: int,
                wall_s: float | None, metrics: dict[str, float], overrides: Sequence[str] = ()) -> dict[str, Any]:
    """What policy.pt records about its training; `observation` and `gait_clock` are what the ppo
    controller rebuilds the policy's observation from."""
    env_cfg = training_env(robot, task, overrides)
    return {"robot": robot, "framework": framework, "task": task, "control_dt": env_cfg.control_dt,
            "overrides": list(overrides),
            "action_scale": load_robot(robot).action_scale,
            "iterations": iterations, "env_steps": iterations * per_iteration, "seed": seed,
            "wall_s": wall_s, "machine": f"{platform.machine()}, {os.cpu_count()} cores", "metrics": metrics,
            "observation": _jsonable(asdict(env_cfg.observation)),
            "gait_clock": None if env_cfg.gait_clock is None else _jsonable(asdict(env_cfg.gait_clock))}


def _rsl_rl_runner_class() -> type:
    from rsl_rl.runners import OnPolicyRunner

    class TimedRunner(OnPolicyRunner):
        """rsl-rl's runner whose checkpoints also carry
        - the training wall time so far (resumed segments included; None once unknown), so a policy
          trained in several sittings reports its whole cost;
        - the run's identity (`run`: robot, task, env count, seed and the policy-meta fields the ppo
          controller needs), so `export_checkpoint` describes the policy as it was trained;
        - the terrain curriculum's levels, so a resumed rough run does not start again at level 0."""

        prior_wall_s: float | None = 0.0
        started: float = 0.0
        run: dict | None = None

        def wall_s(self) -> float | None:
            return None if self.prior_wall_s is None else self.prior_wall_s + time.perf_counter() - self.started

        def save(self, path: str, infos: dict | None = None) -> None:
            extra: dict = {"wall_s": self.wall_s(), "run": self.run}
            curriculum = self.env.task.curriculum
            if curriculum is not None:
                extra["terrain_levels"] = curriculum.level.tolist()
                extra["terrain_types"] = list(curriculum.curriculum.types)
            super().save(path, {**(infos or {}), **extra})

        def restore_levels(self, infos: dict) -> None:
            state, levels = self.env.task.curriculum, infos.get("terrain_levels")
            if state is None or levels is None:
                return
            same = (len(levels) == len(state.level)
                    and infos.get("terrain_types") == list(state.curriculum.types))
            if not same:
                print("locobench train: the checkpoint's terrain curriculum (types or env count) differs from "
                      "this run's; levels start again at the start level", file=sys.stderr)
                return
            state.level[:] = np.clip(levels, 0, state.curriculum.levels - 1)
            self.env.task.reset()  # the first episodes on the restored levels

    return TimedRunner


def _run_identity(cfg: TrainConfig) -> dict[str, Any]:
    meta = policy_meta(cfg.robot, cfg.framework, cfg.task, 0, 0, cfg.seed, None, {}, cfg.overrides)
    return {"robot": cfg.robot, "task": cfg.task, "num_envs": cfg.ppo.num_envs, "seed": cfg.seed,
            "physics_dt": training_env(cfg.robot, cfg.task, cfg.overrides).physics_dt,
            **{k: meta[k] for k in ("action_scale", "control_dt", "observation", "gait_clock", "overrides")}}


def _train_rsl_rl(cfg: TrainConfig, env_cfg: EnvConfig, out: Path, resume: Path | None,
                  iterations: int) -> tuple[Any, int, dict[str, float], float | None, bool]:
    from locobench.training.export import from_rsl_rl
    from locobench.training.rsl_rl_env import LocomotionRslRlVecEnv

    env = LocomotionRslRlVecEnv(env_cfg, cfg.ppo.num_envs, seed=cfg.seed,
                                curriculum=training_curriculum(cfg.robot, cfg.task, cfg.overrides))
    runner = _rsl_rl_runner_class()(env, rsl_rl_train_config(cfg.ppo), log_dir=str(out / "logs"), device="cpu")
    runner.run = _run_identity(cfg)
    if resume is not None:
        infos = _load_rsl_rl(runner, resume)
        _check_same_recipe(resume, infos.get("run"), cfg)
        runner.prior_wall_s = infos.get("wall_s")  # None: a checkpoint that did not record it
        runner.restore_levels(infos)
    per_iteration = cfg.ppo.num_envs * cfg.ppo.steps_per_env
    start = _completed(runner)
    progress = _Progress((start + iterations) * per_iteration, start * per_iteration)
    env.task.on_step = progress
    runner.started = time.perf_counter()
    interrupted = False
    try:
        runner.learn(iterations)
    except KeyboardInterrupt:
        interrupted = True
        if runner.current_learning_iteration is not None:  # None: stopped within the first iteration
            (out / "logs").mkdir(exist_ok=True)  # rsl-rl makes it only once its logger starts
            runner.save(str(out / "logs" / f"model_{runner.current_learning_iteration}.pt"))
    finally:
        progress.close()
    actor = runner.alg.actor
    actor.eval()
    metrics = {"action_std": _rsl_rl_action_std(actor)}
    return from_rsl_rl(actor, cfg.ppo.activation), _completed(runner), metrics, runner.wall_s(), interrupted


def _check_same_recipe(checkpoint: Path, run: Any, cfg: TrainConfig) -> None:
    """A resumed segment must train the recipe its checkpoint was trained with (checkpoints from
    before --set existed carry no overrides: the defaults; those from before the physics step was
    recorded are not checked for it)."""
    run = run if isinstance(run, dict) else {}
    physics_dt = training_env(cfg.robot, cfg.task, cfg.overrides).physics_dt
    if run.get("physics_dt") is not None and abs(run["physics_dt"] - physics_dt) > 1e-12:
        raise ValueError(f"{checkpoint} was trained at {run['physics_dt']} s physics, this run has {physics_dt} s: "
                         f"a resumed run keeps its recipe (start a new --out for a branch)")
    before = list(run.get("overrides") or [])
    if before != list(cfg.overrides):
        raise ValueError(f"{checkpoint} was trained with --set {before or 'nothing'}, this run has "
                         f"{list(cfg.overrides) or 'nothing'}: a resumed run keeps its recipe (start a new --out "
                         f"for a branch)")


def _completed(runner: Any) -> int:
    """Iterations done: rsl-rl 6 keeps the index of the last finished one (None before the first)."""
    return _iterations_done("the runner", runner.current_learning_iteration)


def _load_rsl_rl(runner: Any, checkpoint: Path) -> dict[str, Any]:
    """rsl-rl's `runner.load`, but reading the file with weights_only=True (runner.load unpickles
    with code execution); returns the checkpoint's infos."""
    from locobench.training.checkpoints import RSL_RL_CHECKPOINT, read_rsl_rl_checkpoint

    saved = read_rsl_rl_checkpoint(checkpoint)
    try:
        runner.alg.load(saved, None, True)
        runner.current_learning_iteration = int(saved["iter"])
    except (KeyError, RuntimeError, TypeError, ValueError) as exc:
        raise ValueError(f"{checkpoint} does not fit this run as {RSL_RL_CHECKPOINT}: "
                         f"{str(exc).strip().splitlines()[0]}") from exc
    infos = saved.get("infos")
    return infos if isinstance(infos, dict) else {}


def _rsl_rl_action_std(actor: torch.nn.Module) -> float:
    """Mean action std from the Gaussian's parameter (the distribution object exists only after an act)."""
    for name, param in actor.named_parameters():
        if name.endswith("log_std_param"):
            return float(torch.exp(param.detach()).mean())
        if name.endswith("std_param"):
            return float(param.detach().abs().mean())
    raise ValueError("the rsl-rl actor has no std parameter")


def _train_sb3(cfg: TrainConfig, env_cfg: EnvConfig, out: Path, resume: Path | None,
               iterations: int) -> tuple[Any, int, dict[str, float], float | None, bool]:
    from locobench.training.export import from_sb3
    from locobench.training.sb3_env import LocomotionSB3VecEnv
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback

    p = cfg.ppo
    venv = LocomotionSB3VecEnv(env_cfg, p.num_envs, seed=cfg.seed,
                               curriculum=training_curriculum(cfg.robot, cfg.task, cfg.overrides))

    class EpisodeLog(BaseCallback):
        """The env's per-term reward and curriculum means into SB3's logger (TensorBoard)."""

        def _on_step(self) -> bool:
            for key, value in venv.last_log.items():
                self.logger.record_mean(f"episode{key}", value)
            venv.last_log = {}
            return True

    prior_wall: float | None = 0.0
    if resume is not None:
        from locobench.training.checkpoints import load_sb3_for_resume

        model = load_sb3_for_resume(resume, venv, p.hidden, p.activation, p.learning_rate, p.clip, out / "logs")
        prior_wall = _sb3_wall(resume)
        sidecar = _sb3_sidecar(resume)  # final saves only: periodic SB3 checkpoints cannot be checked
        if sidecar is not None:
            _check_same_recipe(resume, sidecar.get("run"), cfg)
    else:
        activation = ACTIVATIONS[p.activation]
        batch = p.num_envs * p.steps_per_env // p.minibatches
        model = PPO("MlpPolicy", venv, n_steps=p.steps_per_env, batch_size=batch,
                    n_epochs=p.epochs, learning_rate=p.learning_rate, gamma=p.gamma, gae_lambda=p.lam,
                    clip_range=p.clip, ent_coef=p.entropy_coef, target_kl=2 * p.desired_kl, seed=cfg.seed,
                    tensorboard_log=str(out / "logs"), device="cpu",
                    policy_kwargs={"net_arch": list(p.hidden), "activation_fn": activation})
    per_iteration = p.num_envs * p.steps_per_env
    start = model.num_timesteps // per_iteration
    progress = _Progress((start + iterations) * per_iteration, start * per_iteration)
    venv.task.on_step = progress
    checkpoints = CheckpointCallback(save_freq=max(1, p.save_interval * p.steps_per_env), save_path=str(out / "logs"),
                                     name_prefix="model")
    t0 = time.perf_counter()
    interrupted = False
    try:
        model.learn(total_timesteps=iterations * per_iteration, reset_num_timesteps=resume is None,
                    callback=[checkpoints, EpisodeLog()])
    except KeyboardInterrupt:
        interrupted = True
    finally:
        progress.close()
    wall = None if prior_wall is None else prior_wall + time.perf_counter() - t0
    final = out / "logs" / f"model_{model.num_timesteps}_steps"
    model.save(str(final))
    # SB3's zip has no room for them: a sidecar with the wall time and the recipe, read back on --resume
    final.with_suffix(".wall.json").write_text(json.dumps({"wall_s": wall, "run": _run_identity(cfg)}))
    metrics = {"action_std": float(torch.exp(model.policy.log_std.detach()).mean())}
    return from_sb3(model, p.activation), model.num_timesteps // per_iteration, metrics, wall, interrupted


def _sb3_sidecar(checkpoint: Path) -> dict[str, Any] | None:
    """The sidecar of an SB3 checkpoint (wall time, run identity), if one was written (final saves only)."""
    sidecar = checkpoint.with_suffix("").with_suffix(".wall.json") if checkpoint.suffix == ".zip" else None
    if sidecar is None or not sidecar.exists():
        return None
    saved = json.loads(sidecar.read_text())
    return saved if isinstance(saved, dict) else None


def _sb3_wall(checkpoint: Path) -> float | None:
    """Training wall time up to an SB3 checkpoint, if its sidecar recorded it."""
    wall = (_sb3_sidecar(checkpoint) or {}).get("wall_s")
    return None if wall is None else float(wall)


def export_checkpoint(checkpoint: Path, out: Path, robot: str | None = None, task: str | None = None,
                      num_envs: int | None = None, seed: int | None = None, fmt: str = "locobench") -> dict[str, Any]:
    """A policy file (`fmt`: locobench, torchscript or onnx, with its contract beside it) from a
    framework checkpoint (rsl-rl model_N.pt or SB3 .zip): a `locobench train` run that was stopped,
    an earlier iteration, or an SB3 run of a plain `gym.make` env. Returns the meta it wrote.

    rsl-rl checkpoints of this version describe their run (robot, task, env count, seed and the
    observation and action scale the policy was trained with), and those win: a value given here
    that contradicts them is an error. Older rsl-rl and SB3 checkpoints do not, so `robot` is then
    required and the rest is the current code's (SB3's env count comes from the model)."""
    from locobench.controllers.policy_contract import native_contract
    from locobench.controllers.torch_files import is_sb3_zip
    from locobench.training.checkpoints import read_rsl_rl_checkpoint, read_sb3_zip
    from locobench.training.export import from_rsl_rl_checkpoint
    from locobench.training.policy_formats import write_policy

    given = {"robot": robot, "task": task, "num_envs": num_envs, "seed": seed}
    if is_sb3_zip(checkpoint):
        sb3 = read_sb3_zip(checkpoint)
        network, framework, run = sb3.network, "sb3", {"num_envs": sb3.n_envs}
        done_steps, wall, last_iter = sb3.num_timesteps, _sb3_wall(checkpoint), None
        rollout = sb3.n_steps
    else:
        saved = read_rsl_rl_checkpoint(checkpoint)
        infos = saved.get("infos") if isinstance(saved.get("infos"), dict) else {}
        run, wall, done_steps, last_iter = dict(infos.get("run") or {}), infos.get("wall_s"), None, saved["iter"]
        activation = apply(PPOConfig(), "ppo", tuple(run.get("overrides") or ())).activation
        network, framework = from_rsl_rl_checkpoint(saved, activation, path=checkpoint), "rsl_rl"
        rollout = None
    for key, value in given.items():
        if value is not None and key in run and run[key] != value:
            raise ValueError(f"{checkpoint} was trained with {key}={run[key]!r}, not {value!r}")
    settings = {"task": "flat", "num_envs": PPOConfig.num_envs, "seed": 0,
                **{k: v for k, v in given.items() if v is not None}, **run}
    if settings.get("robot") is None:
        raise ValueError(f"{checkpoint} does not say which robot it was trained on: give robot (--robot)")
    overrides = tuple(settings.get("overrides") or ())
    # an SB3 zip says its own rollout length (a run trained elsewhere has its own); rsl-rl's is the recipe's
    per_iteration = settings["num_envs"] * (rollout or apply(PPOConfig(), "ppo", overrides).steps_per_env)
    iterations = done_steps // per_iteration if done_steps is not None else _iterations_done(checkpoint, last_iter)
    meta = policy_meta(settings["robot"], framework, settings["task"], iterations, per_iteration, settings["seed"],
                       wall, {}, overrides)
    if done_steps is not None:
        meta["env_steps"] = done_steps
    meta.update({k: run[k] for k in ("action_scale", "control_dt", "observation", "gait_clock") if k in run})
    if framework == "sb3":  # the zip records no observation layout: the network's input size tells it
        meta.update(_sb3_observation(checkpoint, network.linear_layers()[0].in_features, settings["robot"], meta))
    meta["checkpoint"] = str(checkpoint)
    write_policy(network, meta, native_contract(meta, load_robot(settings["robot"])), out, fmt)
    return meta


def export_policy(policy: str | Path, out: Path, fmt: str) -> list[Path]:
    """A locobench policy file, or a robot's shipped one (`policy` a robot name), written as `fmt`
    with its contract, for the robot the policy records; returns the files written."""
    from locobench.controllers.policy_contract import native_contract
    from locobench.controllers.ppo import load_policy, shipped_policy
    from locobench.training.policy_formats import write_policy

    path = Path(policy)
    if not path.exists():
        try:
            path = shipped_policy(load_robot(str(policy)))
        except ValueError:
            raise FileNotFoundError(f"no policy file at {policy} (and it is not a robot name)") from None
    network, meta = load_policy(path)
    if meta.get("robot") is None:
        raise ValueError(f"{path} does not record the robot it was trained on")
    return write_policy(network, meta, native_contract(meta, load_robot(str(meta["robot"]))), out, fmt)


def _iterations_done(source: str | Path, last_iter: Any) -> int:
    """rsl-rl's `iter` / `current_learning_iteration` (index of the last finished iteration; None
    before the first) as a count; `source` names where it came from in the error."""
    if last_iter is None:
        return 0
    if isinstance(last_iter, bool) or not isinstance(last_iter, int) or last_iter < 0:
        raise ValueError(f"{source}: its 'iter' entry {last_iter!r} is not an iteration number")
    return last_iter + 1


def _sb3_observation(checkpoint: Path, inputs: int, robot: str, meta: dict[str, Any]) -> dict[str, Any]:
    """The observation layout of an SB3 actor with `inputs` inputs: `locobench train`'s (with the
    gait clock), or a plain `gym.make` env's (no clock, default scales); any other size is refused
    rather than exported as a policy that cannot run."""
    spec = load_robot(robot)
    clocked = actor_size(spec.n_joints, spec.n_joints, clock=meta.get("gait_clock") is not None)
    plain = actor_size(spec.n_joints, spec.n_joints, clock=False)
    if inputs == clocked:
        return {}
    if inputs == plain:
        return {"observation": _jsonable(asdict(ObservationConfig())), "gait_clock": None}
    raise ValueError(f"{checkpoint}: its network takes {inputs} inputs, but a {robot!r} policy takes {clocked} "
                     f"(`locobench train`'s observation, with the gait clock) or {plain} (a plain gym.make env's): "
                     f"was it trained on another robot or observation?")


def _evaluate(robot: str, policy: Path) -> dict[str, Any]:
    """A short look at the policy on the benchmark's flat walk (the full table is `locobench eval`)."""
    from locobench.controllers.ppo import PPOController
    from locobench.eval.runner import run_episode

    spec = load_robot(robot)
    scenario = training_of(spec).check_scenario
    record = run_episode(spec, PPOController(spec, policy), scenario, seed=0)
    return {k: record[k] for k in ("scenario", "success", "fell", "duration_s", "vel_rmse", "distance_m")}


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [_jsonable(v) for v in value]
    return value
