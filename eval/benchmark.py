"""The benchmark run: plain scenarios and scenario families, for every (robot, controller, terrain
offer, timing), in rounds of sweeps that all append to one results.jsonl.

A family's searches (eval/families.py) decide their next level from the records alone, so a run
that is interrupted and started again with the same arguments replays the finished rounds from
the file and goes on from where it stopped. `families.json` beside results.jsonl records what the
searches were, so the report can recompute their numbers.

Once every search is over, a family's number is the fitted threshold of eval/thresholds.py, and
seeds are added sequentially where it is uncertain: each level whose index lies inside a row's
95 % interval gets that row's next batch of seeds (seed numbers shared by every row, so seed k is
the same trial for every controller), and the same batch for the controller it is compared with
on the pre-registered list (eval/comparisons.py), up to `max_seeds` per level and `budget`
episodes in all. Those decisions too are a function of the records.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from locobench.envs.robots import load_robot
from locobench.eval.code_identity import CodeIdentity
from locobench.eval.episode import EpisodeSpec, record_key
from locobench.eval.families import LevelSearch, SearchState, expand_family, is_family, level_passes, search_state
from locobench.eval.output_lock import output_lock
from locobench.eval.stats import wilson_interval
from locobench.eval.sweep import identified, latest_records, load_results, run_sweep
from locobench.eval.thresholds import LevelCount, Threshold, fit_threshold, index_to_value

FAMILIES_FILE = "families.json"


@dataclass(frozen=True)
class Row:
    """One row of the comparison: a controller on a robot, with what it was offered of the terrain,
    its timing, and the code it runs."""

    robot: str
    controller: str
    terrain_info: str = "map"
    timing: str = "sync"
    quick: bool = False
    code: CodeIdentity = CodeIdentity()

    def spec(self, scenario: str, seed: int) -> EpisodeSpec:
        return EpisodeSpec(self.robot, self.controller, scenario, seed, self.quick, self.terrain_info, self.timing,
                           self.code)

    @property
    def label(self) -> tuple[str, str, str, str]:
        """What the row is, whatever code it ran: (robot, controller, terrain offered, timing)."""
        return (self.robot, self.controller, self.terrain_info, self.timing)


@dataclass(frozen=True)
class Planned:
    """A family search for one row: every level it runs gets the base `seeds`; refinement may add
    batches of as many more, up to `max_seeds` per level."""

    row: Row
    search: LevelSearch
    seeds: tuple[int, ...]
    max_seeds: int = 0  # 0: no refinement (the base seeds only)

    @property
    def cell(self) -> tuple[str, str, str]:
        """The family cell the row's number is for: (robot, family string, axis)."""
        return (self.row.robot, self.search.family, self.search.axis)

    def batches(self) -> list[tuple[int, ...]]:
        """The base seeds, then each batch refinement may add, in order."""
        size, first = len(self.seeds), max(self.seeds) + 1
        out = [self.seeds]
        total = max(self.max_seeds, size)
        while sum(map(len, out)) < total:
            start = first + (len(out) - 1) * size
            out.append(tuple(range(start, start + min(size, total - sum(map(len, out))))))
        return out

    def all_seeds(self) -> tuple[int, ...]:
        return tuple(s for b in self.batches() for s in b)


@dataclass(frozen=True)
class Refinement:
    """How far the sequential seeds go: per level, in all, and which rows are compared (pairs of
    (controller, terrain offered, timing) per cell, from the pre-registered list)."""

    max_seeds: int = 0
    budget: int | None = None  # episodes in all, the plain scenarios' and the families' base included
    pairs: frozenset[tuple[tuple[str, str, str], tuple[str, str, str, str], tuple[str, str, str, str]]] = \
        field(default_factory=frozenset)


Part = tuple[Row, list[str]]  # a row and the scenarios (plain and families) it runs


