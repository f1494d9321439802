"""Sweeps: many independent episodes, in worker processes, streamed to results.jsonl.

Each finished episode is appended and flushed at once, so an interrupted sweep resumes from the
file without redoing finished episodes.
"""

from __future__ import annotations

import json
import multiprocessing
import os
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from locobench.eval.runner import failed_record, run_episode
from tqdm import tqdm


@dataclass(frozen=True)
class Job:
    robot: str
    controller: str
    scenario: str
    seed: int
    quick: bool = False
    fingerprint: str = ""  # what the controller string does not say (a policy file's content)

    @property
    def key(self) -> tuple[str, str, str, int, bool, str]:
        return (self.robot, self.controller, self.scenario, self.seed, self.quick, self.fingerprint)


def record_key(record: dict[str, Any]) -> tuple[str, str, str, int, bool, str]:
    return (record["robot"], record["controller"], record["scenario"], int(record["seed"]),
            bool(record.get("quick", False)), record.get("fingerprint", ""))


def controller_fingerprint(robot: str, controller: str) -> str:
    """The sha256 (16 hex digits) of the policy a `ppo` controller string loads, '' for the rest:
    part of a result's resume key, so a retrained policy at the same path is evaluated again
    rather than answered from an old results.jsonl."""
    import hashlib

    from locobench.controllers.ppo import shipped_policy
    from locobench.controllers.registry import parse_spec_string
    from locobench.envs.robots import load_robot

    name, options = parse_spec_string(controller)
    if name != "ppo":
        return ""
    path = Path(str(options["policy"])) if "policy" in options else shipped_policy(load_robot(robot))
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16] if path.exists() else ""


def load_results(path: Path) -> list[dict[str, Any]]:
    """The records of a results.jsonl; a line cut short by an interruption is skipped."""
    if not path.exists():
        return []
    records = []
    for line in path.read_text().splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records


def _end_with_newline(path: Path) -> None:
    if path.exists() and path.stat().st_size:
        with path.open("rb+") as f:
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                f.write(b"\n")


def _run(job: Job) -> dict[str, Any]:
    """One episode; an exception outside the episode loop (e.g. building the controller) becomes a
    failed record too, so one bad case never costs the sweep its other episodes."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    try:
        record = run_episode(job.robot, job.controller, job.scenario, seed=job.seed, quick=job.quick)
    except Exception as exc:
        error = f"{type(exc).__name__}: {exc}"
        record = failed_record(job.robot, job.controller, job.scenario, job.seed, job.quick, error)
    return {**record, "fingerprint": job.fingerprint} if job.fingerprint else record


def _results(jobs: list[Job], workers: int, backend: str) -> Iterator[dict[str, Any]]:
    if backend == "ray":
        yield from _ray_results(jobs)
    elif workers <= 1:
        for job in jobs:
            yield _run(job)
    else:
        ctx = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            for future in as_completed([pool.submit(_run, job) for job in jobs]):
                yield future.result()


def _ray_results(jobs: list[Job]) -> Iterator[dict[str, Any]]:
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError("--backend ray needs Ray: pip install 'locobench[ray]'") from exc
    ray.init(ignore_reinit_error=True)
    remote = ray.remote(_run)
    pending = [remote.remote(job) for job in jobs]
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        yield ray.get(done[0])


def fingerprinted(jobs: Iterable[Job]) -> list[Job]:
    """The jobs with their controller fingerprints filled in (each policy file hashed once)."""
    cache: dict[tuple[str, str], str] = {}
    out = []
    for j in jobs:
        if not j.fingerprint:
            key = (j.robot, j.controller)
            if key not in cache:
                cache[key] = controller_fingerprint(j.robot, j.controller)
            j = replace(j, fingerprint=cache[key])
        out.append(j)
    return out


def run_sweep(jobs: Iterable[Job], out_dir: Path, workers: int = 1, backend: str = "local",
              progress: bool = True) -> list[dict[str, Any]]:
    """Run every job not already in out_dir/results.jsonl; return all records of the file."""
    if backend not in ("local", "ray"):
        raise ValueError(f"unknown backend {backend!r}; expected 'local' or 'ray'")
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "results.jsonl"
    jobs = fingerprinted(jobs)
    done = {record_key(r) for r in load_results(path)}
    todo = [j for j in jobs if j.key not in done]
    bar = tqdm(total=len(todo), desc="episodes", unit="ep", disable=not progress)
    _end_with_newline(path)  # a line cut short by an interruption must not swallow the next record
    with path.open("a") as f:
        for record in _results(todo, workers, backend):
            f.write(json.dumps(record) + "\n")
            f.flush()
            bar.set_postfix_str(f"{record['robot']}/{record['controller']}/{record['scenario']}: "
                                f"{'ok' if record['success'] else 'FAIL'}")
            bar.update()
    bar.close()
    return load_results(path)
