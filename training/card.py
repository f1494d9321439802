"""Policy cards: what a shipped policy is, how it was made, and what it does on the benchmark."""

from __future__ import annotations

from typing import Any


def policy_card(summary: dict[str, Any], records: list[dict[str, Any]], command: str) -> str:
    """Markdown card from a `locobench train` summary (train.json) and `locobench eval` records."""
    lines = [
        f"# {summary['robot']} PPO policy ({summary['framework']})",
        "",
        f"- trained with: `{command}`",
        f"- environment steps: {summary['env_steps']:,} ({summary['iterations']} iterations), seed {summary['seed']}",
        f"- wall time: {summary['wall_s'] / 60:.1f} min on {summary['machine']}",
        f"- task: {summary['task']}; final training metrics: {summary.get('metrics', {})}",
        f"- control: {1 / summary['control_dt']:.0f} Hz position targets, evaluated at the benchmark's 0.002 s physics",
        "",
        "## Benchmark results (`locobench eval`, one seed)",
        "",
        "| scenario | success | vel RMSE (m/s) | fall time (s) |",
        "|---|---|---|---|",
    ]
    for r in records:
        vel = "–" if r["vel_rmse"] is None else f"{r['vel_rmse']:.3f}"
        fall = "–" if r["fall_time_s"] is None else f"{r['fall_time_s']:.2f}"
        lines.append(f"| `{r['scenario']}` | {'yes' if r['success'] else 'no'} | {vel} | {fall} |")
    return "\n".join(lines) + "\n"