def plan(parts: list[Part], seeds: list[int], max_seeds: int = 0) -> tuple[list[EpisodeSpec], list[Planned]]:
    """(the plain scenarios' episodes, the family searches) of a benchmark; bad family strings are
    named before anything runs."""
    jobs: list[EpisodeSpec] = []
    searches: dict[str, list[LevelSearch]] = {}
    planned = []
    for row, scenarios in parts:
        r = _identified(row)
        jobs += [r.spec(s, seed) for s in scenarios if not is_family(s) for seed in seeds]
        spec = load_robot(r.robot)
        for f in (s for s in scenarios if is_family(s)):
            key = f"{r.robot}|{f}|{r.quick}"
            if key not in searches:
                searches[key] = expand_family(f, spec, quick=r.quick)
            planned += [Planned(r, s, tuple(seeds), max_seeds) for s in searches[key]]
    return jobs, planned


def _identified(row: Row) -> Row:
    if row.code.source:
        return row
    return replace(row, code=identified([row.spec("", 0)])[0].code)


def _by_key(records: list[dict[str, Any]]) -> dict[tuple, dict[str, Any]]:
    return {record_key(r): r for r in records}


def outcome_lookup(records: list[dict[str, Any]]) -> Callable[[Planned, str], list[bool] | None]:
    """outcome(planned, scenario): the base seeds' successes at that level, or None unless every base
    seed has a record that was not lost. A lost episode (its worker died: `lost` in the record) says
    nothing about the controller: it is run again and the search waits for it. A controller that
    raised has failed the episode, as it would have on the robot."""
    by_key = _by_key(records)

    def outcome(p: Planned, scenario: str) -> list[bool] | None:
        found = [by_key.get(p.row.spec(scenario, seed).key) for seed in p.seeds]
        if any(r is None or r.get("lost") for r in found):
            return None
        return [bool(r["success"]) for r in found]

    return outcome


def level_records(p: Planned, level: int, by_key: dict[tuple, dict[str, Any]]) -> list[dict[str, Any]]:
    """Every scored record of one level of a search (base and added seeds; lost ones left out)."""
    scenario = p.search.scenarios[level]
    found = (by_key.get(p.row.spec(scenario, seed).key) for seed in p.all_seeds())
    return [r for r in found if r is not None and not r.get("lost")]


def level_counts(p: Planned, by_key: dict[tuple, dict[str, Any]]) -> list[LevelCount]:
    counts = []
    for i in range(len(p.search.scenarios)):
        rs = level_records(p, i, by_key)
        if rs:
            counts.append(LevelCount(i, sum(bool(r["success"]) for r in rs), len(rs)))
    return counts


def _base_wants(planned: list[Planned], records: list[dict[str, Any]]) -> list[EpisodeSpec]:
    outcome = outcome_lookup(records)
    todo = []
    for p in planned:
        state = search_state(p.search, lambda s, p=p: outcome(p, s))
        todo += [p.row.spec(p.search.scenarios[level], seed) for level in state.wanted for seed in p.seeds]
    return todo


def _next_batch(p: Planned, level: int, by_key: dict[tuple, dict[str, Any]]) -> tuple[int, ...]:
    """The seeds of the first batch not yet complete at this level (empty: every batch ran)."""
    present = {int(r["seed"]) for r in level_records(p, level, by_key)}
    for batch in p.batches()[1:]:
        if not set(batch) <= present:
            return tuple(s for s in batch if s not in present)
    return ()


