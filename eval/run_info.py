"""run.json: what reproduces a results directory (the command, the code, the libraries, the machine).

Every `locobench eval` into a directory appends one entry, so a results.jsonl filled across
several sittings (the full preset resumes) lists each of them; the report prints them all.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import shlex
import subprocess
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

RUN_FILE = "run.json"
LIBRARIES = ("mujoco", "numpy", "scipy", "osqp", "casadi", "torch", "gymnasium", "stable-baselines3", "rsl-rl-lib",
             "matplotlib", "ray")


def _version(name: str) -> str | None:
    try:
        return version(name)
    except PackageNotFoundError:
        return None


def source_commit() -> str:
    """The locobench git commit this code runs from (with "+dirty" for uncommitted changes), or "unknown"."""
    root = Path(__file__).resolve().parent.parent
    try:
        commit = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10, check=True).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("+dirty" if dirty else "")


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def run_entry(argv: list[str], seeds: list[int]) -> dict[str, Any]:
    return {
        "command": shlex.join(argv),
        "started_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "locobench_commit": source_commit(),
        "locobench_version": _version("locobench"),
        "python": platform.python_version(),
        "libraries": {name: _version(name) for name in LIBRARIES},
        "machine": {"platform": platform.platform(), "cpu": _cpu_model(), "cores": os.cpu_count()},
        "seeds": seeds,
    }


def record_run(out_dir: Path, argv: list[str], seeds: list[int]) -> int:
    """Append this run's entry; returns its index (for finish_run)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    runs = read_runs(out_dir)
    runs.append(run_entry(argv, seeds))
    _write(out_dir, runs)
    return len(runs) - 1


def _write(out_dir: Path, runs: list[dict[str, Any]]) -> None:
    """run.json whole or not at all: a temporary file renamed over it (the eval's lock on the directory
    keeps a second writer out)."""
    tmp = out_dir / f".{RUN_FILE}.{os.getpid()}.tmp"
    tmp.write_text(json.dumps(runs, indent=1) + "\n")
    os.replace(tmp, out_dir / RUN_FILE)


def finish_run(out_dir: Path, index: int, status: str) -> None:
    """Stamp the entry with its end and wall time, so that a benchmark filled across sittings adds
    up to its total cost (status: "finished", "errors", "interrupted" or "failed")."""
    runs = read_runs(out_dir)
    if not 0 <= index < len(runs):
        return
    end = datetime.datetime.now(datetime.timezone.utc)
    entry = runs[index]
    entry["ended_utc"], entry["status"] = end.isoformat(timespec="seconds"), status
    try:
        entry["wall_s"] = round((end - datetime.datetime.fromisoformat(entry["started_utc"])).total_seconds(), 1)
    except (KeyError, ValueError):
        pass
    _write(out_dir, runs)


def read_runs(out_dir: Path) -> list[dict[str, Any]]:
    path = out_dir / RUN_FILE
    if not path.exists():
        return []
    try:
        runs = json.loads(path.read_text())
    except json.JSONDecodeError:
        return []  # a run.json cut short: the report says less, the results are untouched
    return runs if isinstance(runs, list) else []
