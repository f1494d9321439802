"""The report's figures, drawn with matplotlib (Agg, headless).

Each function takes what eval/report.py derived from results.jsonl (family rows of
eval/benchmark.family_results, or records) and a colour per row (`row_colors`: one colour per
controller row for the whole report, so a controller looks the same in every figure), and returns
a matplotlib Figure, or None when there is nothing to draw; `png(fig)` turns it into the bytes the
page inlines. Intervals are drawn as error bars or bands; legends sit outside the axes, below them.
"""

from __future__ import annotations

import io
import math
from collections import defaultdict
from typing import Any

import numpy as np
from locobench.eval.scenarios import MISMATCH_KEYS
from locobench.eval.stats import bootstrap_interval

DPI = 110
WIDE = 12.7  # inches: 1400 px at DPI
PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22",
           "#17becf", "#393b79", "#ad494a", "#8ca252", "#bd9e39", "#7b4173", "#3182bd")


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")  # no display needed, and no GL
    import matplotlib.pyplot as plt

    return plt


def png(fig) -> bytes | None:
    if fig is None:
        return None
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=DPI, bbox_inches="tight")
    _pyplot().close(fig)
    return buffer.getvalue()


def row_label(row: dict[str, Any]) -> str:
    """controller, with what it read of the terrain and, when not synchronous, its timing."""
    label = f"{row['controller']} ({row.get('terrain_info', 'map')})"
    return label if row.get("timing", "sync") == "sync" else f"{label} [{row['timing']}]"


def row_colors(rows: list[dict[str, Any]]) -> dict[str, str]:
    """Each row label's colour: one per controller, assigned in sorted order of the controllers (the
    same report, the same colours), so nmpc (map), nmpc (blind) and nmpc [realtime] share one and
    differ by line style (`row_style`)."""
    controllers = sorted({r["controller"] for r in rows})
    color = {c: PALETTE[i % len(PALETTE)] for i, c in enumerate(controllers)}
    return {row_label(r): color[r["controller"]] for r in rows}


def row_style(label: str) -> tuple[str, str | None]:
    """(line style, bar hatch) of a row's variant: the map and sync row solid, blind dashed, realtime dotted."""
    if "[realtime]" in label:
        return ":", ".."
    if "(blind)" in label:
        return "--", "//"
    return "-", None


def _legend(fig, ax, n: int) -> None:
    """Below the axes, outside the data, in as many columns as fit."""
    if n:
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=min(n, 4), fontsize=8, frameon=False)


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


def _bounds(r: dict[str, Any]) -> tuple[float, float, float]:
    """(estimate, low, high) of a family cell in its values; the interval as fitted (it may reach one
    level past the sweep: a floor or a ceiling)."""
    return r["value"], r["low"], r["high"]


def push_envelope(rows: list[dict[str, Any]], robot: str, colors: dict[str, str]):
    """Polar plot: per direction the push threshold (m/s), one closed curve per row, its 95 % interval
    as a band."""
    rows = [r for r in _latest_family(rows, "push_sweep", robot) if r["value"] is not None]
    if not rows:
        return None
    plt = _pyplot()
    fig = plt.figure(figsize=(7.5, 7.0))
    ax = fig.add_subplot(projection="polar")
    top = 0.0
    for label, rs in _by_label(rows).items():
        rs = sorted(rs, key=lambda r: float(r["axis"].partition("=")[2]))
        angles = [math.radians(float(r["axis"].partition("=")[2])) for r in rs]
        est, low, high = (np.array(v) for v in zip(*(_bounds(r) for r in rs), strict=True))
        closed = angles + angles[:1]
        ax.plot(closed, list(est) + [est[0]], marker="o", color=colors[label], label=label, lw=1.6,
                linestyle=row_style(label)[0])
        ax.fill_between(closed, list(np.maximum(low, 0)) + [max(low[0], 0)], list(high) + [high[0]],
                        color=colors[label], alpha=0.15, lw=0)
        top = max(top, float(high.max()))
    ax.set_theta_zero_location("N")  # 0 deg = forward, up; 90 deg = left
    ax.set_rlim(0, max(top, 0.5) * 1.05)
    ax.set_title(f"{robot}: push threshold (m/s at 80 % success; bands: 95 % intervals)", fontsize=10)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.06), ncol=3, fontsize=8, frameon=False)
    return fig