def refinement_wants(planned: list[Planned], records: list[dict[str, Any]],
                     pairs: frozenset = frozenset()) -> list[tuple[float, list[EpisodeSpec]]]:
    """The next round of added seeds, as whole units (priority, episodes): for each finished search
    whose threshold interval holds a level it ran, that level's next batch; for a level inside it
    that it never ran (added seeds can turn the level a ladder stopped at into a pass), its base
    seeds; each together with the same seeds at that level for the rows it is compared with there
    (where they ran it). Before any of it, rows compared on the registered list run every level and
    seed the other ran, so that each (level, seed) of the pair has both rows' records. Pairs first,
    then wider intervals; a budget takes whole units, so a batch and its pair are never split."""
    by_key = _by_key(records)
    outcome = outcome_lookup(records)
    by_cell: dict[tuple, list[Planned]] = {}
    for p in planned:
        by_cell.setdefault(p.cell, []).append(p)
    units: list[tuple[float, list[EpisodeSpec]]] = []
    taken: set[EpisodeSpec] = set()

    def finished(p: Planned) -> bool:
        return search_state(p.search, lambda s, p=p: outcome(p, s)).next_level is None

    for p in planned:  # first, compared rows run each other's levels, so every cell of the pair is paired
        if not finished(p):
            continue
        for q in by_cell[p.cell]:
            if q is p or (p.cell, p.row.label, q.row.label) not in pairs or not finished(q):
                continue
            for c in level_counts(p, by_key):
                have = {int(r["seed"]) for r in level_records(q, c.index, by_key)}
                seeds = [int(r["seed"]) for r in level_records(p, c.index, by_key) if int(r["seed"]) not in have]
                unit = [s for s in (q.row.spec(p.search.scenarios[c.index], seed) for seed in seeds) if s not in taken]
                taken |= set(unit)
                if unit:
                    units.append((float("inf"), unit))
    for p in planned:
        if p.max_seeds <= len(p.seeds) or not finished(p):
            continue
        counts = level_counts(p, by_key)
        th = fit_threshold(counts, len(p.search.scenarios))
        if th is None:
            continue
        run = {c.index for c in counts}
        for level in range(len(p.search.scenarios)):
            if not th.straddles(level):
                continue
            if level in run:
                batch = _next_batch(p, level, by_key)
            elif level - 1 in run or level + 1 in run:  # next to what ran, never run itself: its base seeds
                batch = p.seeds
            else:
                continue
            if not batch:
                continue
            scenario = p.search.scenarios[level]
            unit = [p.row.spec(scenario, seed) for seed in batch]
            for q in by_cell[p.cell]:  # the rows it is compared with here, where they ran this level too
                if q is not p and (p.cell, p.row.label, q.row.label) in pairs and level_records(q, level, by_key):
                    have = {int(r["seed"]) for r in level_records(q, level, by_key)}
                    unit += [q.row.spec(scenario, seed) for seed in batch if seed not in have]
            unit = [s for s in dict.fromkeys(unit) if s not in taken]
            taken |= set(unit)
            if unit:
                units.append((th.high - th.low, unit))
    return sorted(units, key=lambda u: -u[0])


def run_benchmark(parts: list[Part], seeds: list[int], out_dir: Path, workers: int = 1, backend: str = "local",
                  progress: bool = True, refinement: Refinement | None = None
                  ) -> tuple[list[dict[str, Any]], list[Planned]]:
    """Run the plain episodes, then the family searches round by round until every search is over,
    then the refinement rounds; return (this benchmark's records, the searches)."""
    refine = refinement or Refinement()
    jobs, planned = plan(parts, seeds, refine.max_seeds)
    with output_lock(out_dir):
        write_families(out_dir, planned)
        records = run_sweep(jobs, out_dir, workers=workers, backend=backend, progress=progress) if jobs else \
            latest_records(load_results(out_dir / "results.jsonl"))
        tried = {j.key for j in jobs}  # run in this call: an episode that errored again waits for the next call
        while todo := [j for j in dict.fromkeys(_base_wants(planned, records)) if j.key not in tried]:
            tried |= {j.key for j in todo}
            records = run_sweep(todo, out_dir, workers=workers, backend=backend, progress=progress)
        base = _scored(jobs, planned, records)
        starved = False
        while True:
            units = [[s for s in unit if s.key not in tried] for _, unit in
                     refinement_wants(planned, records, refine.pairs)]
            left = None if refine.budget is None else refine.budget - _scored(jobs, planned, records)
            wanted: list[EpisodeSpec] = []
            for unit in filter(None, units):
                if left is not None and len(wanted) + len(unit) > left:
                    starved = True
                    break  # whole units only: a batch and its pair stay together
                wanted += unit
            if not wanted:
                break
            tried |= {s.key for s in wanted}
            records = run_sweep(wanted, out_dir, workers=workers, backend=backend, progress=progress)
        if refine.max_seeds:
            total = _scored(jobs, planned, records)
            print(f"sequential seeds: {base} episodes before, {total - base} added, {total} in all"
                  + (f"; the budget of {refine.budget} stopped them" if starved else ""), file=sys.stderr)
    keys = _wanted_keys(jobs, planned)
    return [r for r in records if record_key(r) in keys], planned


