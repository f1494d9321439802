"""Score controllers from Python instead of the CLI: run_episode, run_sweep, a family search and the report.

    python examples/evaluate.py
"""

from pathlib import Path
from tempfile import mkdtemp

from locobench.eval.benchmark import Row, family_results, run_benchmark
from locobench.eval.episode import EpisodeSpec
from locobench.eval.report import write_reports
from locobench.eval.runner import run_episode
from locobench.eval.sweep import run_sweep

# one episode -> one results.jsonl record; a seed varies the push time, joint noise and friction
record = run_episode("quadruped", "stand", "push:dv=0.3,dir=90,vx=0", seed=0)
print({k: record[k] for k in ("success", "failure", "push_start_s", "friction", "impulse_Ns", "terrain_info")})

# a sweep: resumable, parallel with workers=N, same records as `locobench eval`
out = Path(mkdtemp(prefix="locobench-"))
jobs = [EpisodeSpec(robot, "stand", scenario, seed=0) for robot in ("quadruped", "biped")
        for scenario in ("flat:vx=0,duration=2", "push:dv=0.25,dir=0,vx=0")]
records = run_sweep(jobs, out, workers=1, progress=False)
print(write_reports(records, out))

# a family: the push threshold in two directions, climbing 0.5 m/s levels with two seeds each; its
# number is where the fitted success probability crosses 80 %, with a 95 % interval
parts = [(Row("quadruped", "convex_mpc"), ["push_sweep:res=0.5,max=1.5,dirs=2"])]
records, searches = run_benchmark(parts, seeds=[0, 1], out_dir=out / "envelope", progress=False)
for row in family_results(searches, records):
    print(row["controller"], row["axis"], f"{row['value']:.2f} m/s [{row['low']:.2f}, {row['high']:.2f}]",
          [f"{lv['value']:g}: {lv['successes']}/{lv['n']}" for lv in row["levels"]])
write_reports(records, out / "envelope", searches)  # summary.md, families.csv, report.html
print("report:", out / "envelope" / "report.html")
