"""The `locobench` command: eval (the benchmark table), train (PPO), bench (performance figures), view."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from pathlib import Path

DEMO_SCENARIOS = ["flat:vx=0", "flat:vx=0.5", "push:dv=0.5,dir=90", "terrain:type=rough,amp=0.02"]


def _eval(args: argparse.Namespace) -> int:
    from locobench.controllers.registry import CONTROLLERS, make_controller
    from locobench.envs.core import EnvConfig
    from locobench.envs.robots import load_robot
    from locobench.eval.report import write_reports
    from locobench.eval.runner import terrain_label
    from locobench.eval.scenarios import parse_scenario
    from locobench.eval.sweep import Job, fingerprinted, record_key, run_sweep

    _at_least_one("--episodes", args.episodes)
    _at_least_one("--workers", args.workers)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file; give a directory for results.jsonl and the summaries")
    specs = {r: load_robot(r) for r in args.robot}
    everything = args.controller == ["all"]
    runs = []  # (robot, controller, terrain offered) to run; fail fast on a bad name or option
    for r in args.robot:
        for c in list(CONTROLLERS) if everything else args.controller:
            try:
                controller = make_controller(c, r)
            except FileNotFoundError as exc:  # "all" skips what cannot be built (ppo without a policy)
                if not everything:
                    raise
                print(f"skipping {c} on {r}: {exc}", file=sys.stderr)
                continue
            # a controller that uses no map reads the same with or without one: one run, offered none
            offers = args.terrain_info if terrain_label(controller, "map") == "map" else ["blind"]
            runs += [(r, c, info) for info in dict.fromkeys(offers)]
    for spec in specs.values():  # ... and on a bad scenario value, before an episode runs
        for s in args.scenario:
            EnvConfig(robot=spec, **parse_scenario(s, spec, quick=args.quick).env_kwargs).resolved()
    jobs = fingerprinted(Job(r, c, s, args.seed + e, args.quick, terrain_info=info, timing=args.timing)
                         for r, c, info in runs for s in args.scenario for e in range(args.episodes))
    records = run_sweep(jobs, out, workers=args.workers, backend=args.backend, progress=not args.no_progress)
    keys = {j.key for j in jobs}
    mine = [r for r in records if record_key(r) in keys]
    print(write_reports(mine, out))
    print(f"results: {out / 'results.jsonl'}  summary: {out / 'summary.md'}, {out / 'summary.csv'}")
    errored = [r for r in mine if r.get("error")]
    if errored:
        print(f"locobench eval: {len(errored)} of {len(mine)} episodes ended in an error (scored as failures; "
              f"a rerun with the same --out runs them again):", file=sys.stderr)
        for r in errored[:MAX_ERRORS_LISTED]:
            print(f"  {r['robot']} {r['controller']} {r['scenario']} seed {r['seed']}: {r['error']}", file=sys.stderr)
        if len(errored) > MAX_ERRORS_LISTED:
            print(f"  ... and {len(errored) - MAX_ERRORS_LISTED} more (the 'error' field of results.jsonl)",
                  file=sys.stderr)
        return 1
    return 0


MAX_ERRORS_LISTED = 10


def _at_least_one(flag: str, value: int) -> None:
    if value < 1:
        raise ValueError(f"{flag} must be >= 1, got {value}")


def _bench(args: argparse.Namespace) -> int:
    from locobench.envs.robots import load_robot
    from locobench.eval.bench import (
        bench_controller,
        bench_markdown,
        bench_robot,
        bench_training,
        controller_cases,
        controller_markdown,
        training_markdown,
    )

    for r in args.robot:
        load_robot(r)  # an unknown robot is named before anything is measured
    _at_least_one("--num-envs", args.num_envs)
    _at_least_one("--repeats", args.repeats)
    if not args.scale > 0:
        raise ValueError(f"--scale must be > 0, got {args.scale}")
    parts = []
    if "env" in args.what:
        results = {r: bench_robot(r, num_envs=args.num_envs, repeats=args.repeats, scale=args.scale)
                   for r in args.robot}
        parts.append(bench_markdown(results, args.num_envs))
    if "controllers" in args.what:
        cases = controller_cases(args.robot)
        parts.append(controller_markdown([(r, c, s, bench_controller(r, c, s, repeats=min(args.repeats, 3)))
                                          for r, c, s in cases]))
    if "training" in args.what:
        runs = [(r, f, bench_training(r, f, num_envs=args.num_envs)) for r in args.robot for f in ("rsl_rl", "sb3")]
        parts.append(training_markdown(runs, args.num_envs))
    text = "\n\n".join(parts)
    print(text)
    if args.out:
        Path(args.out).write_text(text + "\n")
    return 0


def _view(args: argparse.Namespace) -> int:
    from locobench.eval.runner import run_episode

    if args.video:
        try:
            import imageio
        except ImportError as exc:
            raise RuntimeError("--video needs imageio with ffmpeg: pip install 'imageio[ffmpeg]'") from exc
        frames: list = []
        record = run_episode(args.robot, args.controller, args.scenario, seed=args.seed, render_mode="rgb_array",
                             frames=frames)
        imageio.mimsave(args.video, frames, fps=50)  # run_episode renders every 0.02 s of sim time
        print(f"wrote {args.video} ({len(frames)} frames)")
    else:
        record = run_episode(args.robot, args.controller, args.scenario, seed=args.seed, render_mode="human")
    print({k: record[k] for k in ("success", "fell", "duration_s", "distance_m", "vel_rmse")})
    return 0


def _train(args: argparse.Namespace) -> int:
    from locobench.training.config import PPOConfig
    from locobench.training.train import TrainConfig, train

    cfg = TrainConfig(robot=args.robot, framework=args.framework, task=args.task, steps=args.steps, seed=args.seed,
                      ppo=PPOConfig(num_envs=args.num_envs), overrides=tuple(args.set))
    signal.signal(signal.SIGTERM, _interrupt)  # `kill` stops training the way Ctrl-C does: checkpointed, exported
    summary = train(cfg, Path(args.out), resume=Path(args.resume) if args.resume else None,
                    evaluate=not args.no_eval)
    print(json.dumps({k: summary[k] for k in ("policy", "iterations", "env_steps", "wall_s", "evaluation")
                      if k in summary}, indent=2))
    return 0


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def _export(args: argparse.Namespace) -> int:
    from locobench.training.train import export_checkpoint

    meta = export_checkpoint(Path(args.checkpoint), Path(args.out), args.robot, args.task, args.num_envs, args.seed)
    print(json.dumps({"policy": args.out, **{k: meta[k] for k in ("framework", "iterations", "env_steps", "wall_s")}},
                     indent=2))
    return 0


def package_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("locobench")
    except PackageNotFoundError:
        return "unknown (not installed)"


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="locobench", description=__doc__)
    p.add_argument("--version", action="version", version=f"locobench {package_version()}")
    sub = p.add_subparsers(dest="command", required=True)

    e = sub.add_parser("eval", help="score controllers on scenarios; writes results.jsonl, summary.csv, summary.md")
    e.add_argument("--robot", nargs="+", default=["quadruped", "biped"])
    e.add_argument("--controller", nargs="+", default=["all"],
                   help="names with options (convex_mpc:gait=bound), package.module:Factory[:key=value], or all")
    e.add_argument("--scenario", nargs="+", default=DEMO_SCENARIOS, help="e.g. flat:vx=0.5 push:dv=0.5,dir=90")
    e.add_argument("--episodes", type=int, default=1, help="episodes per case, seeds seed .. seed+episodes-1")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--out", default="runs/eval")
    e.add_argument("--workers", type=int, default=1, help="local worker processes")
    e.add_argument("--backend", choices=["local", "ray"], default="local")
    e.add_argument("--quick", action="store_true", help="5 s flat episodes (recorded in params)")
    e.add_argument("--terrain-info", nargs="+", choices=["map", "blind"], default=["map"],
                   help="what model-based controllers are given of the terrain: the map, none, or both "
                        "(each a row; a controller that uses no map, like ppo, is run once, as blind)")
    e.add_argument("--timing", choices=["sync", "realtime"], default="sync",
                   help="sync: the sim waits for act(); realtime: each command acts only after the wall "
                        "time its act() took, rounded up to physics steps")
    e.add_argument("--no-progress", action="store_true")
    e.set_defaults(func=_eval)

    b = sub.add_parser("bench", help="env step costs against raw mj_step on the same model")
    b.add_argument("--robot", nargs="+", default=["quadruped", "biped"])
    b.add_argument("--num-envs", type=int, default=64)
    b.add_argument("--repeats", type=int, default=5)
    b.add_argument("--scale", type=float, default=1.0, help="work per timed block (smaller = quicker, noisier)")
    b.add_argument("--what", nargs="+", choices=["env", "controllers", "training"],
                   default=["env", "controllers", "training"])
    b.add_argument("--out", help="also write the markdown table here")
    b.set_defaults(func=_bench)

    t = sub.add_parser("train", help="PPO on the batched env (stable-baselines3 or rsl-rl-lib); writes policy.pt")
    t.add_argument("--robot", default="quadruped")
    t.add_argument("--framework", choices=["sb3", "rsl_rl"], default="rsl_rl")
    t.add_argument("--task", choices=["flat", "rough"], default="flat")
    t.add_argument("--steps", type=int, default=10_000_000, help="environment steps, all envs together")
    t.add_argument("--num-envs", type=int, default=64)
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--out", default="runs/train")
    t.add_argument("--resume", help="a checkpoint of the same framework (rsl-rl model_N.pt or SB3 .zip)")
    t.add_argument("--no-eval", action="store_true", help="skip the short evaluation at the end")
    t.add_argument("--set", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                   help="change one field of the recipe: ppo.*, reward.*, training.* (the robot's RobotTraining), "
                        "env.* or curriculum.*; repeatable, e.g. --set reward.action_rate=-0.02")
    t.set_defaults(func=_train)

    x = sub.add_parser("export", help="policy.pt from a training checkpoint (a stopped run, or an earlier iteration)")
    x.add_argument("--checkpoint", required=True, help="rsl-rl model_N.pt or SB3 .zip from the run's logs/")
    x.add_argument("--robot", help="the run's --robot (read from rsl-rl checkpoints; needed for SB3 ones)")
    x.add_argument("--task", choices=["flat", "rough"], help="the run's --task (read from rsl-rl checkpoints)")
    x.add_argument("--num-envs", type=int, help="the run's --num-envs (env-step count)")
    x.add_argument("--seed", type=int, help="the run's --seed (recorded; read from rsl-rl checkpoints)")
    x.add_argument("--out", required=True, help="where to write policy.pt")
    x.set_defaults(func=_export)

    v = sub.add_parser("view", help="watch one episode in the MuJoCo viewer, or write a video")
    v.add_argument("--robot", default="quadruped")
    v.add_argument("--controller", default="stand")
    v.add_argument("--scenario", default="flat:vx=0")
    v.add_argument("--seed", type=int, default=0)
    v.add_argument("--video", help="write an mp4 here instead of opening the viewer")
    v.set_defaults(func=_view)
    return p


def main(argv: list[str] | None = None) -> int:
    """Exit 0 on success, 1 when `eval` ran but episodes ended in errors, 2 on bad input (a one-line
    error; LOCOBENCH_TRACEBACK=1 shows the traceback instead)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, RuntimeError, OSError) as exc:
        if os.environ.get("LOCOBENCH_TRACEBACK"):
            raise
        message = " ".join(str(exc).split()) or type(exc).__name__
        print(f"locobench {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
