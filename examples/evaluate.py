"""Score controllers from Python instead of the CLI: run_episode, run_sweep and the report.

    python examples/evaluate.py
"""

from pathlib import Path
from tempfile import mkdtemp

from locobench.eval.report import write_reports
from locobench.eval.runner import run_episode
from locobench.eval.sweep import Job, run_sweep

# one episode -> one results.jsonl record
record = run_episode("quadruped", "stand", "push:dv=0.3,dir=90", seed=0)
print({k: record[k] for k in ("success", "fell", "impulse_Ns", "act_ms_p95")})

# a sweep: resumable, parallel with workers=N, same records as `locobench eval`
out = Path(mkdtemp(prefix="locobench-"))
jobs = [Job(robot, "stand", scenario, seed=0) for robot in ("quadruped", "biped")
        for scenario in ("flat:vx=0,duration=2", "push:dv=0.25,dir=0")]
records = run_sweep(jobs, out, workers=1, progress=False)
print(write_reports(records, out))
