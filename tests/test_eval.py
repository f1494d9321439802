"""`locobench eval`: results.jsonl with every DESIGN.md field, summaries, resume, scenario rules."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from locobench.envs import load_robot
from locobench.eval.cli import main
from locobench.eval.runner import run_episode
from locobench.eval.scenarios import parse_scenario

REQUIRED = ["robot", "controller", "scenario", "params", "seed", "success", "fell", "fall_time_s", "duration_s",
            "distance_m", "vel_rmse", "yaw_rate_rmse", "cost_of_transport", "act_ms_mean", "act_ms_p95",
            "solve_ms_mean", "solve_ms_p95", "solve_ms_max", "solver_failures", "state_source", "wall_s",
            "locobench_version"]


def _records(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]


def test_cli_eval_stand_flat_both_robots(tmp_path):
    exe = Path(sys.executable).with_name("locobench")
    cmd = [str(exe), "eval", "--robot", "quadruped", "biped", "--controller", "stand", "--scenario", "flat:vx=0",
           "--episodes", "1", "--out", str(tmp_path)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
    records = _records(tmp_path)
    assert sorted(r["robot"] for r in records) == ["biped", "quadruped"]
    for r in records:
        assert [k for k in REQUIRED if k not in r] == []
        assert r["success"] is True and r["fell"] is False and r["fall_time_s"] is None
        assert r["duration_s"] == pytest.approx(20.0)
        assert r["state_source"] == "true" and r["params"] == {"vx": 0.0, "vy": 0.0, "yaw": 0.0, "duration": 20.0,
                                                                        "vary": 1.0}
        assert r["act_ms_p95"] > 0 and r["solve_ms_p95"] is None  # stand has no solver
    assert (tmp_path / "summary.csv").exists()
    table = (tmp_path / "summary.md").read_text()
    assert "| stand (blind) | 100 [21–100] n=1, v 0.00, rms 0.00 |" in table and "### biped" in table
    assert "| stand (blind) |" in proc.stdout  # the table is printed


def test_resume_skips_finished_episodes(tmp_path):
    args = ["eval", "--robot", "quadruped", "--controller", "stand", "--scenario", "flat:vx=0,duration=1",
            "flat:vx=0.2,duration=1", "--episodes", "2", "--out", str(tmp_path), "--no-progress"]
    assert main(args) == 0
    first = _records(tmp_path)
    assert len(first) == 4
    # an interrupted run: drop the last line and cut the one before in half
    lines = (tmp_path / "results.jsonl").read_text().splitlines()
    (tmp_path / "results.jsonl").write_text("\n".join(lines[:2]) + "\n" + lines[2][:40])
    assert main(args) == 0
    again = [json.loads(x) for x in (tmp_path / "results.jsonl").read_text().splitlines() if x.endswith("}")]
    keys = [(r["scenario"], r["seed"]) for r in again]
    assert len(keys) == len(set(keys)) == 4
    assert [r["wall_s"] for r in again[:2]] == [r["wall_s"] for r in first[:2]]  # not rerun


def test_a_retrained_policy_at_the_same_path_is_evaluated_again(tmp_path):
    import torch
    from locobench.controllers.ppo import PolicyNetwork, save_policy

    policy = tmp_path / "p.pt"
    meta = {"robot": "quadruped", "control_dt": 0.02, "action_scale": 0.5}
    torch.manual_seed(0)
    save_policy(policy, PolicyNetwork(45, 12, [8], "elu"), meta)
    args = ["eval", "--robot", "quadruped", "--controller", f"ppo:policy={policy}", "--scenario",
            "flat:vx=0,duration=0.2", "--out", str(tmp_path / "out"), "--no-progress"]
    assert main(args) == 0
    assert main(args) == 0  # same file: resumed, nothing rerun
    assert len(_records(tmp_path / "out")) == 1
    save_policy(policy, PolicyNetwork(45, 12, [16], "elu"), meta)  # retrained, same path
    assert main(args) == 0
    records = _records(tmp_path / "out")
    assert len(records) == 2 and records[0]["code"]["policy"] != records[1]["code"]["policy"]
    assert records[0]["code"]["source"] == records[1]["code"]["source"]


def test_parallel_workers_give_the_same_records(tmp_path):
    base = ["eval", "--robot", "biped", "--controller", "stand", "--scenario", "push:dv=0.1,dir=90",
            "flat:vx=0,duration=1", "--no-progress"]
    assert main(base + ["--out", str(tmp_path / "a")]) == 0
    assert main(base + ["--out", str(tmp_path / "b"), "--workers", "2"]) == 0
    strip = ("wall_s", "act_ms", "solve_ms", "solve_tick_act_ms", "command_delay_ms")  # wall-clock timings
    a = sorted((_records(tmp_path / "a")), key=lambda r: r["scenario"])
    b = sorted((_records(tmp_path / "b")), key=lambda r: r["scenario"])
    assert [{k: v for k, v in r.items() if not k.startswith(strip)} for r in a] == \
           [{k: v for k, v in r.items() if not k.startswith(strip)} for r in b]


def test_push_scenario_defaults_and_impulse():
    quad, biped = load_robot("quadruped"), load_robot("biped")
    s = parse_scenario("push:dv=0.5,dir=90", quad)
    assert s.params == {"dv": 0.5, "dir": 90.0, "vx": 0.3, "t": 2.0, "dur": 0.1, "vary": 1.0}
    assert s.duration_s == pytest.approx(2.0 + 4 * 0.5 + 0.1 + 4.0)  # the latest push (four trot cycles late) + 4 s
    assert parse_scenario("push:dv=0.5,vary=0", quad).duration_s == pytest.approx(2.0 + 0.1 + 4.0)
    assert parse_scenario("push:dv=0.5", biped).params["vx"] == 0.2
    r = run_episode("quadruped", "stand", "push:dv=0.2,dir=180,vx=0", seed=0)
    assert r["success"] and r["impulse_Ns"] == pytest.approx(quad.total_mass * 0.2)
    assert 0 <= r["duration_s"] - (r["push_start_s"][0] + 0.1 + 4.0) < 0.02  # 4 s after the push (a control step)
    assert r["recovery_time_s"] is not None and r["recovery_time_s"] < 4.0
    # standing still under a walking command survives the push but does not resume tracking
    r = run_episode("quadruped", "stand", "push:dv=0.2,dir=180", seed=0)
    assert not r["success"] and not r["fell"] and r["failure"].startswith("velocity error")
    assert r["recovery_time_s"] is None


def test_terrain_scenario_needs_to_reach_the_goal():
    """Standing still on terrain is not a success: the patch must be crossed."""
    spec = load_robot("quadruped")
    s = parse_scenario("terrain:type=stairs_up,level=1", spec)
    assert s.params["rise"] == pytest.approx(0.05) and s.params["vx"] == 0.4
    assert s.duration_s == pytest.approx(2 * s.goal_x / 0.4 + 5.0)
    r = run_episode("quadruped", "stand", "terrain:type=rough,amp=0.02", seed=0)
    assert r["success"] is False and r["fell"] is False and r["reached_goal"] is False


def test_a_crashing_controller_is_a_recorded_failure():
    class Broken:
        name = "broken"
        control_dt = 0.02

        def __init__(self):
            from locobench.controllers.base import ControllerStats

            self.stats = ControllerStats()

        def reset(self, spec, state):
            pass

        def act(self, state, command):
            raise RuntimeError("solver exploded")

    r = run_episode("quadruped", Broken(), "flat:vx=0,duration=1")
    assert r["success"] is False and "solver exploded" in r["error"]


def test_success_when_the_control_period_does_not_divide_the_duration():
    r = run_episode("quadruped", "stand:control_dt=0.046", "flat:vx=0,duration=1", seed=0)
    assert r["success"] and r["duration_s"] >= 1.0


def test_mechanical_energy_sums_each_joints_absolute_power():
    from locobench.envs import LocomotionEnv

    env = LocomotionEnv(robot="quadruped", action_mode="motor", control_dt=0.002, measure_energy=True)
    env.reset(seed=0)
    spec, d = env.robot, env.data
    rng = np.random.default_rng(0)
    expected = 0.0
    for _ in range(100):
        cmd = np.concatenate([spec.q_home + rng.uniform(-0.3, 0.3, 12), np.zeros(12), np.full(12, 30.0),
                              np.full(12, 0.5), np.zeros(12)])
        env.step(cmd)
        expected += np.abs(d.actuator_force[spec.actuator_idx] * d.qvel[spec.dof_idx]).sum() * 0.002
    assert env.mechanical_energy == pytest.approx(expected, rel=1e-12)
    assert expected > 0


def test_a_controller_with_plain_dict_stats_is_scored():
    """DESIGN.md's protocol says `stats: dict`; the runner accepts that form too."""
    from locobench.controllers import make_controller

    class DictStats:
        name, control_dt = "dict_stats", 0.02

        def __init__(self):
            self.inner = make_controller("stand", "quadruped")
            self.stats = {"act_ms": [], "solve_ms": [], "solver_failures": 0}

        def reset(self, spec, state):
            self.inner.reset(spec, state)

        def act(self, state, command):
            self.stats["act_ms"].append(0.5)
            return self.inner.act(state, command)

    r = run_episode("quadruped", DictStats(), "flat:vx=0,duration=1")
    assert r["success"] and r["act_ms_p95"] == pytest.approx(0.5) and r["solve_ms_p95"] is None


