"""The CLI as a user meets it: bad values are one line naming them, errored episodes make `eval` exit
non-zero and run again on a rerun, and controllers from other packages plug in by import path."""

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from locobench.eval.cli import main

QUICK = ["--robot", "quadruped", "--controller", "stand", "--scenario", "flat:vx=0,duration=0.1", "--no-progress"]


def _one_line_error(capsys, argv: list[str], needle: str) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err, err
    assert len(err.splitlines()) == 1 and "Traceback" not in err, err
    return err


def test_a_broken_controller_option_fails_before_any_episode(tmp_path, capsys):
    out = tmp_path / "out"
    err = _one_line_error(capsys, ["eval", *QUICK, "--controller", "convex_mpc:horizon=-3", "--out", str(out)],
                          "horizon")
    assert "got -3" in err and "[1, 200]" in err
    assert not (out / "results.jsonl").exists()


@pytest.mark.parametrize("args,needle", [
    (["--controller", "convex_mpc:mu=-1"], "mu must be a number in (0, 2], got -1"),
    (["--scenario", "terrain:type=low_friction,mu=-1"], "mu=-1"),
    (["--scenario", "flat:vx=50"], "vx=50 is outside the quadruped's command limits [-1.5, 3] m/s"),
    (["--scenario", "push:dv=0.5,vx=50"], "vx=50"),
    (["--scenario", "terrain:type=stairs_up,rise=5"], "rise=5 is outside"),
    (["--scenario", "push:dv=-1"], "dv=-1"),
    (["--scenario", "flat:vx=0.5,vx=1"], "option 'vx' given twice"),
    (["--controller", "convex_mpc:horizon=4,horizon=5"], "option 'horizon' given twice"),
    (["--controller", "convex_mpc:horizon=2.5"], "horizon must be a whole number"),
    (["--controller", "lip_dcm:step_time=-0.3"], "step_time"),
    (["--workers", "0"], "--workers must be >= 1, got 0"),
    (["--episodes", "0"], "--episodes must be >= 1"),
    (["--robot", "dog"], "unknown robot 'dog'"),
    (["--controller", "no_such_package.walkers:Walker"], "cannot import controller module 'no_such_package.walkers'"),
])
def test_bad_values_are_one_line_errors(tmp_path, capsys, args, needle):
    _one_line_error(capsys, ["eval", *QUICK, "--out", str(tmp_path / "out"), *args], needle)


@pytest.mark.parametrize("args,needle", [
    (["--seed", "-1"], "--seed must be >= 0, got -1"),
    (["--out", ""], "--out must name a directory"),
    (["--out", "  "], "--out must name a directory"),
    (["--preset", "full", "--scenario", "flat:vx=0.5"], "--preset full fixes --scenario"),
    (["--preset", "quick", "--episodes", "3"], "--preset quick fixes --episodes"),
    (["--backend", "ray", "--workers", "2"], "--workers applies to the local backend"),
    (["--max-seeds", "0", "--episodes", "2"], "--max-seeds must be >= --episodes"),
    (["--budget", "0"], "--budget must be >= 1"),
    (["--budget", "100"], "give --max-seeds too"),
])
def test_cli_defects_are_one_line_errors_before_any_episode(tmp_path, capsys, args, needle):
    out = args[args.index("--out") + 1] if "--out" in args else str(tmp_path / "out")
    rest = [a for i, a in enumerate(args) if a != "--out" and (i == 0 or args[i - 1] != "--out")]
    argv = ["eval", *QUICK, "--out", out, *rest]
    if "--preset" in args:
        argv = ["eval", "--robot", "quadruped", "--controller", "stand", "--no-progress", "--out", out, *rest]
    _one_line_error(capsys, argv, needle)
    assert not (tmp_path / "out" / "results.jsonl").exists() and not Path("results.jsonl").exists()


PLAIN = '''
    """A plug-in with typed options: `n=3` in a controller string must arrive as the int 3."""
    from locobench.controllers import make_controller


    class Typed:
        name = "typed"

        def __init__(self, spec, n: int = 1, gain: float = 1.0, steps=2):
            assert type(n) is int and type(steps) is int and type(gain) is float, (n, steps, gain)
            self.inner = make_controller("stand", spec)
            self.control_dt, self.stats = self.inner.control_dt, self.inner.stats

        def reset(self, spec, state):
            self.inner.reset(spec, state)

        def act(self, state, command):
            return self.inner.act(state, command)
'''


