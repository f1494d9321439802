"""Families of scenarios: searches from records alone, resumable; thresholds with intervals, seeds
added where they are uncertain; and the report built from them, rendered in a real headless browser."""

from __future__ import annotations

import json
import shutil
import subprocess
from dataclasses import replace

import numpy as np
import pytest
from locobench.controllers.registry import parse_spec_string
from locobench.envs.robots import load_robot
from locobench.eval import sweep
from locobench.eval.benchmark import Refinement, Row, family_results, read_families, run_benchmark
from locobench.eval.episode import EpisodeRecord
from locobench.eval.families import MISMATCH_LEVELS, MISMATCH_UNITS, LevelSearch, expand_family, search_state
from locobench.eval.report import write_reports
from locobench.eval.scenarios import MISMATCH_KEYS, parse_scenario

QUAD = load_robot("quadruped")


def _search(values: tuple[float, ...], mode: str) -> LevelSearch:
    return LevelSearch("test", "x", "m/s", values, tuple(f"push:dv={v:g}" for v in values), mode)


@pytest.mark.parametrize("mode", ["bisect", "ladder", "grid"])
@pytest.mark.parametrize("threshold", [0.0, 0.3, 0.83, 1.0, 5.0])
def test_a_search_finds_a_scripted_threshold_within_its_resolution(mode, threshold):
    search = _search(tuple(0.25 * k for k in range(1, 9)), mode)
    runs: list[str] = []

    def outcome(scenario: str) -> list[bool] | None:
        return [float(scenario.partition("=")[2]) <= threshold] * 5 if scenario in runs else None

    while (state := search_state(search, outcome)).next_level is not None:
        runs.append(search.scenarios[state.next_level])
    best = state.best()
    found = 0.0 if best is None else search.values[best]
    assert found <= threshold < found + 0.25 or (found == 2.0 and threshold >= 2.0)
    if mode == "bisect":
        assert len(runs) <= 4  # log2(8) + 1
    if mode == "grid":
        assert len(runs) == 8


def _scripted_episode(threshold_of):
    """The runner's stand-in: success iff dv <= threshold_of(direction, seed); every record field."""
    def run(spec):
        name, p = parse_spec_string(spec.scenario)
        ok = p["dv"] <= threshold_of(p.get("dir", 0.0), spec.seed) if name == "push" else p.get("vx", 0.0) <= 1.2
        if name == "terrain":
            ok = p.get("level", 0.0) <= {"stairs_up": 2, "rough": 4}.get(p["type"], 0)
        if "payload" in p:
            ok = p["payload"] <= 0.3
        base = EpisodeRecord.failed(spec, None)
        return replace(base, success=ok, fell=not ok, failure=None if ok else "fell", params=p, error=None,
                       vel_rmse=0.05 + 0.01 * spec.seed, vel_rmse_cycle=0.03, cost_of_transport=0.5 + p.get("vx", 0.0),
                       distance_m=2.0, electrical_cost_of_transport=1.5 + p.get("vx", 0.0),
                       achieved=[0.95 * p.get("vx", 0.0), 0.0, 0.0], touchdown_speed_median=0.3, touchdown_count=40,
                       act_ms_quantiles=list(np.linspace(0.1, 2, 21)), solve_ms_quantiles=list(np.linspace(0.5, 3, 21)))
    return run


def test_push_sweep_through_the_benchmark_gives_intervals_around_the_scripted_thresholds_and_resumes(
        tmp_path, monkeypatch):
    # forward 1.1 m/s, sideways and back 0.6; seed 4 is weaker by 0.3 (1 seed of 5 fails a level more)
    monkeypatch.setattr(sweep, "run_spec", _scripted_episode(
        lambda d, seed: (1.1 if d == 0 else 0.6) - (0.3 if seed == 4 else 0.0)))
    rows = [Row("quadruped", "stand", "blind")]
    args = ([(r, ["push_sweep:res=0.25,max=2,dirs=4"]) for r in rows], [0, 1, 2, 3, 4], tmp_path)
    records, planned = run_benchmark(*args, progress=False)
    found = {f["axis"]: f for f in family_results(planned, records)}
    assert found["dir=0"]["low"] <= 1.0 <= found["dir=0"]["high"] <= 1.25 + 1e-9  # passes 1.0 (4/5), fails 1.25
    assert 0.5 <= found["dir=0"]["value"] <= 1.25
    for d in ("dir=90", "dir=180", "dir=270"):
        assert found[d]["low"] <= 0.5 < found[d]["high"] <= 0.75 + 1e-9 and not found[d]["floor"]
        assert [(lv["value"], lv["successes"], lv["n"]) for lv in found[d]["levels"]] == \
            [(0.25, 5, 5), (0.5, 4, 5), (0.75, 0, 5)]
    lines = (tmp_path / "results.jsonl").read_text().count("\n")
    assert lines == len(records) and lines == 5 * (5 + 3 * 3)  # a ladder climbs to the first failing level
    again, _ = run_benchmark(*args, progress=False)  # everything is in results.jsonl: nothing runs again
    assert (tmp_path / "results.jsonl").read_text().count("\n") == lines and len(again) == len(records)
    assert read_families(tmp_path) == planned  # what the report recomputes the numbers from
    assert all(r["code"]["source"] and r["code"]["model"] for r in records)  # every record names its code


