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
from locobench.eval.benchmark import Planned, _by_key, level_counts, level_records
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
    if not isinstance(data, dict) or not isinstance(data.get("comparisons"), list):
        raise ValueError(f"{path} is not a comparison list: expected {{\"alpha\": 0.05, \"comparisons\": [...]}}")
    out = []
    for k, entry in enumerate(data["comparisons"]):
        try:
            c = Comparison(**entry)
            if not all(isinstance(getattr(c, f), str) for f in ("robot", "family", "axis", "a", "b")):
                raise TypeError("robot, family, axis, a and b must be strings")
        except TypeError as exc:
            raise ValueError(f"{path}: comparison {k} is not robot/family/axis/a/b[/claim]: {exc}") from exc
        parse_row(c.a), parse_row(c.b)
        out.append(c)
    return out, float(data.get("alpha", ALPHA))


def _match(planned: list[Planned], robot: str, family: str, label: str) -> list[Planned]:
    controller, terrain, timing = parse_row(label)
    rows = [p for p in planned if p.row.robot == robot and p.search.family == family
            and p.row.controller == controller and p.row.timing == timing]
    if any(not p.row.quick for p in rows):  # a directory with quick and full searches of a row: the full
        rows = [p for p in rows if not p.row.quick]
    offers = {p.row.terrain_info for p in rows}
    want = terrain or ("map" if "map" in offers else "blind")
    return [p for p in rows if p.row.terrain_info == want]


def _direction(values: tuple[float, ...]) -> float:
    """+1 where harder levels are larger numbers, -1 where smaller (friction, motor strength)."""
    return 1.0 if values[-1] >= values[0] else -1.0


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
    """Effect (A - B), its 95 % interval, and the permutation p of one comparison.

    The permutation swaps, seed by seed, only the records both rows have at the same level and seed
    (the paired cells); records only one row has stay with it. The effect is the difference of the
    thresholds the tables print (the fine fit); the test statistic is the same difference on the
    resampling grid, for the observed data and every swap alike."""
    a, b = _match(planned, c.robot, c.family, c.a), _match(planned, c.robot, c.family, c.b)
    base = {"comparison": c.describe(), "robot": c.robot, "family": c.family, "axis": c.axis, "a": c.a, "b": c.b,
            "claim": c.claim, "effect": None, "low": None, "high": None, "p": None, "seeds": 0, "paired_seeds": 0}
    by_key = _by_key(records)
    cells = []
    for x in _axes(c, a, b):
        pa, pb = next(p for p in a if p.search.axis == x), next(p for p in b if p.search.axis == x)
        if level_counts(pa, by_key) and level_counts(pb, by_key):  # an axis one row has no episode on says nothing
            cells.append((pa, pb))
    if not cells:
        return {**base, "note": "no results for both rows in this cell"}
    if len({(pa.search.unit, _direction(pa.search.values)) for pa, _ in cells}) > 1:
        return {**base, "note": "a mean needs axes of one unit and direction"}
    seeds = sorted({int(r["seed"]) for pa, pb in cells for p in (pa, pb) for lv in range(len(p.search.scenarios))
                    for r in level_records(p, lv, by_key)})
    mats = []
    for pa, pb in cells:
        (ka, na), (kb, nb) = _matrices(pa, seeds, by_key), _matrices(pb, seeds, by_key)
        shared = (na > 0) & (nb > 0)  # (seed, level) cells both rows ran: what a swap may exchange
        mats.append((ka, na, kb, nb, shared.astype(np.float64), pa.search.values))
    paired = int(sum(m[4].any(axis=1) for m in mats).astype(bool).sum())
    rng = np.random.default_rng(seed)
    n_seeds = len(seeds)
    if n_seeds <= EXACT_UP_TO:
        flips = ((np.arange(2 ** n_seeds)[:, None] >> np.arange(n_seeds)) & 1).astype(np.float64)
    else:
        flips = np.vstack([np.zeros(n_seeds), rng.integers(0, 2, size=(PERMUTATIONS, n_seeds))]).astype(np.float64)
    weights = rng.multinomial(n_seeds, np.full(n_seeds, 1.0 / n_seeds), size=BOOTSTRAPS).astype(np.float64)

    def statistic(w: np.ndarray, swap: np.ndarray | None) -> np.ndarray:
        """Mean over axes of threshold(A) - threshold(B) on the resampling grid; rows of w weight each
        seed; with `swap`, seed i's paired cells change rows where swap[r, i] = 1."""
        total = []
        for ka, na, kb, nb, shared, values in mats:
            if swap is None:
                ea, eb = estimates(w @ ka, w @ na), estimates(w @ kb, w @ nb)
            else:
                ea = estimates(_swapped(ka, kb, shared, swap), _swapped(na, nb, shared, swap))
                eb = estimates(_swapped(kb, ka, shared, swap), _swapped(nb, na, shared, swap))
            total.append(_values(ea, values) - _values(eb, values))
        return np.nanmean(np.vstack(total), axis=0)

    ones = np.ones((1, n_seeds))
    observed = float(statistic(ones, None)[0])
    if not np.isfinite(observed):
        return {**base, "seeds": n_seeds, "note": "no threshold for one of the rows"}
    permuted = statistic(ones, flips)
    p = float(np.mean(~(np.abs(permuted) < abs(observed) - 1e-9)))  # a swap with no threshold counts as extreme
    boot = statistic(weights, None)
    low, high = (float(x) for x in np.nanpercentile(boot, [2.5, 97.5]))
    fine = [_fine(pa, by_key) - _fine(pb, by_key) for pa, pb in cells]
    censored = [f"{pp.row.controller}: {f['axis']}" for pa, pb in cells for pp in (pa, pb)
                for f in [_censoring(pp, by_key)] if f]
    effect = float(np.mean(fine))
    direction = _direction(cells[0][0].search.values)
    return {**base, "effect": effect, "low": min(low, effect), "high": max(high, effect), "p": p, "seeds": n_seeds,
            "paired_seeds": paired, "unit": cells[0][0].search.unit, "axes": [pa.search.axis for pa, _ in cells],
            "better": direction * effect, "censored": censored}