def _scored(jobs: list[EpisodeSpec], planned: list[Planned], records: list[dict[str, Any]]) -> int:
    """Episodes of this benchmark that count (lost ones say nothing and run again)."""
    keys = _wanted_keys(jobs, planned)
    return sum(1 for r in records if not r.get("lost") and record_key(r) in keys)


def _wanted_keys(jobs: list[EpisodeSpec], planned: list[Planned]) -> set[tuple]:
    return {j.key for j in jobs} | {p.row.spec(s, seed).key for p in planned for s in p.search.scenarios
                                    for seed in p.all_seeds()}


def _entry(p: Planned) -> dict[str, Any]:
    row = asdict(p.row)
    return {"row": row, "search": asdict(p.search), "seeds": list(p.seeds), "max_seeds": p.max_seeds}


def _entry_id(e: dict[str, Any]) -> str:
    """What makes two families.json entries the same search: the row (its code included) and the search."""
    return json.dumps({"row": e["row"], "search": e["search"]}, sort_keys=True)


def write_families(out_dir: Path, planned: list[Planned]) -> None:
    """families.json: every search of this run, merged with those of earlier runs into the same dir
    (the same search run again, with other seeds, replaces its entry; with other code it is another
    entry, so a run interrupted after a code change leaves the older, finished one in place)."""
    path = out_dir / FAMILIES_FILE
    entries = {_entry_id(e): e for e in read_families_raw(path) if isinstance(e, dict) and "row" in e}
    for p in planned:  # this run's searches last, so that they are the latest (read_families)
        e = _entry(p)
        entries.pop(_entry_id(e), None)
        entries[_entry_id(e)] = e
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(list(entries.values()), indent=1) + "\n")
    tmp.replace(path)


def read_families_raw(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path} is not valid JSON ({exc}); delete it to rebuild it from a rerun") from exc
    if not isinstance(data, list):
        raise ValueError(f"{path} should hold a list of searches")
    return data


def read_families(out_dir: Path, records: list[dict[str, Any]] | None = None) -> list[Planned]:
    """The searches of families.json, one per row and search: with `records`, the entry whose code ran
    the most of them (the latest on a tie), else the latest."""
    ran: dict[tuple, int] = {}
    for r in records or []:
        code = CodeIdentity.from_dict(r.get("code")) or CodeIdentity()
        key = (r["robot"], r["controller"], r.get("terrain_offered", "map"), r.get("timing", "sync"), code.source,
               code.model, code.policy)
        ran[key] = ran.get(key, 0) + 1
    planned: dict[tuple, Planned] = {}
    for e in read_families_raw(out_dir / FAMILIES_FILE):
        try:
            s = e["search"]
            search = LevelSearch(s["family"], s["axis"], s["unit"], tuple(s["values"]), tuple(s["scenarios"]),
                                 s["search"])
            row = dict(e["row"])
            code = CodeIdentity.from_dict(row.pop("code", None)) or CodeIdentity()
            row.pop("fingerprint", None)  # families.json of protocol 2
            p = Planned(Row(**row, code=code), search, tuple(int(x) for x in e["seeds"]), int(e.get("max_seeds", 0)))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"{out_dir / FAMILIES_FILE}: an entry is not a search ({exc})") from exc
        key = (p.row.label, p.row.quick, search.family, search.axis)
        if key in planned and records is not None:
            def count(q: Planned) -> int:
                return ran.get((*q.row.label, q.row.code.source, q.row.code.model, q.row.code.policy), 0)
            if count(p) < count(planned[key]):
                continue
        planned.pop(key, None)  # re-inserted last: the latest run's order
        planned[key] = p
    return list(planned.values())


