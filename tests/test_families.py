"""Families of scenarios: envelopes and ladders found by search, from records alone, resumable;
and the report built from them, rendered in a real headless browser."""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
from locobench.controllers.registry import parse_spec_string
from locobench.envs.robots import load_robot
from locobench.eval import sweep
from locobench.eval.benchmark import Row, family_results, read_families, run_benchmark
from locobench.eval.families import LevelSearch, expand_family, search_state
from locobench.eval.report import write_reports
from locobench.eval.runner import failed_record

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


def test_a_level_passes_with_80_percent_of_its_seeds():
    search = _search((0.5, 1.0, 1.5), "ladder")
    outcome = {"push:dv=0.5": [True] * 5, "push:dv=1": [True, True, True, True, False],
               "push:dv=1.5": [True, True, True, False, False]}
    state = search_state(search, outcome.get)
    assert state.next_level is None and search.values[state.best()] == 1.0


def _scripted_episode(threshold_of):
    """run_episode's stand-in: success iff dv <= threshold_of(direction, seed); every record field."""
    def run(robot, controller, scenario, seed=0, quick=False, terrain_info="map", timing="sync", **_):
        name, p = parse_spec_string(scenario)
        record = failed_record(robot, controller, scenario, seed, quick, None, terrain_info, timing)
        ok = p["dv"] <= threshold_of(p.get("dir", 0.0), seed) if name == "push" else p.get("vx", 0.0) <= 1.2
        level = p.get("level", 0.0)
        if name == "terrain":
            ok = level <= {"stairs_up": 2, "rough": 4}.get(p["type"], 0)
        record.update(success=ok, fell=not ok, failure=None if ok else "fell", params=p,
                      vel_rmse=0.05 + 0.01 * seed, cost_of_transport=0.5 + p.get("vx", 0.0), distance_m=2.0,
                      electrical_cost_of_transport=1.5 + p.get("vx", 0.0),
                      act_ms_quantiles=list(np.linspace(0.1, 2, 21)),
                      solve_ms_quantiles=list(np.linspace(0.5, 3, 21)), error=None)
        return record
    return run


def test_push_sweep_through_the_benchmark_returns_the_scripted_envelope_and_resumes(tmp_path, monkeypatch):
    # forward 1.1 m/s, sideways and back 0.6; seed 4 is weaker by 0.3 (1 seed of 5: still >= 80 %)
    monkeypatch.setattr(sweep, "run_episode", _scripted_episode(
        lambda d, seed: (1.1 if d == 0 else 0.6) - (0.3 if seed == 4 else 0.0)))
    rows = [Row("quadruped", "stand", "blind")]
    args = ([(r, ["push_sweep:res=0.25,max=2,dirs=4"]) for r in rows], [0, 1, 2, 3, 4], tmp_path)
    records, planned = run_benchmark(*args, progress=False)
    found = {f["axis"]: (f["value"], f["failed_at"]) for f in family_results(planned, records)}
    assert found == {"dir=0": (1.0, 1.25), "dir=90": (0.5, 0.75), "dir=180": (0.5, 0.75), "dir=270": (0.5, 0.75)}
    lines = (tmp_path / "results.jsonl").read_text().count("\n")
    assert lines == len(records) and lines == 5 * (5 + 3 * 3)  # a ladder climbs to the first failing level
    again, _ = run_benchmark(*args, progress=False)  # everything is in results.jsonl: nothing runs again
    assert (tmp_path / "results.jsonl").read_text().count("\n") == lines and len(again) == len(records)
    assert read_families(tmp_path) == planned  # what the report recomputes the numbers from