def _grouped_bars(rows: list[dict[str, Any]], colors: dict[str, str], title: str, ylabel: str):
    """One group per axis, one bar per row: the threshold with its 95 % interval as an error bar;
    faded where the interval reaches past the sweep (floor or ceiling: the bar is a bound)."""
    rows = [r for r in rows if r["value"] is not None]
    if not rows:
        return None
    plt = _pyplot()
    axes = list(dict.fromkeys(r["axis"] for r in rows))
    groups = _by_label(rows)
    width = 0.8 / max(1, len(groups))
    fig, ax = plt.subplots(figsize=(WIDE, 4.6))
    x = np.arange(len(axes))
    for k, (label, rs) in enumerate(groups.items()):
        cell = {r["axis"]: r for r in rs}
        pos = x + (k - (len(groups) - 1) / 2) * width
        for xi, a in zip(pos, axes, strict=True):
            if a not in cell:
                continue
            r = cell[a]
            est, low, high = _bounds(r)
            hatch = row_style(label)[1] or ("xx" if r["floor"] or r["ceiling"] else None)
            ax.bar(xi, est, width, color=colors[label], hatch=hatch, edgecolor="white",
                   label=label if a == next(iter(cell)) else None, alpha=0.55 if r["floor"] or r["ceiling"] else 1.0)
            ax.errorbar(xi, est, yerr=[[max(0.0, est - low)], [max(0.0, high - est)]], color="#222", capsize=2,
                        lw=0.8)
    ax.set_xticks(x, axes, fontsize=8)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(True, axis="y", alpha=0.3)
    _legend(fig, ax, len(groups))
    return fig


def terrain_ladders(rows: list[dict[str, Any]], robot: str, colors: dict[str, str]):
    """Per terrain type, the threshold as a fraction of the ladder crossed (level index + 1 over the
    number of levels), so that every type shares an axis; the sizes are in the table."""
    rows = _latest_family(rows, "terrain_ladder", robot)
    scaled = []
    for r in rows:
        if r["value"] is None:
            continue
        count = r["n_levels"]
        scaled.append({**r, "value": (r["index"] + 1) / count, "low": (r["index_low"] + 1) / count,
                       "high": (r["index_high"] + 1) / count, "bottom": 0.0, "top": 1.0})
    return _grouped_bars(scaled, colors, f"{robot}: terrain ladders (level crossed at 80 % success, as a fraction of "
                                         "the ladder; 95 % intervals)", "fraction of the ladder")


def speed_envelope(rows: list[dict[str, Any]], robot: str, colors: dict[str, str]):
    """The largest forward and lateral speed (m/s) and yaw rate (rad/s) tracked at 80 %."""
    return _grouped_bars(_latest_family(rows, "speed_sweep", robot), colors,
                         f"{robot}: speed envelope (largest command tracked at 80 % success; 95 % intervals)",
                         "m/s (yaw: rad/s)")


def cost_of_transport(records: list[dict[str, Any]], robot: str, colors: dict[str, str]):
    """Mechanical (solid) and electrical (dashed) cost of transport against commanded forward speed,
    from the successful forward-walking episodes (the speed sweep's and any other flat:vx=...), with
    bootstrap 95 % intervals of the mean at each speed."""
    points: dict[str, list[tuple[float, float, float | None]]] = defaultdict(list)
    for r in records:
        p = r.get("params") or {}
        if (r["robot"] != robot or not r["success"] or not r["scenario"].startswith("flat:")
                or not p.get("vx") or p.get("vy") or p.get("yaw") or r.get("cost_of_transport") is None
                or any(k in p for k in MISMATCH_KEYS)):
            continue
        points[row_label(r)].append((p["vx"], r["cost_of_transport"], r.get("electrical_cost_of_transport")))
    if not points:
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(WIDE, 4.6))
    for label, pts in points.items():
        by_speed: dict[float, list[tuple[float, float | None]]] = defaultdict(list)
        for v, mech, elec in pts:
            by_speed[v].append((mech, elec))
        speeds = sorted(by_speed)
        mech = np.array([np.mean([m for m, _ in by_speed[v]]) for v in speeds])
        ci = [bootstrap_interval([m for m, _ in by_speed[v]]) or (m, m) for v, m in zip(speeds, mech, strict=True)]
        err = np.array([[m - lo for (lo, _), m in zip(ci, mech, strict=True)],
                        [hi - m for (_, hi), m in zip(ci, mech, strict=True)]])
        ax.errorbar(speeds, mech, yerr=np.maximum(err, 0), marker="o", color=colors[label], label=label, capsize=2,
                    linestyle=row_style(label)[0])
        elec = [np.mean([e for _, e in by_speed[v] if e is not None] or [np.nan]) for v in speeds]
        ax.plot(speeds, elec, linestyle="none", marker="x", color=colors[label])
    ax.set_xlabel("commanded forward speed (m/s)")
    ax.set_ylabel("cost of transport")
    ax.set_yscale("log")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(f"{robot}: cost of transport of successful episodes (lines: mechanical, with 95 % intervals; "
                 "crosses: electrical)", fontsize=10)
    _legend(fig, ax, len(points))
    return fig


