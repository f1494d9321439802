"""The `locobench` command: eval (the benchmark table), train (PPO), bench (performance figures), view."""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from locobench.envs.robots import RobotSpec

DEMO_SCENARIOS = ["flat:vx=0", "flat:vx=0.5", "push:dv=0.5,dir=90", "terrain:type=rough,amp=0.02"]


DEFAULT_ROBOTS = ("quadruped", "biped")


@dataclass(frozen=True)
class Preset:
    """What `--preset` runs; every flag it sets is fixed (giving one of them too is an error)."""

    scenarios: tuple[str, ...]
    episodes: int
    terrain_info: tuple[str, ...] = ("map",)
    blind_only: tuple[str, ...] = ()  # the blind rows run only these scenarios (by prefix)
    only: tuple[tuple[str, tuple[str, ...]], ...] = ()  # controller -> the only scenarios it runs
    realtime: tuple[tuple[str, tuple[str, ...]], ...] = ()  # controller -> scenarios also run with realtime timing
    max_seeds: int = 0  # refinement: seeds per level where a threshold is uncertain (0: none)
    budget: int | None = None  # episodes in all
    robots: tuple[str, ...] = DEFAULT_ROBOTS  # where --robot is not given

    def scenarios_of(self, controller: str, info: str, offers: list[str]) -> list[str]:
        """The scenarios one row runs: blind rows only the terrain ones where the controller also runs
        with the map (elsewhere the two are one episode), a baseline only its own."""
        scenarios = list(dict(self.only).get(controller, self.scenarios))
        if info == "blind" and "map" in offers and self.blind_only:
            scenarios = [s for s in scenarios if s.startswith(self.blind_only)]
        return scenarios


# `--preset`: what `make demo` (quick) and the full benchmark of RESULTS.md run
PRESETS: dict[str, Preset] = {
    "quick": Preset(("flat:vx=0,duration=5", "speed_sweep:res=0.5,yaw_res=1,duration=5",
                     "push_sweep:res=0.5,max=2,dirs=4", "terrain_ladder:type=stairs_up,search=bisect",
                     "terrain_ladder:type=rough,search=bisect"), episodes=1, robots=("quadruped", "biped", "go2")),
    # stand is the baseline that proves the model sound: it fails every walking case by design, so it
    # runs standing only; nmpc and ilqg, the two that solve online, also run with realtime timing
    "full": Preset(("flat:vx=0", "speed_sweep", "push_sweep", "terrain_ladder", "mismatch"), episodes=5,
                   terrain_info=("map", "blind"), blind_only=("terrain",), only=(("stand", ("flat:vx=0",)),),
                   realtime=(("nmpc", ("flat:vx=0", "speed_sweep", "push_sweep")),
                             ("ilqg", ("flat:vx=0", "speed_sweep", "push_sweep"))),
                   max_seeds=20, budget=8370),
}
PRESET_FLAGS = ("scenario", "episodes", "terrain_info", "max_seeds", "budget")


