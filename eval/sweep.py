"""Sweeps: many independent episodes, in worker processes, streamed to results.jsonl.

Each finished episode is appended and flushed at once, so an interrupted sweep resumes from the
file without redoing finished episodes. A worker process that dies (killed, out of memory, a crash
in native code) costs only the episode it was running: that episode is recorded as errored (and
run again by the next sweep into the same file), a fresh worker takes its place, and the sweep
goes on.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import sys
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import replace
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any

from locobench.controllers.registry import is_import_path, split_controller
from locobench.eval.code_identity import CodeIdentity
from locobench.eval.episode import EpisodeSpec, record_key
from locobench.eval.output_lock import output_lock
from locobench.eval.provenance import code_identity, source_hash
from locobench.eval.runner import failed_record, run
from tqdm import tqdm

run_spec = run  # what a worker calls for each episode (tests replace it with a scripted stand-in)


# what a line must hold to count as a record: its key, and what the summary reads first
RECORD_FIELDS = {"robot": str, "controller": str, "scenario": str, "seed": int, "success": bool, "fell": bool}
OPTIONAL_FIELDS = {"quick": bool, "terrain_offered": str, "timing": str, "protocol": int, "code": dict}


def load_results(path: Path, warn: bool = True) -> list[dict[str, Any]]:
    """The records of a results.jsonl. A line that is not a record (cut short by an interruption,
    or of another shape) is skipped, and the skipped lines are counted in a warning on stderr."""
    if not path.exists():
        return []
    if path.is_dir():
        raise ValueError(f"{path} is a directory, not a results.jsonl file")
    records, skipped = [], []
    for number, line in enumerate(path.read_text().splitlines(), start=1):
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            skipped.append(number)
            continue
        if not _is_record(record):
            skipped.append(number)
            continue
        records.append(record)
    if skipped and warn:
        shown = ", ".join(map(str, skipped[:5])) + (", ..." if len(skipped) > 5 else "")
        print(f"warning: {path}: skipped {len(skipped)} line(s) that are not results records (line {shown})",
              file=sys.stderr)
    return records


def _is_record(record: Any) -> bool:
    def fits(value: Any, kind: type) -> bool:
        return isinstance(value, kind) and (kind is bool or not isinstance(value, bool))

    return (isinstance(record, dict) and all(fits(record.get(k), t) for k, t in RECORD_FIELDS.items())
            and all(fits(record[k], t) for k, t in OPTIONAL_FIELDS.items() if k in record))


def latest_records(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per job: the last one written (an errored episode that was run again is replaced
    by its rerun), in the order the jobs first appeared."""
    latest: dict[tuple, dict[str, Any]] = {}
    for r in records:
        latest[record_key(r)] = r
    return list(latest.values())


def _end_with_newline(path: Path) -> None:
    if path.exists() and path.stat().st_size:
        with path.open("rb+") as f:
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                f.write(b"\n")


CODE_CHANGED = "CodeChanged"
_seen_source: dict[tuple[str, str], str] = {}  # (robot, controller) -> source hash of what this process loaded


def _code_changed(spec: EpisodeSpec) -> str | None:
    """Why the code this process ran is not the code the spec names, or None. The files are hashed
    once the controller's modules are loaded (after its first episode here; a plug-in imports afresh
    each episode, so its files every time): an edit of the checkout during a long run would otherwise
    run new code under the old code's key."""
    if not spec.code.source:
        return None
    key = (spec.robot, spec.controller)
    if key not in _seen_source or is_import_path(split_controller(spec.controller)[0]):
        _seen_source[key] = source_hash(spec.robot, spec.controller)
    if _seen_source[key] == spec.code.source:
        return None
    return (f"{CODE_CHANGED}: the checkout's code for {spec.controller} changed during the run (source "
            f"{_seen_source[key]}, planned with {spec.code.source}); start the eval again")


