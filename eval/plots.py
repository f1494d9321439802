"""The report's figures, drawn with matplotlib (Agg, headless) and returned as PNG bytes.

Each function takes what eval/report.py derived from results.jsonl (family rows of
eval/benchmark.family_results, or records) and returns None when there is nothing to draw.
"""

from __future__ import annotations

import io
import math
from collections import defaultdict
from typing import Any

import numpy as np

DPI = 110


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # no display needed, and no GL
    import matplotlib.pyplot as plt

    return plt


def _png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI, bbox_inches="tight")
    _pyplot().close(fig)
    return buffer.getvalue()


def row_label(row: dict[str, Any]) -> str:
    """controller, with what it read of the terrain and, when not synchronous, its timing."""
    label = f"{row['controller']} ({row['terrain_info']})"
    return label if row.get("timing", "sync") == "sync" else f"{label} [{row['timing']}]"


def _latest_family(rows: list[dict[str, Any]], kind: str, robot: str) -> list[dict[str, Any]]:
    """The rows of one kind for a robot, per axis of the family string searched last on it (two
    push_sweeps with other resolutions in one directory would otherwise be drawn as one zig-zagging
    curve; `terrain_ladder:type=stairs_up` and `...type=rough` are two axes and both stay)."""
    rows = [r for r in rows if r["kind"] == kind and r["robot"] == robot]
    latest = {r["axis"]: r["family"] for r in rows}  # the last one wins
    return [r for r in rows if r["family"] == latest[r["axis"]]]


def _by_label(rows: list[dict[str, Any]]) -> dict[str, list[dict[str, Any]]]:
    out: dict[str, list[dict[str, Any]]] = defaultdict(list)
    for r in rows:
        out[row_label(r)].append(r)
    return out


def push_envelope(rows: list[dict[str, Any]], robot: str) -> bytes | None:
    """Polar plot: per direction the largest push survived, one closed curve per controller."""
    rows = _latest_family(rows, "push_sweep", robot)
    if not rows:
        return None
    plt = _pyplot()
    fig = plt.figure(figsize=(5.5, 5.0))
    ax = fig.add_subplot(projection="polar")
    top = 0.0
    for label, rs in _by_label(rows).items():
        rs = sorted(rs, key=lambda r: float(r["axis"].partition("=")[2]))
        angles = [math.radians(float(r["axis"].partition("=")[2])) for r in rs]
        values = [r["value"] or 0.0 for r in rs]
        top = max(top, *values, *(v for r in rs for v in [r["failed_at"] or 0.0]))
        ax.plot(angles + angles[:1], values + values[:1], marker="o", label=label)
    ax.set_theta_zero_location("N")  # 0 deg = forward, up; 90 deg = left
    ax.set_rlim(0, max(top, 0.5) * 1.05)
    ax.set_title(f"{robot}: push envelope (m/s survived, >= 80 % of seeds)", fontsize=10)
    ax.legend(loc="upper right", bbox_to_anchor=(1.45, 1.1), fontsize=8)
    return _png(fig)


