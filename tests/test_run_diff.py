"""`locobench diff`: which thresholds and success rates moved between two runs, by their intervals."""

import csv

from locobench.eval.cli import main
from locobench.eval.report import FAMILY_FIELDS, SUMMARY_FIELDS

ROW = {"robot": "quadruped", "controller": "nmpc", "terrain_info": "map", "timing": "sync"}


def _run(directory, thresholds: dict[str, tuple[float, float, float]], success: dict[str, tuple[float, float, float]]):
    """A run directory as `locobench report` leaves it: families.csv and summary.csv."""
    directory.mkdir()
    with (directory / "families.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FAMILY_FIELDS, extrasaction="ignore")
        writer.writeheader()
        for axis, (value, low, high) in thresholds.items():
            writer.writerow({**ROW, "kind": "push_sweep", "family": "push_sweep", "axis": axis, "unit": "m/s",
                             "value": value, "low": low, "high": high, "floor": False, "ceiling": False,
                             "complete": True})
    with (directory / "summary.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=SUMMARY_FIELDS, extrasaction="ignore")
        writer.writeheader()
        for scenario, (rate, low, high) in success.items():
            writer.writerow({**ROW, "scenario": scenario, "episodes": 5, "success_rate": rate, "success_low": low,
                             "success_high": high})
    return directory


def test_a_cell_moves_only_when_its_intervals_do_not_overlap(tmp_path, capsys):
    old = _run(tmp_path / "old", {"dir=0": (1.0, 0.9, 1.1), "dir=90": (1.0, 0.9, 1.1), "dir=180": (1.0, 0.9, 1.1),
                                  "dir=270": (0.5, 0.4, 0.6), "gone": (1.0, 0.9, 1.1)},
               {"flat:vx=0": (1.0, 0.57, 1.0)})
    new = _run(tmp_path / "new", {"dir=0": (1.5, 1.3, 1.6), "dir=90": (0.6, 0.5, 0.8), "dir=180": (1.05, 0.95, 1.2),
                                  "dir=270": (0.5, 0.4, 0.6), "added": (2.0, 1.9, 2.1)},
               {"flat:vx=0": (0.0, 0.0, 0.43)})
    assert main(["diff", str(old), str(new), "--out", str(tmp_path / "diff.md")]) == 0
    out = capsys.readouterr().out
    moved = {line.split("|")[3].strip(): line.split("|")[6].strip() for line in out.splitlines()
             if line.startswith("| quadruped")}
    assert moved == {"`push_sweep` dir=0": "up", "`push_sweep` dir=90": "down", "`push_sweep` dir=180": "within",
                     "`push_sweep` dir=270": "same", "`push_sweep` gone": "gone", "`push_sweep` added": "new",
                     "`flat:vx=0` success": "down"}
    assert "1 [0.9–1.1] m/s | 1.5 [1.3–1.6] m/s | up" in out
    assert out.strip().endswith("1 up, 2 down, 1 within, 1 same, 1 new, 1 gone")
    assert (tmp_path / "diff.md").read_text() == out
    assert main(["diff", str(old), str(new), "--changed-only"]) == 0
    assert "within" not in capsys.readouterr().out.split("\n\n")[0]


def test_a_run_without_its_report_is_a_one_line_error(tmp_path, capsys):
    (tmp_path / "bare").mkdir()
    assert main(["diff", str(tmp_path / "bare"), str(tmp_path / "bare")]) == 2
    err = capsys.readouterr().err.strip()
    assert "run `locobench report" in err and len(err.splitlines()) == 1


def test_bounds_read_as_the_report_writes_them_and_empty_cells_are_absent():
    from locobench.eval.run_diff import Cell, _runs_up, verdict

    nan = float("nan")
    assert _runs_up("0.25:5/5 0.5:0/5") and not _runs_up("1:0/5 0.8:0/5")
    assert Cell(0.1, 0.0, 0.25, "m/s", "floor").text() == "< 0.25 m/s"  # failed at the first level
    assert Cell(2.0, 1.75, 9.0, "m/s", "ceiling").text() == "> 1.75 m/s"  # passed the last level
    assert Cell(0.9, 0.6, 1.0, "mu", "floor", up=False).text() == "> 0.6 mu"  # friction runs down
    assert Cell(1.0, 0.0, 2.0, "m/s", "both").text() == "? (no level decides)"
    assert Cell(1.0, 0.9, 1.1, complete=False).text() == "1 [0.9–1.1] …"
    assert verdict(Cell(nan, nan, nan), Cell(nan, nan, nan)) == "same"
    assert verdict(Cell(nan, nan, nan), Cell(1.0, 0.9, 1.1)) == "new"
    assert verdict(Cell(1.0, 0.9, 1.1), Cell(nan, nan, nan)) == "gone"
