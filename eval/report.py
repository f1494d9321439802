"""summary.csv, summary.md, families.csv and report.html, all derived from results.jsonl (and the
searches in families.json): the comparison tables, per robot, with intervals and episode counts."""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from locobench.eval.benchmark import Planned, family_results
from locobench.eval.stats import bootstrap_interval, wilson_interval

# means over a row's episodes (None where no episode has the value)
MEAN_FIELDS = ("vel_rmse", "vel_rmse_cycle", "yaw_rate_rmse", "cost_of_transport", "electrical_cost_of_transport",
               "touchdown_speed_median", "touchdown_speed_max", "penetration_max_mm", "slip_speed_median",
               "envelope_frac", "act_ms_mean", "act_ms_p95", "solve_ms_mean", "solve_ms_p95")
INTERVAL_FIELDS = ("vel_rmse", "cost_of_transport")  # with a bootstrap interval of the mean
ROW_KEYS = ("robot", "controller", "terrain_info", "timing", "scenario")
SUMMARY_FIELDS = [*ROW_KEYS, "episodes", "success_rate", "success_low", "success_high", "fall_rate", *MEAN_FIELDS,
                  *(f"{k}_{b}" for k in INTERVAL_FIELDS for b in ("low", "high", "n")), "solver_failures", "errors"]
FAMILY_FIELDS = ["robot", "controller", "terrain_info", "timing", "kind", "family", "axis", "unit", "value",
                 "failed_at", "seeds", "episodes", "complete"]


