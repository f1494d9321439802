"""`locobench diff OLD NEW`: what moved between two runs of a benchmark, row by row.

A change to the physics, a controller or the protocol is judged by the thresholds and success rates
it moves. This reads the two directories' `families.csv` (thresholds with their intervals) and
`summary.csv` (plain scenarios' success with its Wilson interval) as `locobench report` wrote them,
joins them on (robot, controller, terrain, timing, family or scenario, axis), and says of each
whether it moved: "up" or "down" where the two intervals do not overlap, "within" where they do
(or where a cell has no interval), "same" where the value did not change, and "new" or "gone" for
cells with a value in one run only. It compares
intervals, not paired seeds: `locobench compare` is the test for a ranking.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

ROW_KEYS = ("robot", "controller", "terrain_info", "timing")


@dataclass(frozen=True)
class Cell:
    """One threshold or success rate: its point value and interval, and whether it is a bound."""

    value: float
    low: float
    high: float
    unit: str = ""
    bound: str = ""  # "floor" the first level failed, "ceiling" every level passed, "both", "" a threshold inside
    up: bool = True  # the ladder's levels grow harder upwards (friction and motor strength run down)
    complete: bool = True

    def text(self) -> str:
        """As the report writes a cell: a bound states the interval's known end, not the fitted value."""
        unit = f" {self.unit}" if self.unit and self.unit != "rate" else ""
        if not math.isfinite(self.value):
            text = "–"
        elif self.bound == "both":
            text = "? (no level decides)"
        elif self.bound == "ceiling":
            text = f"{'>' if self.up else '<'} {self.low if self.up else self.high:.3g}{unit}"
        elif self.bound == "floor":
            text = f"{'<' if self.up else '>'} {self.high if self.up else self.low:.3g}{unit}"
        else:
            finite = math.isfinite(self.low) and math.isfinite(self.high)
            text = f"{self.value:.3g}" + (f" [{self.low:.3g}–{self.high:.3g}]" if finite else "") + unit
        return text + ("" if self.complete else " …")


def _float(text: str | None) -> float:
    try:
        return float(text) if text not in (None, "") else math.nan
    except ValueError:
        return math.nan


def _read(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


def run_cells(directory: str | Path) -> dict[tuple[str, ...], Cell]:
    """Every threshold and plain-scenario success rate of one run, keyed by what it measures."""
    directory = Path(directory)
    summary = directory / "summary.csv"
    if not summary.is_file():
        raise FileNotFoundError(f"no summary.csv in {directory}: run `locobench report {directory}` first")
    cells: dict[tuple[str, ...], Cell] = {}
    families = directory / "families.csv"
    for row in _read(families) if families.is_file() else []:
        floor, ceiling = row.get("floor") == "True", row.get("ceiling") == "True"
        bound = "both" if floor and ceiling else "floor" if floor else "ceiling" if ceiling else ""
        key = (*(row[k] for k in ROW_KEYS), row["family"], row["axis"])
        cells[key] = Cell(_float(row["value"]), _float(row["low"]), _float(row["high"]), row.get("unit", ""), bound,
                          _runs_up(row.get("levels", "")), row.get("complete", "True") == "True")
    for row in _read(summary):
        key = (*(row[k] for k in ROW_KEYS), row["scenario"], "success")
        cells[key] = Cell(_float(row["success_rate"]), _float(row["success_low"]), _float(row["success_high"]),
                          "rate")
    return cells


def _runs_up(levels: str) -> bool:
    """Whether a ladder's levels (families.csv's 'value:successes/n ...', easiest first) grow upwards."""
    values = [_float(item.split(":")[0]) for item in levels.split()]
    return len(values) < 2 or values[-1] >= values[0]


def verdict(old: Cell | None, new: Cell | None) -> str:
    """How a cell moved from one run to the other (see the module docstring); a cell with no value
    (no level run) counts as absent."""
    old = old if old is not None and math.isfinite(old.value) else None
    new = new if new is not None and math.isfinite(new.value) else None
    if old is None and new is None:
        return "same"
    if old is None:
        return "new"
    if new is None:
        return "gone"
    if old.value == new.value and old.bound == new.bound:
        return "same"
    if not all(math.isfinite(v) for v in (old.low, old.high, new.low, new.high)):
        return "within"  # no interval to tell a move by
    if new.low > old.high:
        return "up"
    if new.high < old.low:
        return "down"
    return "within"


def diff_rows(old_dir: str | Path, new_dir: str | Path, robot: str | None = None,
              changed_only: bool = False) -> list[tuple[tuple[str, ...], Cell | None, Cell | None, str]]:
    """(key, old cell, new cell, verdict) for every cell of either run, in a stable order."""
    old, new = run_cells(old_dir), run_cells(new_dir)
    rows = []
    for key in sorted(set(old) | set(new)):
        if robot is not None and key[0] != robot:
            continue
        v = verdict(old.get(key), new.get(key))
        if changed_only and v in ("same", "within"):
            continue
        rows.append((key, old.get(key), new.get(key), v))
    return rows


def markdown(rows: list[tuple[tuple[str, ...], Cell | None, Cell | None, str]], old_name: str,
             new_name: str) -> str:
    lines = [f"| robot | row | measure | {old_name} | {new_name} | moved |", "|---|---|---|---|---|---|"]
    for key, old, new, v in rows:
        robot, controller, info, timing, what, axis = key
        row = f"{controller} ({info})" + (f" [{timing}]" if timing != "sync" else "")
        measure = f"`{what}` {axis}" if axis != "success" else f"`{what}` success"
        lines.append(f"| {robot} | {row} | {measure} | {old.text() if old else '–'} | {new.text() if new else '–'} "
                     f"| {v} |")
    counts = {v: sum(1 for *_, w in rows if w == v) for v in ("up", "down", "within", "same", "new", "gone")}
    lines.append("")
    lines.append(", ".join(f"{n} {v}" for v, n in counts.items() if n) or "no cells to compare")
    return "\n".join(lines) + "\n"