def test_run_json_says_what_reproduces_a_run_and_what_it_cost(tmp_path):
    out = tmp_path / "out"
    args = ["eval", "--robot", "quadruped", "--controller", "stand", "--scenario", "flat:vx=0,duration=0.5",
            "--episodes", "2", "--out", str(out), "--no-progress"]
    assert main(args) == 0 and main(args) == 0  # a second sitting into the same directory
    runs = json.loads((out / "run.json").read_text())
    assert len(runs) == 2 and all(r["status"] == "finished" and r["wall_s"] >= 0 for r in runs)
    assert runs[0]["command"] == "locobench " + " ".join(args) and runs[0]["seeds"] == [0, 1]
    assert runs[0]["libraries"]["mujoco"] and runs[0]["machine"]["cores"] >= 1
    assert "locobench eval" in (out / "report.html").read_text()  # the report prints the commands


def test_a_killed_eval_records_its_sitting_as_interrupted(tmp_path):
    import signal
    import time

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "locobench.eval.cli", "eval", "--robot", "quadruped", "--controller", "stand",
           "--scenario", "flat:vx=0,duration=120", "--out", str(out), "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (out / "run.json").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.0)  # inside the episode
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 130
    err = proc.stderr.read()
    assert "locobench eval: interrupted (signal 15)" in err and "Traceback" not in err, err
    run = json.loads((out / "run.json").read_text())[-1]
    assert run["status"] == "interrupted" and run["wall_s"] >= 1.0