def _swapped(own: np.ndarray, other: np.ndarray, shared: np.ndarray, swap: np.ndarray) -> np.ndarray:
    """One row's per-level counts under each swap: its unpaired cells, plus per seed its own paired
    cells where not swapped and the other row's where swapped."""
    return (own * (1.0 - shared)).sum(axis=0) + (1.0 - swap) @ (own * shared) + swap @ (other * shared)


def _fine(p: Planned, by_key: dict) -> float:
    from locobench.eval.thresholds import fit_threshold

    th = fit_threshold(level_counts(p, by_key), len(p.search.scenarios))
    return index_to_value(th.estimate, p.search.values)


def _censoring(p: Planned, by_key: dict) -> dict[str, str] | None:
    """Where a row's threshold is only a bound (its interval reaches past the sweep)."""
    from locobench.eval.thresholds import fit_threshold

    th = fit_threshold(level_counts(p, by_key), len(p.search.scenarios))
    if th.ceiling:
        return {"axis": f"{p.search.axis} at or past the sweep's last level"}
    if th.floor:
        return {"axis": f"{p.search.axis} below the sweep's first level"}
    return None


def records_digest(planned: list[Planned], records: list[dict[str, Any]]) -> str:
    """What a comparison table was computed from (so a report does not show one older than its records)."""
    import hashlib

    from locobench.eval.episode import record_key

    rows = sorted(json.dumps([list(record_key(r)), bool(r["success"])]) for r in records)
    searches = sorted(json.dumps([list(p.row.label), p.row.code.source, p.search.family, p.search.axis, p.seeds])
                      for p in planned)
    return hashlib.sha256("\n".join(rows + searches).encode()).hexdigest()[:16]


def holm(results: list[dict[str, Any]], alpha: float) -> list[dict[str, Any]]:
    """Each result with its Holm-adjusted p and whether it passes at alpha. m is the whole list: a
    comparison that could not be tested counts as p = 1, so what did not run lowers nobody's bar."""
    tested = sorted((r for r in results if r.get("p") is not None), key=lambda r: r["p"])
    m, running = len(results), 0.0
    adjusted = {}
    for i, r in enumerate(tested):
        running = max(running, min(1.0, (m - i) * r["p"]))
        adjusted[id(r)] = running
    out = []
    for r in results:
        adj = adjusted.get(id(r))
        passes = adj is not None and adj < alpha
        verdict = "–" if adj is None else ("tie" if not passes else (f"{r['a']} better" if r["better"] > 0
                                                                      else f"{r['b']} better"))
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

    lines = [f"Paired comparisons (sign-flip permutation over the seeds both rows ran at a level; Holm over all "
             f"{len(results)} at alpha {alpha:g}). Effect: A's threshold minus B's, with a paired bootstrap 95 % "
             "interval; 'better' reads the ladder's direction (a lower friction or motor strength is harder); a "
             "threshold at the end of its sweep is a bound (marked).\n",
             "| # | comparison | effect [95 %] | seeds (paired) | p | p (Holm) | verdict |",
             "|---|---|---|---|---|---|---|"]
    for k, r in enumerate(results, start=1):
        unit = f" {r.get('unit', '')}" if r.get("effect") is not None else ""
        effect = f"{num(r['effect'])}{unit} [{num(r['low'])}, {num(r['high'])}]" if r["effect"] is not None \
            else r.get("note", "–")
        if r.get("censored"):
            effect += " (bound: " + "; ".join(r["censored"]) + ")"
        lines.append(f"| C{k} | {r['comparison']} | {effect} | {r['seeds']} ({r.get('paired_seeds', 0)}) "
                     f"| {num(r['p'], 4)} | {num(r.get('p_holm'), 4)} | {r.get('verdict', '–')} |")
    return "\n".join(lines) + "\n"
