"""Families of scenarios that each return one number per controller: envelopes and ladders.

A family string (`push_sweep:res=0.25`, `speed_sweep`, `terrain_ladder:type=stairs_up`,
`mismatch:kind=payload`) expands, per robot, into `LevelSearch`es: an ordered list of scenario
strings, easiest first. The search decides which levels to run with the base seeds: `bisect`
assumes that passing (at least PASS_FRACTION of the seeds succeed) is monotone in the level and
needs about log2(levels) rounds; `ladder` climbs until the first level that does not pass; `grid`
runs every level (the mismatch grid, read cell by cell). The number a family reports is not the
search's last pass but the threshold fitted over every level run (eval/thresholds.py).

Everything here is a pure function of the records: the search's next level is computed from
results.jsonl, so an interrupted family resumes where it stopped and the report recomputes the
same numbers.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from locobench.controllers.registry import parse_spec_string
from locobench.envs.robots import RobotSpec
from locobench.envs.terrain import TERRAIN_KEYS, TERRAIN_LADDERS, TERRAIN_TYPES
from locobench.eval.robot_benchmark import benchmark_of
from locobench.eval.scenarios import MISMATCH_KEYS, terrain_ladder

PASS_FRACTION = 0.8
SEARCHES = ("bisect", "ladder", "grid")
PUSH_DIRECTIONS = 8
# The push sweep's cap (m/s): a velocity change beyond a Go1's ~3.5 m/s top running speed (and twice
# a G1's) leaves the robot faster than any of its gaits can catch; every controller's sweep ends at
# its first failing level below it.
PUSH_SWEEP_MAX = 4.0
MISMATCH_UNITS = {"payload": "of mass", "strength": "of torque", "latency": "s", "noise": "x", "friction": "x mu",
                  "flat_to": "of no-load speed"}
MISMATCH_LEVELS: dict[str, tuple[float, ...]] = {  # the severities of the mismatch family, as modelled first
    "payload": (0.0, 0.1, 0.2, 0.3, 0.4, 0.5),
    "strength": (1.0, 0.9, 0.8, 0.7),
    "latency": (0.0, 0.004, 0.01, 0.016, 0.02),  # whole 2 ms physics steps: what the env applies
    "noise": (0.0, 0.5, 1.0, 2.0),
    "friction": (1.0, 0.7, 0.5, 0.3),
    "flat_to": (0.0, 0.7),  # the published line, and a current-limited drive's shape
}


@dataclass(frozen=True)
class LevelSearch:
    """One number to find: the hardest of `levels` (scenario strings, easiest first) passed."""

    family: str  # the family string it came from
    axis: str  # what varies, e.g. "dir=45", "forward", "stairs_up", "payload"
    unit: str
    values: tuple[float, ...]  # the level values, in the order of `scenarios`
    scenarios: tuple[str, ...]
    search: str = "bisect"

    def __post_init__(self) -> None:
        if self.search not in SEARCHES:
            raise ValueError(f"{self.family}: unknown search {self.search!r}; expected one of: {', '.join(SEARCHES)}")


@dataclass(frozen=True)
class SearchState:
    """What the records say of one LevelSearch: levels known to pass and to fail, the next to run."""

    passed: tuple[int, ...]
    failed: tuple[int, ...]
    next_level: int | None  # None: the search is over
    wanted: tuple[int, ...] = ()  # every level it can use now (a grid: all it lacks); next_level first

    def best(self) -> int | None:
        """Index of the hardest level passed below the easiest level failed (None: none passed)."""
        first_fail = min(self.failed, default=math.inf)
        below = [i for i in self.passed if i < first_fail]
        return max(below) if below else None


def level_passes(successes: list[bool]) -> bool:
    return bool(successes) and float(np.mean(successes)) >= PASS_FRACTION


def search_state(search: LevelSearch, outcome: Callable[[str], list[bool] | None]) -> SearchState:
    """Replay the search on the records: `outcome(scenario)` is the list of that level's seed
    successes, or None where it has not been run (or not for every seed)."""
    passed, failed = [], []
    n = len(search.scenarios)

    def known(i: int) -> bool | None:
        result = outcome(search.scenarios[i])
        if result is None:
            return None
        (passed if level_passes(result) else failed).append(i)
        return level_passes(result)

    if search.search == "grid":  # levels do not depend on each other: ask for every missing one at once
        missing = [i for i in range(n) if known(i) is None]
        return SearchState(tuple(passed), tuple(failed), missing[0] if missing else None, tuple(missing))
    if search.search == "ladder":
        for i in range(n):
            ok = known(i)
            if ok is None:
                return SearchState(tuple(passed), tuple(failed), i, (i,))
            if not ok:
                break
        return SearchState(tuple(passed), tuple(failed), None)
    lo, hi = -1, n  # bisect: lo passed (or none), hi failed (or beyond the last level)
    while hi - lo > 1:
        mid = (lo + hi) // 2
        ok = known(mid)
        if ok is None:
            return SearchState(tuple(passed), tuple(failed), mid, (mid,))
        lo, hi = (mid, hi) if ok else (lo, mid)
    return SearchState(tuple(passed), tuple(failed), None)


def is_family(text: str) -> bool:
    return parse_spec_string(text)[0] in FAMILIES


def expand_family(text: str, spec: RobotSpec, quick: bool = False) -> list[LevelSearch]:
    """The searches of a family string for one robot; errors name the bad key or value."""
    name, options = parse_spec_string(text)
    if name not in FAMILIES:
        raise ValueError(f"unknown scenario family {name!r}; expected one of: {', '.join(FAMILIES)}")
    builder, keys = FAMILIES[name]
    unknown = sorted(set(options) - set(keys))
    if unknown:
        raise ValueError(f"family {name!r}: unknown key(s) {unknown}; expected some of: {', '.join(keys)}")
    return builder(text, {**keys, **options}, spec, quick)


def _search_of(text: str, p: dict[str, Any], default: str) -> str:
    search = p.get("search") or default
    if search not in SEARCHES:
        raise ValueError(f"{text!r}: search must be one of {', '.join(SEARCHES)}, got {search!r}")
    return str(search)


def _steps(text: str, key: str, res: float, top: float) -> tuple[float, ...]:
    if not (isinstance(res, float) and res > 0 and math.isfinite(res)):
        raise ValueError(f"{text!r}: {key} must be a number > 0, got {res!r}")
    n = int(math.floor(top / res + 1e-9))
    if n < 1 or n > 200:
        raise ValueError(f"{text!r}: {key}={res:g} gives {n} levels up to {top:g}; give 1 to 200")
    return tuple(round(res * k, 10) for k in range(1, n + 1))


def _push_sweep(text: str, p: dict[str, Any], spec: RobotSpec, quick: bool) -> list[LevelSearch]:
    dvs = _steps(text, "res", p["res"], p["max"])
    dirs = p["dirs"]
    if not (isinstance(dirs, float) and dirs >= 1 and dirs == int(dirs) and dirs <= 36):
        raise ValueError(f"{text!r}: dirs must be a whole number of directions in 1..36, got {dirs!r}")
    extra = f",vx={p['vx']:g}" if p["vx"] is not None else ""
    out = []
    for k in range(int(dirs)):
        d = round(360.0 * k / dirs, 6)
        scen = tuple(f"push:dv={v:g},dir={d:g}{extra}" for v in dvs)
        # a ladder: the envelope is the largest push with every smaller one survived too (DESIGN.md)
        out.append(LevelSearch(text, f"dir={d:g}", "m/s", dvs, scen, _search_of(text, p, "ladder")))
    return out


def _speed_sweep(text: str, p: dict[str, Any], spec: RobotSpec, quick: bool) -> list[LevelSearch]:
    duration = 5.0 if quick else p["duration"]
    out = []
    for axis, key, res_key, (_, high), unit in zip(
            ("forward", "lateral", "yaw"), ("vx", "vy", "yaw"), ("res", "res", "yaw_res"), spec.command_limits,
            ("m/s", "m/s", "rad/s"), strict=True):
        values = _steps(text, res_key, p[res_key], high)
        scen = tuple(f"flat:{key}={v:g},duration={duration:g}" for v in values)
        out.append(LevelSearch(text, axis, unit, values, scen, _search_of(text, p, "bisect")))
    return out


def _terrain_ladder(text: str, p: dict[str, Any], spec: RobotSpec, quick: bool) -> list[LevelSearch]:
    types = [t for t in TERRAIN_TYPES if t != "flat"] if p["type"] is None else [p["type"]]
    for t in types:
        if t not in TERRAIN_LADDERS:
            raise ValueError(f"{text!r}: unknown terrain type {t!r}; expected one of: {', '.join(TERRAIN_LADDERS)}")
    out = []
    for t in types:
        values = terrain_ladder(t, spec)
        scen = tuple(f"terrain:type={t},level={k}" for k in range(len(values)))
        key = TERRAIN_KEYS[t]
        unit = {"deg": "deg", "mu": "mu"}.get(key, f"{key} m")
        out.append(LevelSearch(text, t, unit, tuple(float(v) for v in values), scen,
                               _search_of(text, p, "ladder")))
    return out


def _mismatch(text: str, p: dict[str, Any], spec: RobotSpec, quick: bool) -> list[LevelSearch]:
    kinds = list(MISMATCH_LEVELS) if p["kind"] is None else [p["kind"]]
    for k in kinds:
        if k not in MISMATCH_LEVELS:
            raise ValueError(f"{text!r}: unknown mismatch kind {k!r}; expected one of: {', '.join(MISMATCH_LEVELS)}")
    vx = p["vx"] if p["vx"] is not None else benchmark_of(spec).mismatch_vx
    duration = 5.0 if quick else p["duration"]
    out = []
    for k in kinds:
        values = MISMATCH_LEVELS[k]
        scen = tuple(f"flat:vx={vx:g},duration={duration:g}" + (f",{k}={v:g}" if v != MISMATCH_KEYS[k][0] else "")
                     for v in values)
        unit = MISMATCH_UNITS[k]
        out.append(LevelSearch(text, k, unit, values, scen, _search_of(text, p, "grid")))
    return out


# name -> (builder, its keys with defaults)
FAMILIES: dict[str, tuple[Callable[..., list[LevelSearch]], dict[str, Any]]] = {
    "push_sweep": (_push_sweep, {"res": 0.25, "max": PUSH_SWEEP_MAX, "dirs": float(PUSH_DIRECTIONS), "vx": None,
                                 "search": None}),
    "speed_sweep": (_speed_sweep, {"res": 0.1, "yaw_res": 0.25, "duration": 10.0, "search": None}),
    "terrain_ladder": (_terrain_ladder, {"type": None, "search": None}),
    "mismatch": (_mismatch, {"kind": None, "vx": None, "duration": 10.0, "search": None}),
}