def _eval(args: argparse.Namespace) -> int:
    from locobench.controllers.registry import CONTROLLERS, make_controller
    from locobench.envs.core import EnvConfig
    from locobench.envs.robots import load_robot
    from locobench.eval.benchmark import Refinement, Row, plan, run_benchmark
    from locobench.eval.comparisons import load_comparisons, pairs_of
    from locobench.eval.families import expand_family, is_family
    from locobench.eval.output_lock import output_lock
    from locobench.eval.report import write_reports
    from locobench.eval.run_info import finish_run, record_run
    from locobench.eval.runner import terrain_label
    from locobench.eval.scenarios import parse_scenario

    preset = PRESETS.get(args.preset)
    if preset is not None:
        given = [f"--{k.replace('_', '-')}" for k in PRESET_FLAGS if getattr(args, k) is not None]
        if given:
            raise ValueError(f"--preset {args.preset} fixes {', '.join(given)}; drop them, or run without --preset")
    else:
        preset = Preset(tuple(args.scenario or DEMO_SCENARIOS), 1 if args.episodes is None else args.episodes,
                        tuple(args.terrain_info or ["map"]),
                        max_seeds=args.max_seeds or 0, budget=args.budget)
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    if args.backend == "ray" and args.workers is not None:
        raise ValueError("--workers applies to the local backend; with --backend ray the cluster's CPUs decide how "
                         "many episodes run at once")
    workers = 1 if args.workers is None else args.workers
    _at_least_one("--episodes", preset.episodes)
    _at_least_one("--workers", workers)
    if args.max_seeds is not None and args.max_seeds < preset.episodes:
        raise ValueError(f"--max-seeds must be >= --episodes ({preset.episodes}), got {args.max_seeds}")
    if preset.budget is not None and preset.budget < 1:
        raise ValueError(f"--budget must be >= 1 episode, got {preset.budget}")
    if args.budget is not None and not args.max_seeds:
        raise ValueError("--budget caps the seeds --max-seeds adds; give --max-seeds too")
    if not args.out.strip():
        raise ValueError("--out must name a directory (it is empty)")
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"--out {out} is a file; give a directory for results.jsonl and the summaries")
    # each robot by the string that loads it (a relative file.py:factory path made absolute), which
    # records, workers and Ray tasks are handed
    robots = list(dict.fromkeys(load_robot(r).ref for r in args.robot or preset.robots))
    specs = {r: load_robot(r) for r in robots}
    everything = args.controller == ["all"]
    parts = []  # (robot, controller, terrain offered, timing) and what it runs; fail fast on a bad name or option
    for r in robots:
        for c in list(CONTROLLERS) if everything else args.controller:
            try:
                controller = make_controller(c, r)
            except FileNotFoundError as exc:  # "all" skips what cannot be built (ppo without a policy)
                if not everything:
                    raise
                print(f"skipping {c} on {r}: {exc}", file=sys.stderr)
                continue
            # a controller that uses no map reads the same with or without one: one run, offered none
            offers = list(preset.terrain_info) if terrain_label(controller, "map") == "map" else ["blind"]
            for info in dict.fromkeys(offers):
                if scenarios := preset.scenarios_of(c, info, offers):
                    parts.append((Row(r, c, info, args.timing, args.quick), scenarios))
            if args.timing == "sync" and (realtime := dict(preset.realtime).get(c)):
                parts.append((Row(r, c, offers[0], "realtime", args.quick), list(realtime)))
    for spec in specs.values():  # ... and on a bad scenario value, before an episode runs
        for s in dict.fromkeys(s for _, scenarios in parts for s in scenarios):
            if is_family(s):
                expand_family(s, spec, quick=args.quick)
            else:
                EnvConfig(robot=spec, **parse_scenario(s, spec, quick=args.quick).env_kwargs).resolved()
    seeds = [args.seed + e for e in range(preset.episodes)]
    refinement = Refinement(preset.max_seeds, preset.budget)
    if preset.max_seeds > preset.episodes:  # added seeds are paired for the registered comparisons
        comparisons, _ = load_comparisons(Path(args.comparisons) if args.comparisons else None)
        refinement = Refinement(preset.max_seeds, preset.budget, pairs_of(comparisons, plan(parts, seeds)[1]))
    with output_lock(out):
        entry = record_run(out, sys.argv if args.argv is None else args.argv, seeds)
        previous = signal.signal(signal.SIGTERM, _interrupt)  # `kill` ends the sitting as Ctrl-C does
        try:
            records, planned = run_benchmark(parts, seeds, out, workers=workers, backend=args.backend,
                                             progress=not args.no_progress, refinement=refinement)
        except KeyboardInterrupt:  # Ctrl-C, a kill: the sitting's time still counts toward the benchmark's cost
            finish_run(out, entry, "interrupted")
            raise
        except Exception:
            finish_run(out, entry, "failed")
            raise
        finally:
            signal.signal(signal.SIGTERM, previous)
        finish_run(out, entry, "errors" if any(r.get("error") for r in records) else "finished")
        print(write_reports(records, out, planned, comparisons=_saved_comparisons(out, planned, records)))
    print(f"results: {out / 'results.jsonl'}  summary: {out / 'summary.md'}, {out / 'summary.csv'}  "
          f"report: {out / 'report.html'}")
    errored = [r for r in records if r.get("error")]
    if errored:
        print(f"locobench eval: {len(errored)} of {len(records)} episodes ended in an error (a controller that "
              f"raised is scored as a failure; an episode lost to a dying worker is not scored; a rerun with the "
              f"same --out runs the lost ones and the plain scenarios' errored ones again):", file=sys.stderr)
        for r in errored[:MAX_ERRORS_LISTED]:
            print(f"  {r['robot']} {r['controller']} {r['scenario']} seed {r['seed']}: {r['error']}", file=sys.stderr)
        if len(errored) > MAX_ERRORS_LISTED:
            print(f"  ... and {len(errored) - MAX_ERRORS_LISTED} more (the 'error' field of results.jsonl)",
                  file=sys.stderr)
        return 1
    return 0


