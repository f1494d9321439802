"""summary.csv and summary.md from results.jsonl records: the comparison table, per robot."""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

# means over a row's episodes (None where no episode has the value)
MEAN_FIELDS = ("vel_rmse", "yaw_rate_rmse", "cost_of_transport", "electrical_cost_of_transport",
               "touchdown_speed_median", "touchdown_speed_max", "penetration_max_mm", "slip_speed_median",
               "envelope_frac", "act_ms_mean", "act_ms_p95", "solve_ms_mean", "solve_ms_p95")
SUMMARY_FIELDS = ["robot", "controller", "scenario", "episodes", "success_rate", "fall_rate", *MEAN_FIELDS,
                  "solver_failures", "errors"]


def _mean(values: list[Any]) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def summarise(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (robot, controller, scenario), in first-seen order."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        groups[(r["robot"], r["controller"], r["scenario"])].append(r)
    rows = []
    for (robot, controller, scenario), rs in groups.items():
        row: dict[str, Any] = {"robot": robot, "controller": controller, "scenario": scenario, "episodes": len(rs),
                               "success_rate": float(np.mean([r["success"] for r in rs])),
                               "fall_rate": float(np.mean([r["fell"] for r in rs])),
                               "solver_failures": int(sum(r.get("solver_failures") or 0 for r in rs)),
                               "errors": sum(1 for r in rs if r.get("error"))}
        for key in MEAN_FIELDS:
            row[key] = _mean([r.get(key) for r in rs])
        rows.append(row)
    return rows


def _fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def markdown(rows: list[dict[str, Any]]) -> str:
    """Per robot: controllers x scenarios, each cell 'success % (vel RMSE m/s)', then timing."""
    out = []
    for robot in dict.fromkeys(r["robot"] for r in rows):
        rs = [r for r in rows if r["robot"] == robot]
        scenarios = list(dict.fromkeys(r["scenario"] for r in rs))
        controllers = list(dict.fromkeys(r["controller"] for r in rs))
        cell = {(r["controller"], r["scenario"]): r for r in rs}
        out.append(f"### {robot}\n")
        out.append("success % (velocity RMSE, m/s) per scenario; act() p95 in ms over all episodes\n")
        out.append("| controller | " + " | ".join(f"`{s}`" for s in scenarios) + " | act p95 ms |")
        out.append("|---|" + "---|" * (len(scenarios) + 1))
        for c in controllers:
            cells = []
            for s in scenarios:
                r = cell.get((c, s))
                cells.append("" if r is None else f"{100 * r['success_rate']:.0f} ({_fmt(r['vel_rmse'])})")
            act = _mean([cell[(c, s)]["act_ms_p95"] for s in scenarios if (c, s) in cell])
            out.append(f"| {c} | " + " | ".join(cells) + f" | {_fmt(act, 3)} |")
        out.append("")
    return "\n".join(out)


def write_reports(records: list[dict[str, Any]], out_dir: Path) -> str:
    """Write summary.csv and summary.md; return the markdown."""
    rows = summarise(records)
    with (out_dir / "summary.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=SUMMARY_FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    text = markdown(rows)
    (out_dir / "summary.md").write_text(text)
    return text
