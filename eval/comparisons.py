"""Paired comparisons of two rows' thresholds in one family cell, corrected for multiplicity over
a list registered before the results were seen.

The effect is the difference of the two fitted thresholds (eval/thresholds.py), in the ladder's
units: A minus B on one axis, or the mean over a family's axes (`axis: "mean"`, e.g. the push
envelope over all directions). Seed k is the same trial for both rows (the same push phase,
command start, joint noise and friction), so the comparison is paired by seed:
- p: a sign-flip permutation test. Under "A and B do equally well", swapping all of seed k's
  records between A and B changes nothing; p is the fraction of the 2^S swaps (all of them when
  S, the number of seeds, is at most 12, else 4,095 drawn at random and the identity) whose
  |effect| is at least the observed one. With 5 seeds the smallest p possible is 2/32 = 0.0625:
  five seeds cannot rank two controllers, whatever they show.
- the 95 % interval: a paired bootstrap over seeds (2,000 resamples, percentile).
Over the registered list, Holm's step-down procedure keeps the family-wise error at `alpha`; a
comparison "passes" when its Holm-adjusted p is below alpha, and only those rank (RESULTS.md
states the rest as ties).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np
from locobench.eval.benchmark import Planned, _by_key, level_records
from locobench.eval.thresholds import estimates, index_to_value

ALPHA = 0.05
EXACT_UP_TO = 12  # seeds: enumerate every sign flip up to 2^12
PERMUTATIONS = 4095
BOOTSTRAPS = 2000
ROW_LABEL = re.compile(r"^\s*(?P<controller>[^\s(\[]+)\s*(?:\((?P<terrain>map|blind)\))?"
                       r"\s*(?:\[(?P<timing>sync|realtime)\])?\s*$")


def registered_file() -> Path:
    """The pre-registered headline comparisons shipped with the package."""
    return Path(str(files("locobench.eval") / "comparisons.json"))


@dataclass(frozen=True)
class Comparison:
    """Row A against row B in one family cell. Rows are written as the report names them:
    `controller`, `controller (map|blind)`, `controller (map) [realtime]`."""

    robot: str
    family: str
    axis: str  # an axis of the family, or "mean" (over all of its axes)
    a: str
    b: str
    claim: str = ""

    def describe(self) -> str:
        return f"{self.robot} {self.family} {self.axis}: {self.a} vs {self.b}"


def parse_row(label: str) -> tuple[str, str | None, str]:
    """'nmpc (blind) [realtime]' -> ('nmpc', 'blind', 'realtime'); terrain None where not given."""
    m = ROW_LABEL.match(label)
    if not m:
        raise ValueError(f"cannot read row {label!r}: write `controller`, `controller (map|blind)`, optionally "
                         f"followed by `[sync|realtime]`")
    return m["controller"], m["terrain"], m["timing"] or "sync"


def load_comparisons(path: Path | None = None) -> tuple[list[Comparison], float]:
    """(the comparisons of a list file, its alpha); errors name the bad entry."""
    path = path or registered_file()
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise ValueError(f"cannot read the comparison list {path}: {exc}") from exc
    out = []
    for k, entry in enumerate(data.get("comparisons", [])):
        try:
            c = Comparison(**entry)
        except TypeError as exc:
            raise ValueError(f"{path}: comparison {k} is not robot/family/axis/a/b[/claim]: {exc}") from exc
        parse_row(c.a), parse_row(c.b)
        out.append(c)
    return out, float(data.get("alpha", ALPHA))


def _match(planned: list[Planned], robot: str, family: str, label: str) -> list[Planned]:
    controller, terrain, timing = parse_row(label)
    rows = [p for p in planned if p.row.robot == robot and p.search.family == family
            and p.row.controller == controller and p.row.timing == timing]
    offers = {p.row.terrain_info for p in rows}
    want = terrain or ("map" if "map" in offers else "blind")
    return [p for p in rows if p.row.terrain_info == want]


def _axes(c: Comparison, a: list[Planned], b: list[Planned]) -> list[str]:
    axes_a, axes_b = [p.search.axis for p in a], {p.search.axis for p in b}
    if c.axis == "mean":
        return [x for x in axes_a if x in axes_b]
    return [c.axis] if c.axis in axes_a and c.axis in axes_b else []


def pairs_of(comparisons: list[Comparison], planned: list[Planned]) -> frozenset:
    """(cell, row label, row label) of every compared pair of searches, both ways (what refinement
    adds paired seeds for)."""
    out = set()
    for c in comparisons:
        a, b = _match(planned, c.robot, c.family, c.a), _match(planned, c.robot, c.family, c.b)
        for axis in _axes(c, a, b):
            pa = next(p for p in a if p.search.axis == axis)
            pb = next(p for p in b if p.search.axis == axis)
            out |= {(pa.cell, pa.row.label, pb.row.label), (pb.cell, pb.row.label, pa.row.label)}
    return frozenset(out)


def _matrices(p: Planned, seeds: list[int], by_key: dict) -> tuple[np.ndarray, np.ndarray]:
    """(successes, episodes) per seed and level of one search: (S, levels) each."""
    index = {s: i for i, s in enumerate(seeds)}
    k = np.zeros((len(seeds), len(p.search.scenarios)))
    n = np.zeros_like(k)
    for level in range(len(p.search.scenarios)):
        for r in level_records(p, level, by_key):
            i = index[int(r["seed"])]
            n[i, level] += 1
            k[i, level] += bool(r["success"])
    return k, n


def _values(index: np.ndarray, values: tuple[float, ...]) -> np.ndarray:
    return np.array([np.nan if np.isnan(x) else index_to_value(float(x), values) for x in index])


def compare(c: Comparison, planned: list[Planned], records: list[dict[str, Any]], seed: int = 0) -> dict[str, Any]:
    """Effect (A - B), its 95 % interval, and the permutation p of one comparison."""
    a, b = _match(planned, c.robot, c.family, c.a), _match(planned, c.robot, c.family, c.b)
    axes = _axes(c, a, b)
    base = {"comparison": c.describe(), "robot": c.robot, "family": c.family, "axis": c.axis, "a": c.a, "b": c.b,
            "claim": c.claim}
    if not axes:
        return {**base, "effect": None, "low": None, "high": None, "p": None, "seeds": 0,
                "note": "no results for both rows in this cell"}
    by_key = _by_key(records)
    cells = [(next(p for p in a if p.search.axis == x), next(p for p in b if p.search.axis == x)) for x in axes]
    seeds = sorted({int(r["seed"]) for pa, pb in cells for p in (pa, pb) for lv in range(len(p.search.scenarios))
                    for r in level_records(p, lv, by_key)})
    mats = [(_matrices(pa, seeds, by_key), _matrices(pb, seeds, by_key), pa.search.values) for pa, pb in cells]
    rng = np.random.default_rng(seed)
    n_seeds = len(seeds)
    if n_seeds <= EXACT_UP_TO:
        flips = ((np.arange(2 ** n_seeds)[:, None] >> np.arange(n_seeds)) & 1).astype(np.float64)
    else:
        flips = np.vstack([np.zeros(n_seeds), rng.integers(0, 2, size=(PERMUTATIONS, n_seeds))]).astype(np.float64)
    weights = rng.multinomial(n_seeds, np.full(n_seeds, 1.0 / n_seeds), size=BOOTSTRAPS).astype(np.float64)

    def effect(wa: np.ndarray, wb: np.ndarray, mix: np.ndarray | None) -> np.ndarray:
        """Mean over axes of thresholds(A) - thresholds(B); rows of wa/wb weight each seed; with `mix`,
        seed i's records are swapped between A and B where mix[r, i] = 1."""
        total = []
        for (ka, na), (kb, nb), values in mats:
            if mix is None:
                ea, eb = estimates(wa @ ka, wa @ na), estimates(wb @ kb, wb @ nb)
            else:
                keep = 1.0 - mix
                ea = estimates(keep @ ka + mix @ kb, keep @ na + mix @ nb)
                eb = estimates(keep @ kb + mix @ ka, keep @ nb + mix @ na)
            total.append(_values(ea, values) - _values(eb, values))
        return np.nanmean(np.vstack(total), axis=0)

    ones = np.ones((1, n_seeds))
    observed = float(effect(ones, ones, None)[0])
    permuted = effect(ones, ones, flips)
    p = float(np.mean(np.abs(permuted) >= abs(observed) - 1e-9))
    boot = effect(weights, weights, None)
    low, high = (float(x) for x in np.nanpercentile(boot, [2.5, 97.5]))
    direction = 1.0 if cells[0][0].search.values[-1] >= cells[0][0].search.values[0] else -1.0
    return {**base, "effect": observed, "low": low, "high": high, "p": p, "seeds": n_seeds,
            "unit": cells[0][0].search.unit, "axes": axes, "better": direction * observed}