def timing_cdfs(records: list[dict[str, Any]], robot: str, colors: dict[str, str], field: str = "act_ms"):
    """CDF of act() (or solve) time per row: each episode's quantiles pooled."""
    pooled: dict[str, list[float]] = defaultdict(list)
    for r in records:
        q = r.get(f"{field}_quantiles")
        if r["robot"] == robot and q:
            pooled[row_label(r)].extend(q)
    if not pooled:
        return None
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(WIDE, 4.2))
    for label, values in pooled.items():
        v = np.sort(np.asarray(values))
        ax.plot(np.maximum(v, 1e-3), np.linspace(0, 1, v.size), label=label, color=colors[label],
                linestyle=row_style(label)[0])
    ax.set_xscale("log")
    ax.set_xlabel(f"{field.replace('_ms', '()')} time per call (ms)")
    ax.set_ylabel("fraction of calls")
    ax.set_title(f"{robot}: {field.replace('_ms', '')} time distribution (all episodes)", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    _legend(fig, ax, len(pooled))
    return fig


def mismatch_curves(rows: list[dict[str, Any]], robot: str, colors: dict[str, str]):
    """Success rate against severity, one panel per mismatch kind, one line per row, each cell with
    its Wilson 95 % interval."""
    rows = _latest_family(rows, "mismatch", robot)
    if not rows:
        return None
    plt = _pyplot()
    kinds = list(dict.fromkeys(r["axis"] for r in rows))
    cols = min(3, len(kinds))
    lines = math.ceil(len(kinds) / cols)
    fig, axes = plt.subplots(lines, cols, figsize=(WIDE, 3.6 * lines), squeeze=False)
    for ax, kind in zip(axes.flat, kinds, strict=False):
        for label, rs in _by_label([r for r in rows if r["axis"] == kind]).items():
            levels = sorted(rs[0]["levels"], key=lambda lv: lv["level"])
            x = [lv["value"] for lv in levels]
            rate = np.array([100 * lv["rate"] for lv in levels])
            lo = np.array([100 * lv["wilson"][0] for lv in levels])
            hi = np.array([100 * lv["wilson"][1] for lv in levels])
            ax.errorbar(x, rate, yerr=[rate - lo, hi - rate], marker="o", color=colors[label], label=label,
                        capsize=2, lw=1.2, alpha=0.9, linestyle=row_style(label)[0])
        ax.set_title(kind, fontsize=9)
        ax.set_ylim(-5, 105)
        ax.axhline(80, color="#999", lw=0.8, ls=":")
        ax.set_xlabel(next(r["unit"] for r in rows if r["axis"] == kind), fontsize=8)
        ax.set_ylabel("success %")
    for ax in list(axes.flat)[len(kinds):]:
        ax.axis("off")
    seen = {n: h for ax in axes.flat for h, n in zip(*ax.get_legend_handles_labels(), strict=True)}
    fig.legend(list(seen.values()), list(seen), loc="lower center", ncol=min(4, len(seen)), fontsize=8,
               frameon=False, bbox_to_anchor=(0.5, -0.02))
    fig.suptitle(f"{robot}: model mismatch (success % with 95 % intervals; dotted: the 80 % criterion)", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.97))
    return fig


def figure_colors(fig) -> dict[str, str]:
    """{label: colour} of every labelled line, bar and error bar in a figure (for the test that a row
    has one colour across the report)."""
    from matplotlib.colors import to_hex

    out: dict[str, str] = {}
    for ax in fig.axes:
        for artist in [*ax.lines, *ax.patches, *ax.containers]:
            label = artist.get_label() if hasattr(artist, "get_label") else None
            if not label or label.startswith("_"):
                continue
            if hasattr(artist, "get_color"):
                color = artist.get_color()
            elif hasattr(artist, "get_facecolor"):
                color = artist.get_facecolor()
            else:  # an ErrorbarContainer or BarContainer: its first line or patch
                child = artist.lines[0] if hasattr(artist, "lines") else artist.patches[0]
                color = child.get_color() if hasattr(child, "get_color") else child.get_facecolor()
            out[label] = to_hex(color)
    return out