def _run(spec: EpisodeSpec) -> dict[str, Any]:
    """One episode; an exception outside the episode loop (e.g. building the controller) becomes a
    failed record too, so one bad case never costs the sweep its other episodes. An episode run by
    other code than its spec names is lost (not scored), and the sweep stops after its round."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    try:
        record = run_spec(spec).as_dict()
    except Exception as exc:
        record = failed_record(spec, f"{type(exc).__name__}: {exc}")
    changed = _code_changed(spec)
    return failed_record(spec, changed, lost=True) if changed else record


def _errored(spec: EpisodeSpec, error: str, lost: bool = False) -> dict[str, Any]:
    """The record of a job that produced none. `lost`: the machine lost it (a worker died), so it says
    nothing about the controller; otherwise the job itself failed (a controller that cannot be built)."""
    return failed_record(spec, error, lost=lost)


def _results(jobs: list[EpisodeSpec], workers: int, backend: str) -> Iterator[dict[str, Any]]:
    if backend == "ray":
        yield from _ray_results(jobs)
    elif workers <= 1:
        for job in jobs:
            yield _run(job)
    else:
        yield from _worker_results(jobs, workers)


SEND_ATTEMPTS = 3


def _worker_loop(conn: Connection) -> None:
    """A worker process: run the jobs it is sent, one at a time, until it is sent None."""
    while True:
        try:
            job = conn.recv()
        except EOFError:
            return
        if job is None:
            return
        conn.send(_run(job))


class _Worker:
    """One spawned worker process and the job it is running (None when idle)."""

    def __init__(self, ctx: multiprocessing.context.BaseContext):
        self.conn, child = ctx.Pipe()
        self.process = ctx.Process(target=_worker_loop, args=(child,), daemon=True)
        self.process.start()
        child.close()
        self.job: EpisodeSpec | None = None

    def give(self, job: EpisodeSpec) -> bool:
        """Send a job; False if the process is gone (the job never started)."""
        try:
            self.conn.send(job)
        except OSError:
            return False
        self.job = job
        return True

    def stop(self) -> None:
        try:
            self.conn.send(None)
        except OSError:
            pass
        self.process.join(timeout=5)
        if self.process.is_alive():
            self.process.kill()
            self.process.join()
        self.conn.close()


def _worker_results(jobs: list[EpisodeSpec], workers: int) -> Iterator[dict[str, Any]]:
    """Records as workers finish them. A worker that dies yields its job as errored and is replaced."""
    ctx = multiprocessing.get_context("spawn")
    queue = deque(jobs)
    pool = [_Worker(ctx) for _ in range(min(workers, len(queue)))]

    def feed(k: int) -> list[EpisodeSpec]:
        """Give worker k the next job, replacing a worker that cannot take it; a job that three fresh
        workers could not take is returned as lost, and the next one is tried."""
        lost = []
        while queue:
            job = queue.popleft()
            for _ in range(SEND_ATTEMPTS):
                if pool[k].give(job):
                    return lost
                pool[k].stop()
                pool[k] = _Worker(ctx)
            lost.append(job)
        return lost

    try:
        for k in range(len(pool)):
            for job in feed(k):
                yield _errored(job, "WorkerDied: no worker process could take this episode", lost=True)
        while any(w.job is not None for w in pool):
            busy = [w for w in pool if w.job is not None]
            ready = set(wait([w.conn for w in busy] + [w.process.sentinel for w in busy]))
            for k, worker in enumerate(pool):
                if worker.job is None or not (worker.conn in ready or worker.process.sentinel in ready):
                    continue
                record = None
                try:
                    if worker.conn.poll():
                        record = worker.conn.recv()
                except (EOFError, OSError):
                    record = None
                if record is None:  # the process ended without an answer
                    worker.process.join()
                    code = worker.process.exitcode
                    yield _errored(worker.job, f"WorkerDied: the worker process running this episode ended "
                                               f"(exit code {code}) before it finished", lost=True)
                    worker.job = None
                    worker.conn.close()
                    if queue:  # a fresh worker takes its place (none is needed when nothing is left)
                        pool[k] = _Worker(ctx)
                else:
                    yield record
                    worker.job = None
                for job in feed(k):
                    yield _errored(job, "WorkerDied: no worker process could take this episode", lost=True)
    finally:
        for worker in pool:
            worker.stop()


def _ray_results(jobs: list[EpisodeSpec]) -> Iterator[dict[str, Any]]:
    try:
        import ray
    except ImportError as exc:
        raise RuntimeError("--backend ray needs Ray: pip install 'locobench[ray]'") from exc
    ray.init(ignore_reinit_error=True)
    remote = ray.remote(max_retries=0)(_run)
    pending = {remote.remote(job): job for job in jobs}
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        job = pending.pop(done[0])
        try:
            yield ray.get(done[0])
        except Exception as exc:  # the worker died (ray.exceptions.WorkerCrashedError, ...): only this episode
            yield _errored(job, f"{type(exc).__name__}: {exc}", lost=True)


def identified(specs: Iterable[EpisodeSpec]) -> list[EpisodeSpec]:
    """The specs with the identity of the code they run filled in (eval/provenance.py; once per
    robot and controller). A controller that cannot be named keeps an empty identity: its
    episodes fail with make_controller's error."""
    cache: dict[tuple[str, str], CodeIdentity] = {}
    out = []
    for s in specs:
        if not s.code.source:
            key = (s.robot, s.controller)
            if key not in cache:
                try:
                    cache[key] = code_identity(s.robot, s.controller)
                except (ValueError, ImportError, TypeError):
                    cache[key] = CodeIdentity()
            s = replace(s, code=cache[key])
        out.append(s)
    return out


def run_sweep(jobs: Iterable[EpisodeSpec], out_dir: Path, workers: int = 1, backend: str = "local",
              progress: bool = True) -> list[dict[str, Any]]:
    """Run every episode not already in out_dir/results.jsonl (or there only with an error); return
    the file's records, the latest per episode. Controllers are names with options or
    `module:Factory` import paths (importable in the worker processes too). One sweep writes into a
    directory at a time (eval/output_lock.py)."""
    if backend not in ("local", "ray"):
        raise ValueError(f"unknown backend {backend!r}; expected 'local' or 'ray'")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be a whole number >= 1, got {workers!r}")
    if out_dir.exists() and not out_dir.is_dir():
        raise ValueError(f"output directory {out_dir} is a file; give a directory")
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "results.jsonl"
    jobs = identified(jobs)
    with output_lock(out_dir):
        done = {record_key(r) for r in load_results(path) if not r.get("error")}  # errored episodes run again
        todo = list(dict.fromkeys(j for j in jobs if j.key not in done))
        bar = tqdm(total=len(todo), desc="episodes", unit="ep", disable=not progress)
        _end_with_newline(path)  # a line cut short by an interruption must not swallow the next record
        changed = []
        with path.open("a") as f:
            for record in _results(todo, workers, backend):
                if (record.get("error") or "").startswith(CODE_CHANGED):
                    changed.append(record["error"])
                f.write(json.dumps(record) + "\n")
                f.flush()
                bar.set_postfix_str(f"{record['robot']}/{record['controller']}/{record['scenario']}: "
                                    f"{'ok' if record['success'] else 'FAIL'}")
                bar.update()
        bar.close()
        records = latest_records(load_results(path, warn=False))
    if changed:
        raise RuntimeError(changed[0])
    return records