def test_a_plugin_factory_gets_its_options_as_its_signature_types(tmp_path, monkeypatch, capsys):
    from locobench.controllers import make_controller

    monkeypatch.syspath_prepend(str(_package(tmp_path / "src", typed=PLAIN)))
    ctrl = make_controller("mypkg.typed:Typed:n=3,gain=2,steps=4", "quadruped")
    assert ctrl.name == "typed"
    with pytest.raises(ValueError, match="option n=2.5 must be a whole number"):
        make_controller("mypkg.typed:Typed:n=2.5", "quadruped")


def test_env_reward_and_observation_options_take_dicts_and_name_bad_fields():
    import gymnasium as gym
    import locobench.envs  # noqa: F401

    env = gym.make("locobench/QuadrupedFlat-v0", reward={"tracking_lin_vel": 2.0}, observation={"clip": 50.0})
    env.reset(seed=0)
    assert env.unwrapped.config.reward.tracking_lin_vel == 2.0 and env.unwrapped.config.observation.clip == 50.0
    with pytest.raises(ValueError, match="RewardConfig: unknown field.*'lin_vel'"):
        gym.make("locobench/QuadrupedFlat-v0", reward={"lin_vel": 1.0})


def test_out_naming_a_file_is_refused(tmp_path, capsys):
    path = tmp_path / "results.txt"
    path.write_text("keep me")
    _one_line_error(capsys, ["eval", *QUICK, "--out", str(path)], f"--out {path} is a file")
    assert path.read_text() == "keep me"


def test_bench_names_an_unknown_robot_like_eval(capsys):
    err = _one_line_error(capsys, ["bench", "--robot", "dog"], "unknown robot 'dog'")
    assert "expected one of: quadruped, biped" in err


def test_version(capsys):
    from importlib.metadata import version

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0 and capsys.readouterr().out.strip() == f"locobench {version('locobench')}"


