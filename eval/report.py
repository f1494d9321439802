"""summary.csv, summary.md, families.csv and report.html, all derived from results.jsonl (and the
searches in families.json): the comparison tables, per robot, with intervals and episode counts,
and what code each row ran."""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np
from locobench.eval.benchmark import Planned, family_results
from locobench.eval.code_identity import CodeIdentity
from locobench.eval.episode import record_key
from locobench.eval.scenarios import MISMATCH_KEYS
from locobench.eval.stats import bootstrap_interval, wilson_interval

# means over a row's episodes (None where no episode has the value)
MEAN_FIELDS = ("vel_rmse", "vel_rmse_cycle", "yaw_rate_rmse", "progress", "cost_of_transport",
               "electrical_cost_of_transport", "touchdown_speed_median", "touchdown_speed_max",
               "touchdown_impulse_median", "penetration_p95_mm", "penetration_max_mm", "leg_penetration_max_mm",
               "slip_speed_median", "slip_speed_p95", "slip_events", "envelope_frac", "recovery_time_s",
               "act_ms_mean", "act_ms_p95", "solve_ms_mean", "solve_ms_p95")
INTERVAL_FIELDS = ("vel_rmse", "cost_of_transport")  # with a bootstrap interval of the mean
ROW_KEYS = ("robot", "controller", "terrain_info", "timing", "scenario")
SUMMARY_FIELDS = [*ROW_KEYS, "episodes", "success_rate", "success_low", "success_high", "fall_rate", "achieved_vx",
                  "achieved_vy", "achieved_yaw_rate", *MEAN_FIELDS,
                  *(f"{k}_{b}" for k in INTERVAL_FIELDS for b in ("low", "high", "n")), "solver_failures", "errors",
                  "code"]
FAMILY_FIELDS = ["robot", "controller", "terrain_info", "timing", "kind", "family", "axis", "unit", "value", "low",
                 "high", "floor", "ceiling", "achieved", "seeds", "max_seeds", "episodes", "complete", "levels", "code"]


def _mean(values: list[Any]) -> float | None:
    v = [x for x in values if x is not None]
    return float(np.mean(v)) if v else None