COMPARISONS_FILE = "comparisons.json"


def _saved_comparisons(out: Path, planned: list, records: list[dict]) -> list[dict] | None:
    """The comparisons `locobench compare` last wrote into the directory, for the report, if they were
    computed from these records (else a warning: they would describe other results)."""
    from locobench.eval.comparisons import records_digest
    from locobench.eval.report import report_records

    path = out / COMPARISONS_FILE
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError:
        return None
    if not isinstance(data, dict) or data.get("digest") != records_digest(planned, report_records(records)):
        print(f"warning: {path} was computed from other records; the report leaves it out (run `locobench "
              f"compare {out}` again)", file=sys.stderr)
        return None
    return data.get("results")


def _current_records(out: Path) -> list[dict]:
    """The latest record per episode of this protocol version (others are other episodes: a warning)."""
    from locobench.eval.scenarios import PROTOCOL_VERSION
    from locobench.eval.sweep import latest_records, load_results

    path = out / "results.jsonl"
    if not path.is_file():
        raise ValueError(f"{out} has no results.jsonl: give the --out directory of a `locobench eval` run")
    records = latest_records(load_results(path))
    old = [r for r in records if int(r.get("protocol", 1)) != PROTOCOL_VERSION]
    if old:  # another protocol's episodes are other episodes: never one table
        print(f"warning: left out {len(old)} record(s) of protocol versions other than {PROTOCOL_VERSION} "
              f"(eval/scenarios.py PROTOCOL_VERSION)", file=sys.stderr)
    return [r for r in records if int(r.get("protocol", 1)) == PROTOCOL_VERSION]


def _report(args: argparse.Namespace) -> int:
    from locobench.eval.benchmark import read_families
    from locobench.eval.output_lock import output_lock

    out = Path(args.dir)
    records = _current_records(out)
    planned = read_families(out, records)
    with output_lock(out):
        return _write_report(args, out, records, planned)


def _write_report(args: argparse.Namespace, out: Path, records: list[dict], planned: list) -> int:
    from locobench.eval.report import write_reports

    if args.strict:
        from functools import cache

        from locobench.eval.audit import audit
        from locobench.eval.provenance import code_identity

        problems = audit(records, planned, cache(code_identity))
        if problems:
            print(f"locobench report: --strict: {out} does not trace to one code:", file=sys.stderr)
            for line in problems:
                print(f"  {line}", file=sys.stderr)
            return 1
    write_reports(records, out, planned, comparisons=_saved_comparisons(out, planned, records))
    print(f"wrote {out / 'summary.md'}, {out / 'summary.csv'}, {out / 'report.html'} from {len(records)} records"
          + (" (--strict: every row traces to the checkout's code)" if args.strict else ""))
    return 0


def _diff(args: argparse.Namespace) -> int:
    from locobench.eval.run_diff import diff_rows, markdown

    rows = diff_rows(args.old, args.new, _robot_ref(args.robot) if args.robot else None, args.changed_only)
    names = (Path(args.old).name, Path(args.new).name)
    text = markdown(rows, *(names if names[0] != names[1] else (args.old, args.new)))
    if args.out:
        Path(args.out).write_text(text)
    print(text, end="")
    return 0


