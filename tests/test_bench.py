"""The controller benchmark runs its episodes in rounds, so a slow spell of the machine is shared
by every row, and each row's real-time factor carries its spread."""

from __future__ import annotations

from locobench.eval import bench


def test_controller_episodes_run_in_rounds_over_the_cases(monkeypatch):
    calls: list[tuple[str, int]] = []

    def fake_run(robot: str, controller: str, scenario: str, seed: int) -> dict[str, float]:
        calls.append((controller, seed))
        rtf = {"a": 1.0, "b": 2.0}[controller] + seed  # seeds 0, 1, 2: 1, 2, 3 and 2, 3, 4
        return {"solve_ms_median": 1.0, "real_time_factor": rtf, "success": 1.0}

    monkeypatch.setattr(bench, "_controller_run", fake_run)
    rows = bench.bench_controllers([("quadruped", "a", "flat"), ("quadruped", "b", "flat")], repeats=3)
    assert calls == [("a", 0), ("b", 0), ("a", 1), ("b", 1), ("a", 2), ("b", 2)]
    assert [(r["real_time_factor"], r["real_time_factor_low"], r["real_time_factor_high"]) for r in rows] == [
        (2.0, 1.0, 3.0), (3.0, 2.0, 4.0)]


def test_one_real_episode_gives_a_timed_row():
    row = bench.bench_controller("quadruped", "stand", "flat:vx=0,duration=0.2", repeats=1)
    assert row["success"] == 1.0
    assert row["real_time_factor"] > 0 and row["real_time_factor_low"] == row["real_time_factor_high"]
    assert row["act_ms_median"] > 0
    md = bench.controller_markdown([("quadruped", "stand", "flat:vx=0,duration=0.2", row)])
    assert f"({row['real_time_factor_low']:.1f}–{row['real_time_factor_high']:.1f})" in md