def test_seeds_are_added_where_a_threshold_is_uncertain_up_to_the_cap_and_the_budget(tmp_path, monkeypatch):
    # every third seed fails at 1.0 m/s: the level where the success rate is 2/3, uncertain at 5 seeds
    monkeypatch.setattr(sweep, "run_spec", _scripted_episode(lambda d, seed: 1.0 if seed % 3 else 0.75))
    parts = [(Row("quadruped", "stand", "blind"), ["push_sweep:res=0.25,max=2,dirs=1"])]
    records, planned = run_benchmark(parts, [0, 1, 2, 3, 4], tmp_path, progress=False,
                                     refinement=Refinement(max_seeds=20))
    (f,) = family_results(planned, records)
    by_value = {lv["value"]: lv for lv in f["levels"]}
    assert by_value[0.25]["n"] == 5  # certain: never refined
    assert by_value[1.0]["n"] > 5 and by_value[1.0]["n"] <= 20 and by_value[1.0]["seeds"][:5] == [0, 1, 2, 3, 4]
    assert all(lv["n"] % 5 == 0 for lv in f["levels"])  # whole batches of the base size
    assert f["value"] < 1.0 < f["high"] + 0.25 and f["high"] - f["low"] < 0.5
    total = (tmp_path / "results.jsonl").read_text().count("\n")
    # the same run with a budget stops adding seeds once the directory holds that many episodes
    capped, planned = run_benchmark(parts, [0, 1, 2, 3, 4], tmp_path / "capped", progress=False,
                                    refinement=Refinement(max_seeds=20, budget=20 + 5))
    assert len(capped) == 25 < total


def test_an_errored_level_is_run_again_and_not_scored_as_a_failure(tmp_path, monkeypatch):
    crashed = {"once": False}
    scripted = _scripted_episode(lambda d, seed: 1.1)

    def crash_once(spec):
        record = scripted(spec)
        if spec.scenario == "push:dv=1,dir=0" and spec.seed == 0 and not crashed["once"]:
            crashed["once"] = True
            record = replace(record, success=False, error="WorkerDied: killed", lost=True)
        return record

    monkeypatch.setattr(sweep, "run_spec", crash_once)
    parts = [(Row("quadruped", "stand", "blind"), ["push_sweep:res=0.25,max=2,dirs=1"])]
    records, planned = run_benchmark(parts, [0, 1], tmp_path, progress=False)
    first = family_results(planned, records)[0]
    assert not first["complete"]  # waiting for the lost episode, not failing it
    records, planned = run_benchmark(parts, [0, 1], tmp_path, progress=False)  # the next call reruns it
    second = family_results(planned, records)[0]
    assert second["complete"] and [lv["successes"] for lv in second["levels"]] == [2, 2, 2, 2, 0]


def test_a_controller_that_raises_fails_its_level_and_a_grid_runs_every_level(tmp_path, monkeypatch):
    scripted = _scripted_episode(lambda d, seed: 1.0)

    def raises_at_02(spec):
        record = scripted(spec)
        if "payload=0.2" in spec.scenario:  # deterministic: the controller raises every time
            record = replace(record, success=False, fell=False, failure="error", error="RuntimeError: solver blew up")
        return record

    monkeypatch.setattr(sweep, "run_spec", raises_at_02)
    parts = [(Row("quadruped", "stand", "blind"), ["mismatch:kind=payload"])]
    records, planned = run_benchmark(parts, [0, 1], tmp_path, progress=False)
    result = family_results(planned, records)[0]
    assert result["complete"] and [lv["passed"] for lv in result["levels"]] == [True, True, False, True, False, False]
    summary = write_reports(records, tmp_path, planned)
    assert "mismatch payload, cell by cell" in summary and "| stand (blind) | 2/2 | 2/2 | 0/2 | 2/2 | 0/2 | 0/2 |" \
        in summary  # the grid is read cell by cell: a pass past a failed cell shows