def _compare(args: argparse.Namespace) -> int:
    from locobench.eval.benchmark import read_families
    from locobench.eval.comparisons import Comparison, compare_all, load_comparisons, markdown, records_digest
    from locobench.eval.report import report_records, write_reports

    out = Path(args.dir)
    records = _current_records(out)
    planned = read_families(out, records)
    if args.pair:
        if not (args.robot and args.family and args.axis):
            raise ValueError("--pair A B needs --robot, --family and --axis (an axis of the family, or mean)")
        if args.list:
            raise ValueError("give --pair or --list, not both")
        comparisons, alpha = [Comparison(_robot_ref(args.robot), args.family, args.axis, *args.pair)], 0.05
    elif args.robot or args.family or args.axis:
        raise ValueError("--robot, --family and --axis name the cell of a --pair; without --pair the list says them")
    else:
        comparisons, alpha = load_comparisons(Path(args.list) if args.list else None)
    results = compare_all(comparisons, alpha, planned, report_records(records))
    print(markdown(results))
    if not args.pair:  # the registered list's results go into the report
        from locobench.eval.output_lock import output_lock

        with output_lock(out):
            digest = records_digest(planned, report_records(records))
            (out / COMPARISONS_FILE).write_text(json.dumps({"digest": digest, "results": results}, indent=1) + "\n")
            write_reports(records, out, planned, comparisons=results)
        print(f"wrote {out / COMPARISONS_FILE} and the report with it")
    return 0


MAX_ERRORS_LISTED = 10


def _at_least_one(flag: str, value: int) -> None:
    if value < 1:
        raise ValueError(f"{flag} must be >= 1, got {value}")