def _mean(values: list[Any]) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def summarise(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (robot, controller, terrain info, timing, scenario), in first-seen order."""
    groups: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        groups[tuple(r.get(k, d) for k, d in zip(ROW_KEYS, ("", "", "map", "sync", ""), strict=True))].append(r)
    rows = []
    for key, rs in groups.items():
        wins = sum(bool(r["success"]) for r in rs)
        low, high = wilson_interval(wins, len(rs))
        row: dict[str, Any] = {**dict(zip(ROW_KEYS, key, strict=True)), "episodes": len(rs),
                               "success_rate": wins / len(rs), "success_low": low, "success_high": high,
                               "fall_rate": float(np.mean([r["fell"] for r in rs])),
                               "solver_failures": int(sum(r.get("solver_failures") or 0 for r in rs)),
                               "errors": sum(1 for r in rs if r.get("error"))}
        for k in MEAN_FIELDS:
            row[k] = _mean([r.get(k) for r in rs])
        for k in INTERVAL_FIELDS:
            ci = bootstrap_interval([r.get(k) for r in rs])
            row[f"{k}_low"], row[f"{k}_high"] = ci if ci else (None, None)
            row[f"{k}_n"] = sum(r.get(k) is not None for r in rs)  # episodes behind the mean (None: did not move)
        rows.append(row)
    return rows


def fmt(value: Any, digits: int = 2) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def row_name(row: dict[str, Any]) -> str:
    name = f"{row['controller']} ({row.get('terrain_info', 'map')})"
    return name if row.get("timing", "sync") == "sync" else f"{name} [{row['timing']}]"


def success_cell(row: dict[str, Any]) -> str:
    """'80 [38–96] n=5 (0.12)': success %, its Wilson interval, episodes, mean velocity RMSE."""
    return (f"{100 * row['success_rate']:.0f} [{100 * row['success_low']:.0f}–{100 * row['success_high']:.0f}] "
            f"n={row['episodes']} ({fmt(row['vel_rmse'])})")


def scenario_tables(rows: list[dict[str, Any]]) -> list[tuple[str, list[str], list[list[str]]]]:
    """Per robot: (title, header, body) of controllers x scenarios."""
    out = []
    for robot in dict.fromkeys(r["robot"] for r in rows):
        rs = [r for r in rows if r["robot"] == robot]
        scenarios = list(dict.fromkeys(r["scenario"] for r in rs))
        names = list(dict.fromkeys(row_name(r) for r in rs))
        cell = {(row_name(r), r["scenario"]): r for r in rs}
        body = []
        for name in names:
            cells = [success_cell(cell[(name, s)]) if (name, s) in cell else "" for s in scenarios]
            act = _mean([cell[(name, s)]["act_ms_p95"] for s in scenarios if (name, s) in cell])
            body.append([name, *cells, fmt(act, 3)])
        out.append((f"{robot}: scenarios", ["controller", *(f"`{s}`" for s in scenarios), "act p95 ms"], body))
    return out


def family_tables(families: list[dict[str, Any]]) -> list[tuple[str, list[str], list[list[str]]]]:
    """Per robot and family string: controllers x axes, each cell the number found and the level
    beyond it that failed (the threshold lies between the two), with the seeds behind it."""
    out = []
    for robot in dict.fromkeys(f["robot"] for f in families):
        for family in dict.fromkeys(f["family"] for f in families if f["robot"] == robot):
            fs = [f for f in families if f["robot"] == robot and f["family"] == family]
            axes = list(dict.fromkeys(f["axis"] for f in fs))
            cell = {(row_name(f), f["axis"]): f for f in fs}
            body = []
            for name in dict.fromkeys(row_name(f) for f in fs):
                cells = []
                for a in axes:
                    f = cell.get((name, a))
                    if f is None:
                        cells.append("")
                        continue
                    fails = f" (fails {f['failed_at']:g})" if f["failed_at"] is not None else ""
                    value = "none" if f["value"] is None else f"{f['value']:g}"
                    cells.append(f"{value}{fails}{'' if f['complete'] else ' …'}")
                body.append([name, *cells])
            units = {f["axis"]: f["unit"] for f in fs}
            seeds = max(f["seeds"] for f in fs)
            title = f"{robot}: {family} (>= 80 % of {seeds} seed{'s' if seeds > 1 else ''} per level)"
            out.append((title, ["controller", *(f"{a} ({units[a]})" for a in axes)], body))
    return out


def _markdown_table(title: str, header: list[str], body: list[list[str]]) -> str:
    lines = [f"### {title}\n", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines) + "\n"


def markdown(rows: list[dict[str, Any]], families: list[dict[str, Any]] | None = None) -> str:
    """The tables of summary.md."""
    parts = []
    if rows:
        parts.append("Cells: success % [95 % Wilson interval] n=episodes (mean velocity RMSE, m/s). Rows say what "
                     "the controller read of the terrain (map or blind).\n")
        parts += [_markdown_table(*t) for t in scenario_tables(rows)]
    if families:
        parts.append("Families: the hardest level passed by >= 80 % of seeds (fails: the next harder level, which "
                     "did not pass); 'none': not even the first level; '…': the search is unfinished.\n")
        parts += [_markdown_table(*t) for t in family_tables(families)]
    return "\n".join(parts)


def write_reports(records: list[dict[str, Any]], out_dir: Path, planned: list[Planned] | None = None,
                  html: bool = True) -> str:
    """Write summary.csv, families.csv, summary.md and report.html; return the markdown."""
    from locobench.eval.html_report import write_html

    family_keys = {(p.row.robot, p.row.controller, s) for p in planned or [] for s in p.search.scenarios}
    plain = [r for r in records if (r["robot"], r["controller"], r["scenario"]) not in family_keys]
    rows = summarise(plain)
    families = family_results(planned or [], records)
    with (out_dir / "summary.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=SUMMARY_FIELDS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    if families:
        with (out_dir / "families.csv").open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=FAMILY_FIELDS, extrasaction="ignore")
            writer.writeheader()
            writer.writerows({**fam, "episodes": sum(lv["n"] for lv in fam["levels"])} for fam in families)
    text = markdown(rows, families)
    (out_dir / "summary.md").write_text(text)
    if html:
        write_html(out_dir, records, rows, families)
    return text