def test_an_errored_level_is_run_again_and_not_scored_as_a_failure(tmp_path, monkeypatch):
    crashed = {"once": False}
    scripted = _scripted_episode(lambda d, seed: 1.1)

    def crash_once(robot, controller, scenario, seed=0, **kw):
        record = scripted(robot, controller, scenario, seed=seed, **kw)
        if scenario == "push:dv=1,dir=0" and seed == 0 and not crashed["once"]:
            crashed["once"] = True
            record.update(success=False, error="WorkerDied: killed", lost=True)
        return record

    monkeypatch.setattr(sweep, "run_episode", crash_once)
    parts = [(Row("quadruped", "stand", "blind"), ["push_sweep:res=0.25,max=2,dirs=1"])]
    records, planned = run_benchmark(parts, [0, 1], tmp_path, progress=False)
    first = family_results(planned, records)[0]
    assert not first["complete"] and first["value"] == 0.75  # waiting for the errored level, not failing it
    records, planned = run_benchmark(parts, [0, 1], tmp_path, progress=False)  # the next call reruns it
    second = family_results(planned, records)[0]
    assert second["complete"] and (second["value"], second["failed_at"]) == (1.0, 1.25)


def test_a_controller_that_raises_fails_its_level_and_a_grid_runs_every_level(tmp_path, monkeypatch):
    scripted = _scripted_episode(lambda d, seed: 1.0)

    def raises_at_02(robot, controller, scenario, seed=0, **kw):
        record = scripted(robot, controller, scenario, seed=seed, **kw)
        if "payload=0.2" in scenario:  # deterministic: the controller raises every time
            record.update(success=False, fell=False, failure="error", error="RuntimeError: solver blew up")
        return record

    monkeypatch.setattr(sweep, "run_episode", raises_at_02)
    parts = [(Row("quadruped", "stand", "blind"), ["mismatch:kind=payload"])]
    records, planned = run_benchmark(parts, [0, 1], tmp_path, progress=False)
    result = family_results(planned, records)[0]
    assert result["complete"] and [lv["passed"] for lv in result["levels"]] == [True, True, False, True, True, True]
    assert (result["value"], result["failed_at"]) == (0.1, 0.2)


def test_family_strings_are_checked():
    assert [s.axis for s in expand_family("push_sweep", QUAD)] == [f"dir={d}" for d in range(0, 360, 45)]
    assert len(expand_family("terrain_ladder", QUAD)) == 8
    assert [s.axis for s in expand_family("mismatch", QUAD)] == ["payload", "strength", "latency", "noise",
                                                                  "friction"]
    assert expand_family("speed_sweep:res=0.5", QUAD)[0].values[-1] == 3.0  # up to the forward command limit
    with pytest.raises(ValueError, match="unknown key"):
        expand_family("push_sweep:resolution=0.1", QUAD)
    with pytest.raises(ValueError, match="terrain type 'lava'"):
        expand_family("terrain_ladder:type=lava", QUAD)
    with pytest.raises(ValueError, match="search must be one of"):
        expand_family("push_sweep:search=random", QUAD)


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser") or shutil.which("google-chrome")


@pytest.mark.skipif(CHROMIUM is None, reason="no headless Chromium (Debian's `chromium` package; make installs it "
                                             "where it can)")
def test_the_report_renders_every_figure_in_a_headless_browser(tmp_path, monkeypatch, capsys):
    from PIL import Image

    monkeypatch.setattr(sweep, "run_episode", _scripted_episode(lambda d, seed: 1.0))
    rows = [Row("quadruped", "convex_mpc", "map"), Row("quadruped", "convex_mpc", "blind"),
            Row("quadruped", "stand", "blind")]
    families = ["push_sweep:res=0.5,max=2,dirs=4", "speed_sweep:res=0.5,yaw_res=1", "terrain_ladder:type=stairs_up",
                "terrain_ladder:type=rough", "mismatch:kind=payload", "flat:vx=0.5"]
    records, planned = run_benchmark([(r, families) for r in rows], [0, 1], tmp_path, progress=False)
    write_reports(records, tmp_path, planned)
    page = tmp_path / "report.html"
    text = page.read_text()
    assert "http://" not in text and "https://" not in text  # offline: nothing to fetch
    browser = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr", "--v=0",
               "--window-size=1280,4000"]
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
