"""A threshold is a fitted 80 % crossing with a 95 % interval that covers the truth; a ranking is a
paired test over seeds, corrected for multiplicity, that five seeds cannot pass."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from locobench.controllers.registry import parse_spec_string
from locobench.eval import sweep
from locobench.eval.benchmark import Row, run_benchmark
from locobench.eval.comparisons import Comparison, compare, compare_all, holm, load_comparisons, parse_row
from locobench.eval.episode import EpisodeRecord
from locobench.eval.thresholds import CRITERION, LevelCount, fit_threshold, index_to_value

L = LevelCount


def test_a_clean_step_between_two_levels_puts_the_interval_across_that_gap():
    th = fit_threshold([L(0, 5, 5), L(1, 5, 5), L(2, 5, 5), L(3, 5, 5), L(4, 0, 5)], 8)
    assert 2.5 < th.low < 3.0 < th.estimate < 4.0 and th.high <= 4.0
    assert th.straddles(3) and not th.straddles(4) and not th.floor and not th.ceiling
    more = fit_threshold([L(0, 5, 5), L(1, 5, 5), L(2, 5, 5), L(3, 10, 10), L(4, 0, 5)], 8)
    assert more.low >= 3.0 - 1e-9 and not more.straddles(3)  # ten of ten settle the level


def test_floor_and_ceiling():
    assert fit_threshold([L(0, 0, 5)], 6).floor
    top = fit_threshold([L(i, 5, 5) for i in range(6)], 6)
    assert top.ceiling and top.low > 4.0
    assert fit_threshold([], 6) is None


def test_the_interval_covers_the_true_threshold_about_95_percent_of_the_time():
    """Simulated ladders of 8 levels from a known logistic curve, five seeds a level (ten at the two
    around the crossing): the 95 % interval should hold the true crossing in roughly 95 % of them."""
    rng = np.random.default_rng(0)
    covered, trials = 0, 200
    for _ in range(trials):
        theta, beta = rng.uniform(1.0, 6.0), rng.uniform(1.0, 4.0)
        p = 1.0 / (1.0 + np.exp(-(math.log(CRITERION / (1 - CRITERION)) + beta * (theta - np.arange(8)))))
        n = np.full(8, 5)
        n[int(theta)] = n[min(7, int(theta) + 1)] = 10
        counts = [L(i, int(rng.binomial(n[i], p[i])), int(n[i])) for i in range(8)]
        th = fit_threshold(counts, 8)
        covered += th.low <= theta <= th.high
    assert covered / trials >= 0.88, covered / trials


def test_values_follow_the_ladder_up_or_down():
    assert index_to_value(1.5, (0.25, 0.5, 0.75)) == pytest.approx(0.625)
    assert index_to_value(-1.0, (0.25, 0.5, 0.75)) == pytest.approx(0.0)
    assert index_to_value(2.5, (0.4, 0.3, 0.25)) == pytest.approx(0.225)  # stones: harder is smaller


def _scripted(threshold_of):
    """Push episodes that succeed iff dv <= threshold_of(controller, seed)."""
    def run(spec):
        _, p = parse_spec_string(spec.scenario)
        ok = p["dv"] <= threshold_of(spec.controller, spec.seed)
        return replace(EpisodeRecord.failed(spec, None), success=ok, fell=not ok, failure=None if ok else "fell",
                       params=p, error=None)
    return run


def _two_rows(tmp_path, monkeypatch, threshold_of, seeds: int, paired: bool = True):
    """stand against convex_mpc on two push directions; compared (so each runs the other's levels)."""
    monkeypatch.setattr(sweep, "run_spec", _scripted(threshold_of))
    from locobench.eval.benchmark import Refinement, plan
    from locobench.eval.comparisons import pairs_of

    family = "push_sweep:res=0.25,max=2,dirs=2"
    parts = [(Row("quadruped", c, "map"), [family]) for c in ("stand", "convex_mpc")]
    pairs = frozenset()
    if paired:
        pairs = pairs_of([Comparison("quadruped", family, "mean", "stand", "convex_mpc")], plan(parts, [0])[1])
    return run_benchmark(parts, list(range(seeds)), tmp_path, progress=False,
                         refinement=Refinement(0, pairs=pairs))


def test_five_seeds_cannot_rank_two_controllers_however_far_apart(tmp_path, monkeypatch):
    records, planned = _two_rows(tmp_path, monkeypatch, lambda c, s: 1.5 if c == "stand" else 0.5, seeds=5)
    assert max(int(r["seed"]) for r in records) == 4  # the pairing adds levels, not seeds
    result = compare(Comparison("quadruped", "push_sweep:res=0.25,max=2,dirs=2", "mean", "stand", "convex_mpc"),
                     planned, records)
    assert result["effect"] == pytest.approx(1.0, abs=0.1) and result["low"] > 0.5
    assert result["p"] == pytest.approx(2 / 32)  # the smallest p five seeds allow (both all-flips count)


def test_twelve_seeds_do_and_equal_controllers_tie(tmp_path, monkeypatch):
    records, planned = _two_rows(tmp_path, monkeypatch, lambda c, s: (1.5 if c == "stand" else 0.5) - 0.25 * (s % 2),
                                 seeds=12)
    family = "push_sweep:res=0.25,max=2,dirs=2"
    apart = compare(Comparison("quadruped", family, "dir=0", "stand", "convex_mpc"), planned, records)
    assert apart["p"] < 0.01 and apart["effect"] > 0.8 and apart["paired_seeds"] == 12
    # convex_mpc ran stand's levels too (the pair's every cell has both rows): all 12 seeds at 1.5 m/s
    stand_top = [r for r in records if r["controller"] == "convex_mpc" and r["scenario"].startswith("push:dv=1.5,")]
    assert len(stand_top) == 2 * 12 and not any(r["success"] for r in stand_top)
    records, planned = _two_rows(tmp_path / "tie", monkeypatch, lambda c, s: 1.0 - 0.25 * (s % 3 == 0), seeds=12)
    tie = compare(Comparison("quadruped", family, "mean", "stand", "convex_mpc"), planned, records)
    assert tie["effect"] == pytest.approx(0.0, abs=1e-9) and tie["p"] == pytest.approx(1.0)
    (a, t) = holm([apart, tie], alpha=0.05)
    assert a["passes"] and a["verdict"] == "stand better" and not t["passes"] and t["verdict"] == "tie"


def test_holm_corrects_over_the_whole_list():
    results = [{"p": p, "a": "x", "b": "y", "better": 1.0} for p in (0.01, 0.02, 0.03, 0.5)]
    adjusted = [r["p_holm"] for r in holm(results, 0.05)]
    assert adjusted == pytest.approx([0.04, 0.06, 0.06, 0.5])  # 4 x 0.01, max(3 x 0.02, ...), ...
    assert [r["passes"] for r in holm(results, 0.05)] == [True, False, False, False]


def test_the_registered_list_reads_and_names_rows_as_the_report_does():
    comparisons, alpha = load_comparisons()
    assert alpha == 0.05 and len(comparisons) >= 10
    assert parse_row("nmpc (map) [realtime]") == ("nmpc", "map", "realtime")
    assert parse_row("ppo") == ("ppo", None, "sync")
    with pytest.raises(ValueError, match="cannot read row"):
        parse_row("nmpc (sideways)")


def test_added_seeds_are_paired_for_compared_rows(tmp_path, monkeypatch):
    """Refinement gives a compared row the batch its partner got at a level both ran."""
    from locobench.eval.benchmark import Refinement, refinement_wants
    from locobench.eval.comparisons import pairs_of

    monkeypatch.setattr(sweep, "run_spec", _scripted(lambda c, s: 1.5 if c == "stand" else 1.0))
    parts = [(Row("quadruped", c, "map"), ["push_sweep:res=0.25,max=2,dirs=1"]) for c in ("stand", "convex_mpc")]
    records, planned = run_benchmark(parts, [0, 1, 2, 3, 4], tmp_path, progress=False)
    family = "push_sweep:res=0.25,max=2,dirs=1"
    planned = [replace(p, max_seeds=20) for p in planned]
    alone = refinement_wants(planned, records)
    pairs = pairs_of([Comparison("quadruped", family, "dir=0", "stand", "convex_mpc")], planned)
    paired = refinement_wants(planned, records, pairs)

    def wanted(units, controller):
        return {(s.scenario, s.seed) for _, unit in units for s in unit if s.controller == controller}

    # each row's last passed level is uncertain with five seeds: stand's 1.5 m/s, convex_mpc's 1.0
    assert {sc for sc, _ in wanted(alone, "stand")} == {"push:dv=1.5,dir=0"}
    assert {sc for sc, _ in wanted(alone, "convex_mpc")} == {"push:dv=1,dir=0"}
    # compared, convex_mpc first runs the levels only stand ran (1.5 and 1.75 m/s), with stand's seeds
    union = [u for w, u in paired if w == float("inf")]
    assert {(s.controller, s.scenario) for u in union for s in u} == \
        {("convex_mpc", "push:dv=1.5,dir=0"), ("convex_mpc", "push:dv=1.75,dir=0")}
    # ... and stand gets convex_mpc's batch at 1.0 m/s (which it ran), with the same seeds, in one unit
    at_1 = {x for x in wanted(paired, "stand") if x[0] == "push:dv=1,dir=0"}
    assert at_1 == {x for x in wanted(paired, "convex_mpc") if x[0] == "push:dv=1,dir=0"}
    assert {s for _, s in at_1} == set(range(5, 10))
    unit = next(u for w, u in paired if w != float("inf") and any(s.controller == "convex_mpc" for s in u))
    assert {s.controller for s in unit} == {"convex_mpc", "stand"} and len(unit) == 10
    results = compare_all([Comparison("quadruped", family, "dir=0", "stand", "convex_mpc")], 0.05,
                          [replace(p, max_seeds=0) for p in planned], records)
    assert results[0]["seeds"] == 5 and "p_holm" in results[0]
    assert Refinement(20).max_seeds == 20


def test_compare_prints_a_pair_and_writes_the_list_into_the_report(tmp_path, monkeypatch, capsys):
    import json

    from locobench.eval.cli import main

    _two_rows(tmp_path, monkeypatch, lambda c, s: (1.5 if c == "stand" else 0.5) - 0.25 * (s % 2), seeds=6)
    family = "push_sweep:res=0.25,max=2,dirs=2"
    assert main(["compare", str(tmp_path), "--pair", "stand", "convex_mpc (map)", "--robot", "quadruped",
                 "--family", family, "--axis", "mean"]) == 0
    out = capsys.readouterr().out
    assert "quadruped push_sweep:res=0.25,max=2,dirs=2 mean: stand vs convex_mpc (map)" in out and "| 6 (6) |" in out
    listing = tmp_path / "list.json"
    listing.write_text(json.dumps({"alpha": 0.05, "comparisons": [
        {"robot": "quadruped", "family": family, "axis": "dir=0", "a": "stand", "b": "convex_mpc"},
        {"robot": "quadruped", "family": family, "axis": "dir=0", "a": "stand", "b": "ppo"}]}))
    assert main(["compare", str(tmp_path), "--list", str(listing)]) == 0
    saved = json.loads((tmp_path / "comparisons.json").read_text())["results"]
    assert [r["seeds"] for r in saved] == [6, 0] and saved[1]["note"].startswith("no results")
    assert "Paired comparisons" in (tmp_path / "report.html").read_text()
    assert main(["report", str(tmp_path)]) == 0 and "Paired comparisons" in (tmp_path / "summary.md").read_text()
    assert main(["compare", str(tmp_path), "--pair", "stand", "convex_mpc"]) == 2  # a pair needs its cell