def test_family_strings_are_checked():
    assert [s.axis for s in expand_family("push_sweep", QUAD)] == [f"dir={d}" for d in range(0, 360, 45)]
    assert expand_family("push_sweep", QUAD)[0].values[-1] == 4.0  # up to the stated cap
    assert len(expand_family("terrain_ladder", QUAD)) == 8
    biped_stairs = next(s for s in expand_family("terrain_ladder", load_robot("biped")) if s.axis == "stairs_up")
    assert biped_stairs.values[0] == 0.01  # the biped's stairs start at 1 cm
    assert [s.axis for s in expand_family("mismatch", QUAD)] == ["payload", "strength", "latency", "noise",
                                                                  "friction", "flat_to"]
    assert MISMATCH_UNITS.keys() == MISMATCH_LEVELS.keys() == MISMATCH_KEYS.keys()  # one entry per mismatch
    shape = expand_family("mismatch:kind=flat_to", QUAD)[0]
    assert shape.scenarios == ("flat:vx=0.5,duration=10", "flat:vx=0.5,duration=10,flat_to=0.7")
    assert parse_scenario(shape.scenarios[1], QUAD).env_kwargs["motor_flat_to"] == 0.7
    assert "motor_flat_to" not in parse_scenario(shape.scenarios[0], QUAD).env_kwargs
    assert expand_family("speed_sweep:res=0.5", QUAD)[0].values[-1] == 3.0  # up to the forward command limit
    with pytest.raises(ValueError, match="unknown key"):
        expand_family("push_sweep:resolution=0.1", QUAD)
    with pytest.raises(ValueError, match="terrain type 'lava'"):
        expand_family("terrain_ladder:type=lava", QUAD)
    with pytest.raises(ValueError, match="search must be one of"):
        expand_family("push_sweep:search=random", QUAD)


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")
REPORT_FAMILIES = ["push_sweep:res=0.5,max=2,dirs=4", "speed_sweep:res=0.5,yaw_res=1", "terrain_ladder:type=stairs_up",
                   "terrain_ladder:type=rough", "mismatch:kind=payload", "flat:vx=0.5"]


def _scripted_benchmark(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "run_spec", _scripted_episode(lambda d, seed: 1.0 - 0.5 * (seed == 1)))
    rows = [Row("quadruped", "convex_mpc", "map"), Row("quadruped", "convex_mpc", "blind"),
            Row("quadruped", "stand", "blind")]
    return run_benchmark([(r, REPORT_FAMILIES) for r in rows], [0, 1], tmp_path, progress=False)


def test_a_controller_has_one_colour_in_every_figure(tmp_path, monkeypatch):
    from locobench.eval import plots
    from locobench.eval.html_report import report_figures
    from locobench.eval.report import report_records

    records, planned = _scripted_benchmark(tmp_path, monkeypatch)
    families = family_results(planned, records)
    colors = plots.row_colors([*records, *families])
    figures = [fig for fig, _ in report_figures(report_records(records), families, "quadruped", colors) if fig]
    assert len(figures) >= 6
    seen: dict[str, set[str]] = {}
    for fig in figures:
        for label, color in plots.figure_colors(fig).items():
            seen.setdefault(label, set()).add(color)
    assert set(seen) == {"convex_mpc (map)", "convex_mpc (blind)", "stand (blind)"}
    assert all(len(c) == 1 for c in seen.values()), seen  # a row, one colour in every figure
    assert seen["convex_mpc (map)"] == seen["convex_mpc (blind)"] != seen["stand (blind)"]  # one per controller


@pytest.mark.skipif(CHROMIUM is None, reason="no headless Chromium (Debian's `chromium` package; make installs it "
                                             "where it can)")
def test_the_report_renders_every_figure_in_a_headless_browser(tmp_path, monkeypatch, capsys):
    from PIL import Image

    records, planned = _scripted_benchmark(tmp_path, monkeypatch)
    write_reports(records, tmp_path, planned)
    page = tmp_path / "report.html"
    text = page.read_text()
    assert "http://" not in text and "https://" not in text  # offline: nothing to fetch
    assert text.rindex("<table") < text.index("<img")  # every table before the first figure
    browser = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr", "--v=0",
               "--window-size=1400,4000"]
    dom = subprocess.run([*browser, "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=120)
    figures = dom.stdout.partition('data-figures-ok="')[2].partition('"')[0]
    assert figures and figures.split("/")[0] == figures.split("/")[1] and int(figures.split("/")[0]) >= 7, figures
    console = [line for line in dom.stderr.splitlines() if "CONSOLE" in line or "Uncaught" in line]
    assert not console, console
    shot = tmp_path / "report.png"
    subprocess.run([*browser, f"--screenshot={shot}", page.as_uri()], capture_output=True, timeout=120, check=True)
    pixels = np.asarray(Image.open(shot).convert("L"), dtype=np.float64)
    assert pixels.std() > 10.0  # figures and tables, not a blank page
    with capsys.disabled():
        print(f"\nreport screenshot: {shot}")
    summary = json.loads(json.dumps(family_results(planned, records)))  # plain JSON all the way down
    assert {f["kind"] for f in summary} == {"push_sweep", "speed_sweep", "terrain_ladder", "mismatch"}