def holm(results: list[dict[str, Any]], alpha: float) -> list[dict[str, Any]]:
    """Each result with its Holm-adjusted p and whether it passes at alpha (over the whole list)."""
    tested = sorted((r for r in results if r.get("p") is not None), key=lambda r: r["p"])
    m, running = len(tested), 0.0
    adjusted = {}
    for i, r in enumerate(tested):
        running = max(running, min(1.0, (m - i) * r["p"]))
        adjusted[id(r)] = running
    out = []
    for r in results:
        adj = adjusted.get(id(r))
        passes = adj is not None and adj < alpha
        verdict = "–" if adj is None else ("tie" if not passes else (f"{r['a']} higher" if r["better"] > 0
                                                                      else f"{r['b']} higher"))
        out.append({**r, "p_holm": adj, "passes": passes, "verdict": verdict, "alpha": alpha})
    return out


def compare_all(comparisons: list[Comparison], alpha: float, planned: list[Planned],
                records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return holm([compare(c, planned, records) for c in comparisons], alpha)


def markdown(results: list[dict[str, Any]]) -> str:
    """The comparison table: effect [95 % interval], p, Holm-adjusted p, verdict."""
    alpha = results[0]["alpha"] if results else ALPHA
    def num(x: float | None, digits: int = 2) -> str:
        return "–" if x is None else f"{x:.{digits}f}"

    lines = [f"Paired comparisons (sign-flip permutation over seeds; Holm over {len(results)} at alpha {alpha:g}). "
             "Effect: A's threshold minus B's, with a paired bootstrap 95 % interval.\n",
             "| comparison | effect [95 %] | seeds | p | p (Holm) | verdict |", "|---|---|---|---|---|---|"]
    for r in results:
        unit = f" {r.get('unit', '')}" if r.get("effect") is not None else ""
        effect = f"{num(r['effect'])}{unit} [{num(r['low'])}, {num(r['high'])}]" if r["effect"] is not None \
            else r.get("note", "–")
        lines.append(f"| {r['comparison']} | {effect} | {r['seeds']} | {num(r['p'], 4)} | {num(r.get('p_holm'), 4)} "
                     f"| {r.get('verdict', '–')} |")
    return "\n".join(lines) + "\n"
