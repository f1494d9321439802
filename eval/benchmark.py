"""The benchmark run: plain scenarios and scenario families, for every (robot, controller, terrain
offer), in rounds of sweeps that all append to one results.jsonl.

A family's searches (eval/families.py) decide their next level from the records alone, so a run
that is interrupted and started again with the same arguments replays the finished rounds from
the file and goes on from where it stopped. `families.json` beside results.jsonl records what the
searches were, so the report can recompute their numbers.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from locobench.envs.robots import load_robot
from locobench.eval.families import LevelSearch, SearchState, expand_family, is_family, level_passes, search_state
from locobench.eval.stats import wilson_interval
from locobench.eval.sweep import Job, fingerprinted, latest_records, load_results, record_key, run_sweep

FAMILIES_FILE = "families.json"


@dataclass(frozen=True)
class Row:
    """One row of the comparison: a controller on a robot, with what it was offered of the terrain."""

    robot: str
    controller: str
    terrain_info: str = "map"
    timing: str = "sync"
    quick: bool = False
    fingerprint: str = ""

    def job(self, scenario: str, seed: int) -> Job:
        return Job(self.robot, self.controller, scenario, seed, self.quick, self.fingerprint, self.terrain_info,
                   self.timing)


@dataclass(frozen=True)
class Planned:
    """A family search for one row, over the given seeds."""

    row: Row
    search: LevelSearch
    seeds: tuple[int, ...]


Part = tuple[Row, list[str]]  # a row and the scenarios (plain and families) it runs


def plan(parts: list[Part], seeds: list[int]) -> tuple[list[Job], list[Planned]]:
    """(the plain scenarios' jobs, the family searches) of a benchmark; bad family strings are named
    before anything runs."""
    jobs: list[Job] = []
    searches: dict[str, list[LevelSearch]] = {}
    planned = []
    for row, scenarios in parts:
        r = _fingerprinted(row)
        jobs += [r.job(s, seed) for s in scenarios if not is_family(s) for seed in seeds]
        spec = load_robot(r.robot)
        for f in (s for s in scenarios if is_family(s)):
            key = f"{r.robot}|{f}"
            if key not in searches:
                searches[key] = expand_family(f, spec, quick=r.quick)
            planned += [Planned(r, s, tuple(seeds)) for s in searches[key]]
    return jobs, planned


def _fingerprinted(row: Row) -> Row:
    job = fingerprinted([row.job("", 0)])[0]
    return Row(row.robot, row.controller, row.terrain_info, row.timing, row.quick, job.fingerprint)


def outcome_lookup(records: list[dict[str, Any]]) -> Callable[[Planned, str], list[bool] | None]:
    """outcome(planned, scenario): the seeds' successes at that level, or None unless every seed has
    a record that was not lost. A lost episode (its worker died: `lost` in the record) says nothing
    about the controller: it is run again and the search waits for it. A controller that raised has
    failed the episode, as it would have on the robot."""
    by_key = {record_key(r): r for r in records}

    def outcome(p: Planned, scenario: str) -> list[bool] | None:
        found = [by_key.get(p.row.job(scenario, seed).key) for seed in p.seeds]
        if any(r is None or r.get("lost") for r in found):
            return None
        return [bool(r["success"]) for r in found]

    return outcome


def run_benchmark(parts: list[Part], seeds: list[int], out_dir: Path, workers: int = 1, backend: str = "local",
                  progress: bool = True) -> tuple[list[dict[str, Any]], list[Planned]]:
    """Run the plain jobs, then the family searches round by round until every search is over; return
    (this benchmark's records, the searches)."""
    jobs, planned = plan(parts, seeds)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_families(out_dir, planned)
    records = run_sweep(jobs, out_dir, workers=workers, backend=backend, progress=progress) if jobs else \
        latest_records(load_results(out_dir / "results.jsonl"))
    tried = {j.key for j in jobs}  # run in this call: an episode that errored again waits for the next call
    while True:
        outcome = outcome_lookup(records)
        todo = []
        for p in planned:
            state = search_state(p.search, lambda s, p=p, o=outcome: o(p, s))
            todo += [j for level in state.wanted for seed in p.seeds
                     if (j := p.row.job(p.search.scenarios[level], seed)).key not in tried]
        if not todo:
            break
        tried |= {j.key for j in todo}
        records = run_sweep(list(dict.fromkeys(todo)), out_dir, workers=workers, backend=backend, progress=progress)
    wanted = {j.key for j in jobs} | {p.row.job(s, seed).key for p in planned for s in p.search.scenarios
                                      for seed in p.seeds}
    return [r for r in records if record_key(r) in wanted], planned


def write_families(out_dir: Path, planned: list[Planned]) -> None:
    """families.json: every search of this run (merged with those of earlier runs into the same dir)."""
    path = out_dir / FAMILIES_FILE
    entries = {json.dumps(e, sort_keys=True): e for e in read_families_raw(path)}
    for p in planned:  # this run's searches last, so that they are the latest (read_families)
        e = {"row": asdict(p.row), "search": asdict(p.search), "seeds": list(p.seeds)}
        entries.pop(json.dumps(e, sort_keys=True), None)
        entries[json.dumps(e, sort_keys=True)] = e
    path.write_text(json.dumps(list(entries.values()), indent=1) + "\n")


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


def read_families(out_dir: Path) -> list[Planned]:
    """The searches of families.json; where runs into the directory searched the same family string
    for the same row with other seeds, the latest one."""
    planned: dict[tuple, Planned] = {}
    for e in read_families_raw(out_dir / FAMILIES_FILE):
        try:
            s = e["search"]
            search = LevelSearch(s["family"], s["axis"], s["unit"], tuple(s["values"]), tuple(s["scenarios"]),
                                 s["search"])
            p = Planned(Row(**e["row"]), search, tuple(int(x) for x in e["seeds"]))
        except (KeyError, TypeError) as exc:
            raise ValueError(f"{out_dir / FAMILIES_FILE}: an entry is not a search ({exc})") from exc
        key = (p.row, search.family, search.axis)
        planned.pop(key, None)  # re-inserted last: the latest run's order
        planned[key] = p
    return list(planned.values())


def family_results(planned: list[Planned], records: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per search: the number it found, the level above it that failed, and each level run
    (successes of n, with its Wilson interval)."""
    outcome = outcome_lookup(records)
    by_key = {record_key(r): r for r in records}
    rows = []
    for p in planned:
        state: SearchState = search_state(p.search, lambda s, p=p: outcome(p, s))
        levels = []
        for i, scen in enumerate(p.search.scenarios):
            found = [by_key.get(p.row.job(scen, seed).key) for seed in p.seeds]
            found = [r for r in found if r is not None and not r.get("lost")]  # what the search counts
            if not found:
                continue
            wins = sum(bool(r["success"]) for r in found)
            levels.append({"level": i, "value": p.search.values[i], "scenario": scen, "successes": wins,
                           "n": len(found), "rate": wins / len(found),
                           "passed": level_passes([bool(r["success"]) for r in found]),
                           "errors": sum(1 for r in found if r.get("error")),  # controllers that raised
                           "wilson": wilson_interval(wins, len(found)),
                           "vel_rmse": [r.get("vel_rmse") for r in found],
                           "vel_rmse_cycle": [r.get("vel_rmse_cycle") for r in found]})
        best = state.best()
        failed_above = min((i for i in state.failed if best is None or i > best), default=None)
        rows.append({
            **asdict(p.row), "family": p.search.family, "kind": p.search.family.partition(":")[0],
            "axis": p.search.axis, "unit": p.search.unit, "search": p.search.search, "seeds": len(p.seeds),
            "value": p.search.values[best] if best is not None else None,
            "best_level": best,  # index into the levels (None: not even the first passed)
            "failed_at": p.search.values[failed_above] if failed_above is not None else None,
            "complete": state.next_level is None, "levels": levels,
        })
    return rows