def report_records(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One record per episode whatever code ran it: the latest (a rerun after a code change replaces
    the older record in the tables; `report --strict` refuses a directory where that happened).
    Lost episodes (a worker died) are left out: they are not scored."""
    latest: dict[tuple, dict[str, Any]] = {}
    for r in records:
        if r.get("lost"):  # the machine lost it: it says nothing about the controller
            continue
        key = record_key(r)
        latest.pop(key[:8], None)
        latest[key[:8]] = r  # without the code hashes
    return list(latest.values())


def row_name(row: dict[str, Any]) -> str:
    name = f"{row['controller']} ({row.get('terrain_info', 'map')})"
    return name if row.get("timing", "sync") == "sync" else f"{name} [{row['timing']}]"


def short_code(code: dict[str, Any] | None) -> str:
    c = CodeIdentity.from_dict(code)
    if c is None or not c.source:
        return "unknown"
    policy = f" policy {c.policy[:8]}" if c.policy else ""
    return f"{c.commit[:8]}{'+dirty' if c.dirty else ''} src {c.source[:8]} model {c.model[:8]}{policy}"


def summarise(records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per (robot, controller, terrain info, timing, scenario), in first-seen order."""
    groups: dict[tuple, list[dict[str, Any]]] = defaultdict(list)
    for r in records:
        groups[tuple(r.get(k, d) for k, d in zip(ROW_KEYS, ("", "", "map", "sync", ""), strict=True))].append(r)
    rows = []
    for key, rs in groups.items():
        wins = sum(bool(r["success"]) for r in rs)
        low, high = wilson_interval(wins, len(rs))
        achieved = [r.get("achieved") for r in rs if r.get("achieved")]
        row: dict[str, Any] = {**dict(zip(ROW_KEYS, key, strict=True)), "episodes": len(rs),
                               "success_rate": wins / len(rs), "success_low": low, "success_high": high,
                               "fall_rate": float(np.mean([r["fell"] for r in rs])),
                               "solver_failures": int(sum(r.get("solver_failures") or 0 for r in rs)),
                               "errors": sum(1 for r in rs if r.get("error")),
                               "code": "; ".join(sorted({short_code(r.get("code")) for r in rs}))}
        for i, k in enumerate(("achieved_vx", "achieved_vy", "achieved_yaw_rate")):
            row[k] = _mean([a[i] for a in achieved])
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


def success_cell(row: dict[str, Any]) -> str:
    """'80 [38–96] n=5, v 0.49, rms 0.05': success %, its Wilson interval, episodes, the achieved
    forward speed (m/s) and the cycle-averaged velocity error (m/s)."""
    return (f"{100 * row['success_rate']:.0f} [{100 * row['success_low']:.0f}–{100 * row['success_high']:.0f}] "
            f"n={row['episodes']}, v {fmt(row['achieved_vx'])}, rms {fmt(row['vel_rmse_cycle'])}")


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


def threshold_text(f: dict[str, Any]) -> str:
    """A family cell: '1.62 [1.41–1.75]', or its floor / ceiling; '…' while the search is unfinished.
    On ladders that run down (friction, motor strength) 'past the last level' is a smaller number."""
    up = f["top"] >= f["bottom"]
    if f["value"] is None:
        text = "–"
    elif f["floor"] and f["ceiling"]:
        text = "? (no level decides)"
    elif f["ceiling"]:  # passes past the hardest level: the interval's easy end is all we know
        text = f"{'≥' if up else '≤'} last {f['top']:g} ({'>' if up else '<'} {f['low' if up else 'high']:.3g})"
    elif f["floor"]:  # fails already at the easiest level
        text = f"{'<' if up else '>'} first {f['bottom']:g} ({'<' if up else '>'} {f['high' if up else 'low']:.3g})"
    else:
        text = f"{f['value']:.3g} [{f['low']:.3g}–{f['high']:.3g}]"
    if f.get("achieved") is not None and f["kind"] == "speed_sweep":
        text += f", achieved {f['achieved']:.2f}"
    return text + ("" if f["complete"] else " …")


def levels_text(f: dict[str, Any]) -> str:
    """Every level run: 'value: successes/n', easiest first."""
    return " ".join(f"{lv['value']:g}:{lv['successes']}/{lv['n']}" for lv in f["levels"])


def family_tables(families: list[dict[str, Any]]) -> list[tuple[str, list[str], list[list[str]]]]:
    """Per robot and family string: controllers x axes, each cell the fitted 0.8 threshold with its
    95 % interval. The mismatch grid is shown cell by cell (successes of n at each severity)."""
    out = []
    for robot in dict.fromkeys(f["robot"] for f in families):
        for family in dict.fromkeys(f["family"] for f in families if f["robot"] == robot):
            fs = [f for f in families if f["robot"] == robot and f["family"] == family]
            axes = list(dict.fromkeys(f["axis"] for f in fs))
            cell = {(row_name(f), f["axis"]): f for f in fs}
            names = list(dict.fromkeys(row_name(f) for f in fs))
            units = {f["axis"]: f["unit"] for f in fs}
            body = [[name, *(threshold_text(cell[(name, a)]) if (name, a) in cell else "" for a in axes)]
                    for name in names]
            seeds = max(f["seeds"] for f in fs)
            most = max(f["max_seeds"] for f in fs)
            added = f", up to {most} where uncertain" if most > seeds else ""
            title = f"{robot}: {family} (level where success crosses 80 %, 95 % interval; {seeds} seeds{added})"
            out.append((title, ["controller", *(f"{a} ({units[a]})" for a in axes)], body))
            if fs[0]["kind"] == "mismatch":
                for a in axes:
                    values = list(dict.fromkeys(lv["value"] for f in fs if f["axis"] == a for lv in f["levels"]))
                    grid = []
                    for name in names:
                        f = cell.get((name, a))
                        by_value = {lv["value"]: lv for lv in f["levels"]} if f else {}
                        grid.append([name, *(f"{by_value[v]['successes']}/{by_value[v]['n']}" if v in by_value
                                             else "" for v in values)])
                    out.append((f"{robot}: mismatch {a}, cell by cell (successes/episodes)",
                                ["controller", *(f"{v:g} {units[a]}" for v in values)], grid))
    return out


def contact_tables(records: list[dict[str, Any]]) -> list[tuple[str, list[str], list[list[str]]]]:
    """Per robot: how each row met the ground and spent energy, over its successful flat-ground
    walking episodes (plain scenarios and speed sweeps, no mismatch), saying how many."""
    out = []
    for robot in dict.fromkeys(r["robot"] for r in records):
        groups: dict[str, list[dict[str, Any]]] = defaultdict(list)
        for r in records:
            p = r.get("params") or {}
            if (r["robot"] == robot and r["success"] and r["scenario"].startswith("flat:") and
                    not any(k in p for k in MISMATCH_KEYS)):
                groups[row_name(r)].append(r)
        body = []
        for name, rs in groups.items():
            cot = [r["cost_of_transport"] for r in rs if r.get("cost_of_transport") is not None
                   and 0.4 <= (r.get("params") or {}).get("vx", 0.0) <= 0.6]
            td = [r["touchdown_speed_median"] for r in rs if r.get("touchdown_speed_median") is not None]
            ecot = [r["electrical_cost_of_transport"] for r in rs if r.get("electrical_cost_of_transport") is not None
                    and 0.4 <= (r.get("params") or {}).get("vx", 0.0) <= 0.6]
            peak = [max(r["peak_force_bw"]) for r in rs if r.get("peak_force_bw")]
            body.append([name, f"{len(rs)}", f"{fmt(_mean(cot))} / {fmt(_mean(ecot))} (n={len(cot)})",
                         f"{fmt(_mean(td))} (n={len(td)}, {sum(r.get('touchdown_count', 0) for r in rs)} touch-downs)",
                         fmt(_mean([r.get("touchdown_impulse_median") for r in rs]), 2), fmt(_mean(peak), 2),
                         f"{fmt(_mean([r.get('penetration_p95_mm') for r in rs]), 1)} / "
                         f"{fmt(_mean([r.get('penetration_max_mm') for r in rs]), 1)}",
                         fmt(_mean([r.get("slip_speed_p95") for r in rs]), 3),
                         fmt(_mean([r.get("slip_events") for r in rs]), 1)])
        if body:
            out.append((f"{robot}: ground contact and energy (successful flat walking episodes)",
                        ["controller", "episodes", "CoT mechanical / electrical at 0.4–0.6 m/s",
                         "touch-down speed median m/s", "touch-down impulse N s", "peak foot force / weight",
                         "penetration p95 / max mm", "slip speed p95 m/s", "slip events / episode"], body))
    return out


def code_table(records: list[dict[str, Any]]) -> tuple[str, list[str], list[list[str]]]:
    """Which code made each row: commit, source, model and policy hashes, and how many episodes."""
    groups: dict[tuple[str, str], dict[str, int]] = defaultdict(lambda: defaultdict(int))
    for r in records:
        groups[(r["robot"], row_name(r))][short_code(r.get("code"))] += 1
    body = [[robot, name, "; ".join(f"{code} ({n})" for code, n in codes.items())]
            for (robot, name), codes in groups.items()]
    return "code behind each row (commit, hashes of the episode's source, robot model and policy; episodes)", \
        ["robot", "row", "code"], body


def _markdown_table(title: str, header: list[str], body: list[list[str]]) -> str:
    lines = [f"### {title}\n", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines) + "\n"


def markdown(rows: list[dict[str, Any]], families: list[dict[str, Any]] | None = None,
             records: list[dict[str, Any]] | None = None) -> str:
    """The tables of summary.md."""
    parts = []
    if rows:
        parts.append("Cells: success % [95 % Wilson interval] n=episodes, the achieved forward speed (m/s) and the "
                     "velocity error averaged over each gait cycle (RMS, m/s). Rows say what the controller read of "
                     "the terrain (map or blind).\n")
        parts += [_markdown_table(*t) for t in scenario_tables(rows)]
    if families:
        parts.append("Families: the level at which the success probability, fitted over every level run, crosses "
                     "80 %, with its 95 % profile-likelihood interval; 'last'/'first': the interval reaches past the "
                     "sweep's last or first level (a ceiling or a floor); '…': the search is unfinished. "
                     "families.csv has every level's counts.\n")
        parts += [_markdown_table(*t) for t in family_tables(families)]
    if records:
        parts += [_markdown_table(*t) for t in contact_tables(records)]
        parts.append(_markdown_table(*code_table(records)))
    return "\n".join(parts)


def write_reports(records: list[dict[str, Any]], out_dir: Path, planned: list[Planned] | None = None,
                  html: bool = True, comparisons: list[dict[str, Any]] | None = None) -> str:
    """Write summary.csv, families.csv, summary.md and report.html; return the markdown."""
    from locobench.eval.html_report import write_html

    records = report_records(records)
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
            writer.writerows({**fam, "episodes": sum(lv["n"] for lv in fam["levels"]), "levels": levels_text(fam),
                              "code": short_code(fam["code"])} for fam in families)
    text = markdown(rows, families, records)
    if comparisons:
        from locobench.eval.comparisons import markdown as comparison_markdown

        text += "\n" + comparison_markdown(comparisons)
    (out_dir / "summary.md").write_text(text)
    if html:
        write_html(out_dir, records, rows, families, comparisons or [])
    return text