def _grouped_bars(rows: list[dict[str, Any]], value, title: str, ylabel: str, annotate) -> bytes | None:
    if not rows:
        return None
    plt = _pyplot()
    axes = list(dict.fromkeys(r["axis"] for r in rows))
    groups = _by_label(rows)
    width = 0.8 / max(1, len(groups))
    fig, ax = plt.subplots(figsize=(max(5.0, 1.2 * len(axes) + 2), 3.6))
    x = np.arange(len(axes))
    for k, (label, rs) in enumerate(groups.items()):
        cell = {r["axis"]: r for r in rs}
        heights = [value(cell[a]) if a in cell else 0.0 for a in axes]
        bars = ax.bar(x + (k - (len(groups) - 1) / 2) * width, heights, width, label=label)
        for bar, a in zip(bars, axes, strict=True):
            if a in cell:
                ax.annotate(annotate(cell[a]), (bar.get_x() + bar.get_width() / 2, bar.get_height()),
                            ha="center", va="bottom", fontsize=7)
    ax.set_xticks(x, axes, fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    return _png(fig)


def terrain_ladders(rows: list[dict[str, Any]], robot: str) -> bytes | None:
    """Bars: per terrain type, the number of ladder levels crossed (annotated with the size)."""
    rows = _latest_family(rows, "terrain_ladder", robot)
    return _grouped_bars(rows, lambda r: 0.0 if r["best_level"] is None else r["best_level"] + 1.0,
        f"{robot}: terrain ladders (levels crossed in >= 80 % of seeds)", "levels crossed",
        lambda r: "-" if r["value"] is None else f"{r['value']:g}")


def speed_envelope(rows: list[dict[str, Any]], robot: str) -> bytes | None:
    """Bars: the largest forward and lateral speed (m/s) and yaw rate (rad/s) tracked."""
    rows = _latest_family(rows, "speed_sweep", robot)
    return _grouped_bars(rows, lambda r: r["value"] or 0.0, f"{robot}: speed envelope (largest command tracked)",
                         "m/s (yaw: rad/s)", lambda r: "-" if r["value"] is None else f"{r['value']:g}")


def cost_of_transport(records: list[dict[str, Any]], robot: str) -> bytes | None:
    """Mechanical (solid) and electrical (dashed) cost of transport against commanded forward speed,
    from the successful forward-walking episodes (the speed sweep's and any other flat:vx=...)."""
    points: dict[str, list[tuple[float, float, float | None]]] = defaultdict(list)
    for r in records:
        p = r.get("params") or {}
        if (r["robot"] != robot or not r["success"] or not r["scenario"].startswith("flat:")
                or not p.get("vx") or p.get("vy") or p.get("yaw") or r.get("cost_of_transport") is None
                or any(k in p for k in ("payload", "strength", "latency", "noise", "friction"))):
            continue
        points[row_label(r)].append((p["vx"], r["cost_of_transport"], r.get("electrical_cost_of_transport")))
    if not points:
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 3.8))
    for label, pts in points.items():
        by_speed: dict[float, list[tuple[float, float | None]]] = defaultdict(list)
        for v, mech, elec in pts:
            by_speed[v].append((mech, elec))
        speeds = sorted(by_speed)
        mech = [np.mean([m for m, _ in by_speed[v]]) for v in speeds]
        line = ax.plot(speeds, mech, marker="o", label=label)[0]
        elec = [np.mean([e for _, e in by_speed[v] if e is not None] or [np.nan]) for v in speeds]
        ax.plot(speeds, elec, linestyle="--", marker="x", color=line.get_color())
    ax.set_xlabel("commanded forward speed (m/s)")
    ax.set_ylabel("cost of transport")
    ax.set_yscale("log")
    ax.set_title(f"{robot}: cost of transport (solid: mechanical, dashed: electrical)", fontsize=10)
    ax.legend(fontsize=8)
    return _png(fig)


def timing_cdfs(records: list[dict[str, Any]], robot: str, field: str = "act_ms") -> bytes | None:
    """CDF of act() (or solve) time per controller: each episode's quantiles pooled."""
    pooled: dict[str, list[float]] = defaultdict(list)
    for r in records:
        q = r.get(f"{field}_quantiles")
        if r["robot"] == robot and q:
            pooled[row_label(r)].extend(q)
    if not pooled:
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6.0, 3.6))
    for label, values in pooled.items():
        v = np.sort(np.asarray(values))
        ax.plot(np.maximum(v, 1e-3), np.linspace(0, 1, v.size), label=label)
    ax.set_xscale("log")
    ax.set_xlabel(f"{field.replace('_ms', '()')} time per call (ms)")
    ax.set_ylabel("fraction of calls")
    ax.set_title(f"{robot}: {field.replace('_ms', '')} time distribution (all episodes)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return _png(fig)


def mismatch_curves(rows: list[dict[str, Any]], robot: str) -> bytes | None:
    """Success rate against severity, one panel per mismatch kind, one line per controller."""
    rows = _latest_family(rows, "mismatch", robot)
    if not rows:
        return None
    plt = _pyplot()
    kinds = list(dict.fromkeys(r["axis"] for r in rows))
    fig, axes = plt.subplots(1, len(kinds), figsize=(3.0 * len(kinds), 3.0), squeeze=False)
    for ax, kind in zip(axes[0], kinds, strict=True):
        for label, rs in _by_label([r for r in rows if r["axis"] == kind]).items():
            levels = sorted(rs[0]["levels"], key=lambda lv: lv["level"])
            ax.plot([lv["value"] for lv in levels], [100 * lv["rate"] for lv in levels], marker="o", label=label)
        ax.set_title(kind, fontsize=9)
        ax.set_ylim(-5, 105)
        ax.set_xlabel(rows[0]["unit"] if len(kinds) == 1 else next(r["unit"] for r in rows if r["axis"] == kind),
                      fontsize=8)
    axes[0][0].set_ylabel("success %")
    axes[0][-1].legend(fontsize=7)
    fig.suptitle(f"{robot}: model mismatch", fontsize=10)
    return _png(fig)