def _bench(args: argparse.Namespace) -> int:
    from locobench.envs.robots import load_robot
    from locobench.eval.bench import (
        bench_controllers,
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
        rows = bench_controllers(cases, repeats=min(args.repeats, 3))  # in rounds over the cases
        parts.append(controller_markdown([(*case, row) for case, row in zip(cases, rows, strict=True)]))
    if "training" in args.what:
        runs = [(r, f, bench_training(r, f, num_envs=args.num_envs)) for r in args.robot for f in ("rsl_rl", "sb3")]
        parts.append(training_markdown(runs, args.num_envs))
    if "seeds" in args.what:
        from locobench.eval.seeds import ilqg_seed_markdown, ilqg_vs_sqp, ltv_vs_sqp, seeds_markdown

        parts.append(seeds_markdown(ltv_vs_sqp("quadruped", repeats=min(args.repeats, 3))))
        for footholds in (False, True):
            parts.append(ilqg_seed_markdown(ilqg_vs_sqp("quadruped", repeats=min(args.repeats, 3),
                                                        footholds=footholds)))
    text = "\n\n".join(parts)
    print(text)
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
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
    from locobench.envs.robots import load_robot
    from locobench.training.config import PPOConfig
    from locobench.training.train import TrainConfig, train

    cfg = TrainConfig(robot=load_robot(args.robot).ref, framework=args.framework, task=args.task, steps=args.steps,
                      seed=args.seed, ppo=PPOConfig(num_envs=args.num_envs), overrides=tuple(args.set))
    signal.signal(signal.SIGTERM, _interrupt)  # `kill` stops training the way Ctrl-C does: checkpointed, exported
    summary = train(cfg, Path(args.out), resume=Path(args.resume) if args.resume else None,
                    evaluate=not args.no_eval)
    print(json.dumps({k: summary[k] for k in ("policy", "iterations", "env_steps", "wall_s", "evaluation")
                      if k in summary}, indent=2))
    return 0


def smoke_episodes(spec: RobotSpec) -> tuple[tuple[str, str], ...]:
    """(controller, scenario) of robot check's episodes: stand, then a gentle walk at the robot's own
    scale (the speed its push cases walk at, RobotBenchmark.push_vx)."""
    from locobench.eval.robot_benchmark import benchmark_of

    return (("stand", "flat:vx=0,duration=3"), ("convex_mpc", f"flat:vx={benchmark_of(spec).push_vx:.2g},duration=6"))


def _policy_check(args: argparse.Namespace) -> int:
    from locobench.eval.policy_check import check_policy

    report = check_policy(args.file, _robot_ref(args.robot), args.contract, args.other_robot, args.seed,
                          trust_code=args.trust_code)
    print(report.text(args.file, args.robot))
    return 0 if report.ok else 1


def _robot_check(args: argparse.Namespace) -> int:
    """Static checks of a robot, then short episodes of `stand` and `convex_mpc`; exit 1 on any error."""
    from locobench.envs.robots import load_robot
    from locobench.eval.robot_check import check_robot
    from locobench.eval.runner import run_episode

    try:
        spec = load_robot(args.robot)
    except (ValueError, FileNotFoundError) as exc:  # the spec's own validation: names, motors, keyframe
        print(f"error: {' '.join(str(exc).split())}\nFAIL: {args.robot} cannot be loaded")
        return 1
    found = check_robot(spec, seed=args.seed)
    width = max(len(k) for k, _ in found.facts)
    print(f"robot {args.robot} ({spec.name})")
    for key, value in found.facts:
        print(f"  {key:<{width}}  {value}")
    for text in found.errors:
        print(f"error: {text}")
    for text in found.warnings:
        print(f"warning: {text}")
    failed = len(found.errors)
    if found.passed and not args.no_smoke:
        for controller, scenario in smoke_episodes(spec):
            r = run_episode(args.robot, controller, scenario, seed=args.seed)
            verdict = "ok" if r["success"] else f"FAILED ({r['error'] or r['failure']})"
            speed = f", {r['achieved'][0]:.2f} m/s" if r.get("achieved") else ""
            print(f"smoke: {controller} {scenario}: {verdict}{speed}")
            failed += not r["success"]
    print(f"{'PASS' if not failed else 'FAIL'}: {len(found.errors)} error(s), {len(found.warnings)} warning(s)"
          + ("" if args.no_smoke or found.errors else f", smoke episodes {'ok' if not failed else 'failed'}"))
    return 1 if failed else 0


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def _robot_ref(robot: str) -> str:
    """The string records and policies name a robot by, without loading it (a results directory
    may be read where its robot's code is not): a file robot's with its absolute path."""
    from locobench.envs.robots import robot_file

    file = robot_file(robot)
    return f"{file}:{robot.strip().rpartition(':')[2]}" if file is not None else robot.strip()


def _export(args: argparse.Namespace) -> int:
    from locobench.training.train import export_checkpoint, export_policy

    robot = _robot_ref(args.robot) if args.robot else None  # as training recorded it
    if args.policy is not None:
        if robot is not None:
            raise ValueError("export --policy: a policy records its robot; --robot is for --checkpoint")
        files = export_policy(args.policy, Path(args.out), args.format)
        print(json.dumps({"policy": str(files[0]), "contract": str(files[-1]) if len(files) > 1 else None,
                          "format": args.format}, indent=2))
        return 0
    meta = export_checkpoint(Path(args.checkpoint), Path(args.out), robot, args.task, args.num_envs, args.seed,
                             args.format)
    print(json.dumps({"policy": args.out, "format": args.format,
                      **{k: meta[k] for k in ("framework", "iterations", "env_steps", "wall_s")}}, indent=2))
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
    e.add_argument("--robot", nargs="+", help="names, package.module:factory or path/to/file.py:factory (default: "
                   "the preset's robots, else quadruped biped)")
    e.add_argument("--controller", nargs="+", default=["all"],
                   help="names with options (convex_mpc:gait=bound), package.module:Factory[:key=value], or all")
    e.add_argument("--scenario", nargs="+", default=None,
                   help="scenarios (flat:vx=0.5 push:dv=0.5,dir=90 ...) and families (push_sweep speed_sweep "
                        "terrain_ladder mismatch, with options: push_sweep:res=0.25,max=2)")
    e.add_argument("--episodes", type=int, default=None,
                   help="episodes (seeds seed .. seed+episodes-1) per case; default 1, or the preset's")
    e.add_argument("--max-seeds", type=int, default=None,
                   help="families: add seeds, a batch of --episodes at a time, at levels where a threshold is "
                        "uncertain, up to this many per level (default: none added; the full preset: 20)")
    e.add_argument("--budget", type=int, default=None,
                   help="stop adding seeds once the run holds this many episodes (the full preset: 8370)")
    e.add_argument("--comparisons", help="the comparison list whose pairs get paired seeds (default: the "
                                         "registered one)")
    e.add_argument("--preset", choices=sorted(PRESETS),
                   help="quick: what make demo runs (one seed, coarse envelopes and ladders); full: the benchmark "
                        "of RESULTS.md (5 seeds and up to 20 where uncertain, 8 directions, every ladder and "
                        "mismatch, map and blind, realtime rows for nmpc and ilqg)")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--out", default="runs/eval")
    e.add_argument("--workers", type=int, default=None, help="local worker processes (default 1)")
    e.add_argument("--backend", choices=["local", "ray"], default="local")
    e.add_argument("--quick", action="store_true", help="5 s flat episodes (recorded in params)")
    e.add_argument("--terrain-info", nargs="+", choices=["map", "blind"], default=None,
                   help="what model-based controllers are given of the terrain: the map, none, or both "
                        "(each a row; a controller that uses no map, like ppo, is run once, as blind)")
    e.add_argument("--timing", choices=["sync", "realtime"], default="sync",
                   help="sync: the sim waits for act(); realtime: each command acts only after the wall "
                        "time its act() took, rounded up to physics steps")
    e.add_argument("--no-progress", action="store_true")
    e.set_defaults(func=_eval, argv=None)

    rp = sub.add_parser("report", help="summary.md, summary.csv and report.html again from a run's results.jsonl")
    rp.add_argument("dir", help="the --out directory of a `locobench eval` run")
    rp.add_argument("--strict", action="store_true",
                    help="refuse (exit 1) unless every row traces to one committed code, the checkout's, every "
                         "family cell has its threshold interval and the rows of a cell share their seeds")
    rp.set_defaults(func=_report)

    cp = sub.add_parser("compare", help="paired comparisons of thresholds (the registered list, or one pair)")
    cp.add_argument("dir", help="the --out directory of a `locobench eval` run")
    cp.add_argument("--list", help="a comparison list (JSON; default: the registered headline list)")
    cp.add_argument("--pair", nargs=2, metavar=("A", "B"),
                    help="compare two rows, e.g. 'nmpc' 'ilqg (map) [realtime]' (with --robot, --family, --axis)")
    cp.add_argument("--robot")
    cp.add_argument("--family", help="the family string as run, e.g. push_sweep")
    cp.add_argument("--axis", help="an axis of the family (dir=90, forward, stairs_up, payload) or mean")
    cp.set_defaults(func=_compare)

    df = sub.add_parser("diff", help="what moved between two runs: thresholds and success rates with their "
                                     "intervals, row by row (up / down where the intervals do not overlap)")
    df.add_argument("old", help="the earlier run's --out directory (after `locobench report`)")
    df.add_argument("new", help="the later run's --out directory")
    df.add_argument("--robot", help="only this robot's rows")
    df.add_argument("--changed-only", action="store_true", help="leave out cells that are the same or within")
    df.add_argument("--out", help="also write the table to this markdown file")
    df.set_defaults(func=_diff)

    b = sub.add_parser("bench", help="env step costs against raw mj_step on the same model")
    b.add_argument("--robot", nargs="+", default=["quadruped", "biped"])
    b.add_argument("--num-envs", type=int, default=64)
    b.add_argument("--repeats", type=int, default=5)
    b.add_argument("--scale", type=float, default=1.0, help="work per timed block (smaller = quicker, noisier)")
    b.add_argument("--what", nargs="+", choices=["env", "controllers", "training", "seeds"],
                   default=["env", "controllers", "training"],
                   help="seeds: the seed papers' comparisons (NMPC's LTVOpt vs SQPOpt), not run by default")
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

    x = sub.add_parser("export", help="a policy file (locobench, TorchScript or ONNX, with its contract) from a "
                                      "training checkpoint or a policy")
    source = x.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", help="rsl-rl model_N.pt or SB3 .zip (a run's logs/, or SB3 trained elsewhere)")
    source.add_argument("--policy", help="a locobench policy .pt, or a robot name for its shipped policy")
    x.add_argument("--format", choices=["locobench", "torchscript", "onnx"], default="locobench",
                   help="locobench: the native .pt; torchscript and onnx carry the contract inside too")
    x.add_argument("--robot", help="the run's --robot (read from rsl-rl checkpoints; needed for SB3 ones)")
    x.add_argument("--task", choices=["flat", "rough"], help="the run's --task (read from rsl-rl checkpoints)")
    x.add_argument("--num-envs", type=int, help="the run's --num-envs (env-step count)")
    x.add_argument("--seed", type=int, help="the run's --seed (recorded; read from rsl-rl checkpoints)")
    x.add_argument("--out", required=True, help="where to write the policy (TorchScript and ONNX: with its "
                                                 "contract beside it, FILE.contract.json)")
    x.set_defaults(func=_export)

    r = sub.add_parser("robot", help="robot tools: `robot check` says whether a robot is sound before it is scored")
    robot_sub = r.add_subparsers(dest="robot_command", required=True)
    rc = robot_sub.add_parser("check", help="mass, inertia, motors, leg order; errors for feet off the ground, a "
                                            "wrong leg order, feet that override the ground's friction; smoke episodes")
    rc.add_argument("robot", help="a name, package.module:factory or path/to/file.py:factory")
    rc.add_argument("--no-smoke", action="store_true", help="static checks only (no stand / convex_mpc episode)")
    rc.add_argument("--seed", type=int, default=0)
    rc.set_defaults(func=_robot_check)

    pol = sub.add_parser("policy", help="policy tools: `policy check` says whether a policy file runs on a robot")
    policy_sub = pol.add_subparsers(dest="policy_command", required=True)
    pc = policy_sub.add_parser("check", help="the contract against the robot, then a short stand and walk: falls, "
                                             "saturated actions, joint limits, speed; exit 1 with hints on a fault")
    pc.add_argument("file", help="a locobench .pt, TorchScript or ONNX policy")
    pc.add_argument("--robot", required=True, help="a name, package.module:factory or path/to/file.py:factory")
    pc.add_argument("--contract", help="a contract file or a shipped convention's name (default: the file's own, "
                                       "or FILE.contract.json beside it)")
    pc.add_argument("--other-robot", action="store_true", help="check a policy recorded for another robot")
    pc.add_argument("--trust-code", action="store_true", help="load a TorchScript file (a program: only from a "
                                                              "source you trust)")
    pc.add_argument("--seed", type=int, default=0)
    pc.set_defaults(func=_policy_check)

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
    error; LOCOBENCH_TRACEBACK=1 shows the traceback instead), 130 when interrupted (Ctrl-C; a `kill`
    during `eval`, which also records the sitting as interrupted)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    args = build_parser().parse_args(argv)
    if hasattr(args, "argv"):  # what the report says reproduces it
        args.argv = ["locobench", *(sys.argv[1:] if argv is None else argv)]
    try:
        return args.func(args)
    except KeyboardInterrupt as exc:  # Ctrl-C or `kill`: one line, not a traceback
        if os.environ.get("LOCOBENCH_TRACEBACK"):
            raise
        resume = ("; finished episodes are kept, and the same command runs the rest" if args.command == "eval"
                  else "")
        print(f"locobench {args.command}: interrupted ({str(exc) or 'Ctrl-C'}){resume}", file=sys.stderr)
        return 130
    except (ValueError, RuntimeError, OSError) as exc:
        if os.environ.get("LOCOBENCH_TRACEBACK"):
            raise
        message = " ".join(str(exc).split()) or type(exc).__name__
        print(f"locobench {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