def test_ctrl_c_in_any_command_is_one_line_and_exit_130(tmp_path, monkeypatch, capsys):
    from locobench.eval import cli

    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "_report", interrupted)
    assert cli.main(["report", str(tmp_path)]) == 130
    assert capsys.readouterr().err.strip() == "locobench report: interrupted (Ctrl-C)"


def test_report_leaves_out_records_of_another_protocol(tmp_path, capsys):
    from locobench.eval.episode import EpisodeSpec
    from locobench.eval.runner import failed_record

    old = {**failed_record(EpisodeSpec("quadruped", "stand", "flat:vx=0", 0), None), "success": True}
    del old["protocol"]  # written before the protocol had a version
    new = {**failed_record(EpisodeSpec("quadruped", "stand", "flat:vx=0", 1), None), "success": False}
    (tmp_path / "results.jsonl").write_text(json.dumps(old) + "\n" + json.dumps(new) + "\n")
    assert main(["report", str(tmp_path)]) == 0
    assert "left out 1 record" in capsys.readouterr().err
    assert "| stand (map) | 0 [0–79] n=1" in (tmp_path / "summary.md").read_text()


def test_a_walking_case_too_short_to_judge_fails_and_a_push_is_judged_on_its_last_two_cycles():
    r = run_episode("quadruped", "stand", "flat:vx=1.0,duration=0.8", seed=0)
    assert not r["success"] and r["failure"].startswith("too short to judge")
    from locobench.eval.metrics import EpisodeTrace, TrackingRule

    trace, cycle = EpisodeTrace(), 0.5
    for k in range(300):  # 6 s at 50 Hz, walking at the command, but 0.4 m/s off in the third-to-last cycle
        t = 0.02 * (k + 1)
        off = 0.4 if 6.0 - 3 * cycle < t <= 6.0 - 2 * cycle else 0.0
        trace.add(t, np.array([0.3, 0.0, 0.0]), np.array([0.3 + off, 0.0]), 0.0)
    assert TrackingRule().resume_error(trace, cycle) == pytest.approx(0.0, abs=1e-9)
    assert TrackingRule().resume_failure(trace, cycle) is None
    # within the bound again once the trailing cycle holds less than a quarter of the bad one: 5.375 s
    assert trace.recovery_time(4.0, cycle, 0.1) == pytest.approx(5.38 - 4.0)