def _mean(values: list[Any]) -> float | None:
    v = [float(x) for x in values if x is not None]
    return sum(v) / len(v) if v else None


AXIS_COMPONENT = {"forward": 0, "lateral": 1, "yaw": 2}  # speed_sweep axes: which achieved component


def family_results(planned: list[Planned], records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per search: the fitted threshold (value, 95 % interval, floor or ceiling) and each
    level run (successes of n, with its Wilson interval and what was achieved there)."""
    outcome = outcome_lookup(records)
    by_key = _by_key(records)
    rows = []
    for p in planned:
        state: SearchState = search_state(p.search, lambda s, p=p: outcome(p, s))
        levels = []
        component = AXIS_COMPONENT.get(p.search.axis) if p.search.family.startswith("speed_sweep") else None
        for i, scen in enumerate(p.search.scenarios):
            found = level_records(p, i, by_key)
            if not found:
                continue
            wins = sum(bool(r["success"]) for r in found)
            achieved = None
            if component is not None:
                achieved = _mean([r["achieved"][component] if r.get("achieved") else None for r in found])
            levels.append({"level": i, "value": p.search.values[i], "scenario": scen, "successes": wins,
                           "n": len(found), "rate": wins / len(found), "seeds": sorted(int(r["seed"]) for r in found),
                           "passed": level_passes([bool(r["success"]) for r in found]),
                           "errors": sum(1 for r in found if r.get("error")),  # controllers that raised
                           "wilson": wilson_interval(wins, len(found)), "achieved": achieved,
                           "vel_rmse_cycle": _mean([r.get("vel_rmse_cycle") for r in found])})
        th = fit_threshold([LevelCount(lv["level"], lv["successes"], lv["n"]) for lv in levels],
                           len(p.search.scenarios))
        rows.append({**_row_fields(p.row), "family": p.search.family, "kind": p.search.family.partition(":")[0],
                     "axis": p.search.axis, "unit": p.search.unit, "search": p.search.search, "seeds": len(p.seeds),
                     "max_seeds": max(p.max_seeds, len(p.seeds)), "complete": state.next_level is None,
                     "levels": levels, "top": p.search.values[-1], "bottom": p.search.values[0],
                     "n_levels": len(p.search.scenarios),
                     **_threshold_fields(th, p.search.values, levels)})
    return rows


def _row_fields(row: Row) -> dict[str, Any]:
    return {"robot": row.robot, "controller": row.controller, "terrain_info": row.terrain_info,
            "timing": row.timing, "quick": row.quick, "code": row.code.as_dict()}


def _threshold_fields(th: Threshold | None, values: tuple[float, ...], levels: list[dict[str, Any]]
                      ) -> dict[str, Any]:
    """The threshold as values of the ladder (and the achieved value at the hardest level passed)."""
    if th is None:
        return {"value": None, "low": None, "high": None, "floor": False, "ceiling": False, "achieved": None,
                "index": None}
    passed = [lv for lv in levels if lv["passed"] and lv["level"] <= th.estimate + 1e-9]
    low, high = sorted((index_to_value(th.low, values), index_to_value(th.high, values)))  # in the ladder's units
    return {"value": index_to_value(th.estimate, values), "low": low, "high": high, "floor": th.floor,
            "ceiling": th.ceiling, "index": th.estimate, "index_low": th.low, "index_high": th.high,
            "achieved": passed[-1]["achieved"] if passed else None}