def test_results_lines_of_the_wrong_shape_are_skipped_and_counted(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.jsonl").write_text('[1, 2]\n{"robot": "quadruped"}\n"text"\n')
    assert main(["eval", *QUICK, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert f"{out / 'results.jsonl'}: skipped 3 line(s)" in err and "line 1, 2, 3" in err
    assert len([x for x in (out / "results.jsonl").read_text().splitlines() if '"success"' in x]) == 1


FLAKY = '''
    """A stand controller that raises mid-episode while a marker file exists."""
    import os

    from locobench.controllers import make_controller


    class Flaky:
        name = "flaky"

        def __init__(self, spec, marker="", after_s=0.2):
            self.inner = make_controller("stand", spec)
            self.control_dt, self.stats = self.inner.control_dt, self.inner.stats
            self.marker, self.after_s = marker, after_s

        def reset(self, spec, state):
            self.inner.reset(spec, state)

        def act(self, state, command):
            if state.time > self.after_s and os.path.exists(self.marker):
                raise RuntimeError("the flaky controller broke")
            return self.inner.act(state, command)
'''

WIGGLE = '''
    """Holds home with a small joint wiggle; logs the worker process that built it."""
    import os

    import numpy as np
    from locobench.controllers import make_controller
    from locobench.envs import JointCommand


    class Wiggle:
        name = "wiggle"
        control_dt = 0.02

        def __init__(self, spec, amp=0.05, log=""):
            self.stand = make_controller("stand", spec)
            self.stats = self.stand.stats
            self.amp = amp
            if log:
                with open(os.path.join(log, str(os.getpid())), "a") as f:
                    f.write("built\\n")

        def reset(self, spec, state):
            self.stand.reset(spec, state)

        def act(self, state, command):
            base = self.stand.act(state, command)
            q = base.q_des + self.amp * np.sin(8.0 * state.time)
            return JointCommand(q, base.dq_des, base.kp, base.kd, base.tau_ff)
'''


def _package(root: Path, **modules: str) -> Path:
    pkg = root / "mypkg"
    pkg.mkdir(parents=True, exist_ok=True)
    (pkg / "__init__.py").write_text("")
    for name, text in modules.items():
        (pkg / f"{name}.py").write_text(textwrap.dedent(text))
    return root


def _cli(args: list[str], pythonpath: Path) -> subprocess.CompletedProcess:
    exe = Path(sys.executable).with_name("locobench")
    env = {**os.environ, "PYTHONPATH": str(pythonpath)}
    return subprocess.run([str(exe), *args], capture_output=True, text=True, env=env, timeout=600)


def test_an_errored_episode_exits_non_zero_and_runs_again_on_a_rerun(tmp_path):
    root = _package(tmp_path / "src", flaky=FLAKY)
    marker = tmp_path / "broken"
    marker.write_text("")
    out = tmp_path / "out"
    args = ["eval", "--robot", "quadruped", "--controller", f"mypkg.flaky:Flaky:marker={marker}", "stand",
            "--scenario", "flat:vx=0,duration=0.5", "--out", str(out), "--no-progress"]
    first = _cli(args, root)
    assert first.returncode == 1, first.stderr
    assert "1 of 2 episodes ended in an error" in first.stderr and "the flaky controller broke" in first.stderr
    marker.unlink()  # the cause removed
    second = _cli(args, root)
    assert second.returncode == 0, second.stderr
    records = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    flaky = [r for r in records if r["controller"].startswith("mypkg.flaky")]
    assert [bool(r["error"]) for r in flaky] == [True, False]  # the errored episode ran again
    assert len([r for r in records if r["controller"] == "stand"]) == 1  # the finished one did not
    assert "| 100 [" in (out / "summary.md").read_text().split("mypkg.flaky")[1].splitlines()[0]


def test_a_controller_from_another_package_runs_in_both_workers(tmp_path):
    root = _package(tmp_path / "src", wiggle=WIGGLE)
    log = tmp_path / "pids"
    log.mkdir()
    out = tmp_path / "out"
    result = _cli(["eval", "--robot", "quadruped", "biped", "--controller", f"mypkg.wiggle:Wiggle:amp=0.02,log={log}",
                   "--scenario", "flat:vx=0,duration=1", "flat:vx=0,duration=0.5", "--episodes", "2",
                   "--workers", "2", "--out", str(out), "--no-progress"], root)
    assert result.returncode == 0, result.stderr
    records = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert len(records) == 8 and all(r["success"] and r["error"] is None for r in records)
    assert {r["controller_options"]["amp"] for r in records} == {0.02}
    assert all(len(r["code"]["source"]) == 16 for r in records)  # its module's source too: an edit reruns
    assert all(r["act_in"] == "plugin" for r in records)  # timed in the plug-in's own process
    builders = {p.name: p.read_text().count("built") for p in log.iterdir()}
    # the CLI process built it once per robot (its up-front check), then each episode's own process
    assert len(builders) == 1 + 8 and sum(builders.values()) == 2 + 8, builders


def test_run_sweep_takes_an_import_path(tmp_path, monkeypatch):
    from locobench.eval.episode import EpisodeSpec
    from locobench.eval.sweep import run_sweep

    monkeypatch.syspath_prepend(str(_package(tmp_path / "src", wiggle=WIGGLE)))
    monkeypatch.setenv("PYTHONPATH", str(tmp_path / "src"))
    jobs = [EpisodeSpec("biped", "mypkg.wiggle:Wiggle:amp=0.02", "flat:vx=0,duration=0.5", seed=s) for s in (0, 1)]
    records = run_sweep(jobs, tmp_path / "out", workers=2, progress=False)
    assert [r["success"] for r in records] == [True, True]
    with pytest.raises(ValueError, match="workers"):
        run_sweep(jobs, tmp_path / "out", workers=0)


def test_options_from_python_accept_numpy_numbers_and_paths(tmp_path):
    import numpy as np
    from locobench.controllers import make_controller
    from locobench.controllers.ppo import PolicyNetwork, save_policy

    ctrl = make_controller("convex_mpc", "quadruped", horizon=np.int64(12), mu=np.float32(0.5), see_terrain=np.bool_(0))
    assert (ctrl.planner.config.horizon, ctrl.config.see_terrain) == (12, False)
    assert type(ctrl.planner.config.horizon) is int
    policy = tmp_path / "p.pt"
    save_policy(policy, PolicyNetwork(47, 12, [8]), {"robot": "biped", "control_dt": 0.02, "action_scale": 0.5,
                                                     "gait_clock": {"period": 0.8, "offsets": [0.0, 0.5],
                                                                    "duty": 0.6}})
    assert make_controller("ppo", "biped", policy=policy).control_dt == 0.02  # a Path, not only a str
    with pytest.raises(ValueError, match="stand: kp_scale must be a number in"):
        make_controller("stand:kp_scale=nan", "biped")


def test_unknown_and_broken_controllers_are_named(tmp_path, monkeypatch):
    from locobench.controllers import make_controller

    with pytest.raises(ValueError, match="unknown controller 'ilqr'; available: .*ilqg"):
        make_controller("ilqr:horizon=10", "quadruped")
    broken = tmp_path / "src" / "brokenpkg"
    broken.mkdir(parents=True)
    (broken / "__init__.py").write_text("def Walker(spec):\n    return None\n\n\nraise NameError('boom at import')\n")
    monkeypatch.syspath_prepend(str(tmp_path / "src"))
    with pytest.raises(ValueError, match="importing controller module 'brokenpkg' failed: NameError: boom"):
        make_controller("brokenpkg:Walker", "quadruped")
