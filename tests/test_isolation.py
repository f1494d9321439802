"""A controller given by import path runs in a process of its own and receives only what its labels
allow: searching its whole process (stack frames, the garbage collector) finds no MuJoCo MjData,
with one worker or two, and its episode is scored as any other."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from locobench.envs.robots import load_robot
from locobench.eval.runner import run_episode

SEARCHER = '''
    """Holds home by PD (no MjData of its own) and, at reset and at its first act(), searches its
    process for any MuJoCo MjData: up the call stack, and through every object the garbage
    collector tracks (and what their attributes and items hold). Writes what it found to `log`."""
    import gc
    import json
    import os
    import sys

    import mujoco
    import numpy as np
    from locobench.envs import JointCommand


    def _holds_data(obj, depth=0, seen=None):
        """Whether an MjData is reachable from obj through attributes and items (6 deep)."""
        seen = set() if seen is None else seen
        if isinstance(obj, mujoco.MjData):
            return True
        if depth >= 6 or id(obj) in seen or isinstance(obj, (str, bytes, int, float, type, np.ndarray)):
            return False
        seen.add(id(obj))
        try:
            if isinstance(obj, dict):
                children = list(obj.values())
            elif isinstance(obj, (list, tuple, set, frozenset)):
                children = list(obj)
            else:
                children = list(getattr(obj, "__dict__", {}).values())
        except Exception:
            return False
        return any(_holds_data(c, depth + 1, seen) for c in children)


    def search():
        in_frames = 0
        frame = sys._getframe()
        while frame is not None:
            in_frames += sum(_holds_data(v) for v in list(frame.f_locals.values()))
            frame = frame.f_back
        in_gc = sum(1 for o in gc.get_objects() if isinstance(o, mujoco.MjData) or
                    (isinstance(o, dict) and any(isinstance(v, mujoco.MjData) for v in list(o.values()))))
        return {"frames": in_frames, "gc": in_gc, "pid": os.getpid()}


    class Searcher:
        name = "searcher"
        control_dt = 0.02

        def __init__(self, spec, log=""):
            self.spec, self.log, self.calls = spec, log, 0
            self.stats = {"act_ms": [], "solve_ms": [], "solver_failures": 0}

        def _report(self, when):
            if self.log:
                with open(self.log, "a") as f:
                    f.write(json.dumps({"when": when, **search()}) + "\\n")

        def reset(self, spec, state):
            self._report("reset")

        def act(self, state, command):
            self.calls += 1
            if self.calls == 1:
                self._report("act")
            s = self.spec
            n = s.n_joints
            return JointCommand(s.q_home.copy(), np.zeros(n), np.asarray(s.kp, float), np.asarray(s.kd, float),
                                np.zeros(n))
'''


def _found(log: Path) -> list[dict]:
    return [json.loads(x) for x in log.read_text().splitlines()]


@pytest.mark.parametrize("workers", [1, 2])
def test_a_plugin_that_searches_its_process_finds_no_mjdata_and_is_scored_normally(tmp_path, plugin_package,
                                                                                   workers):
    root = plugin_package("spypkg", searcher=SEARCHER)
    log = tmp_path / "found.jsonl"
    out = tmp_path / "out"
    exe = Path(sys.executable).with_name("locobench")
    env = {**os.environ, "PYTHONPATH": str(root)}
    result = subprocess.run([str(exe), "eval", "--robot", "quadruped", "--controller",
                             f"spypkg.searcher:Searcher:log={log}", "--scenario", "flat:vx=0,duration=1",
                             "push:dv=0.1,dir=90,vx=0",
                             "--workers", str(workers), "--out", str(out), "--no-progress"],
                            capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, result.stderr
    found = _found(log)
    assert len(found) == 4 and len({f["pid"] for f in found}) == 2  # reset and act, each episode its own process
    assert all(f["frames"] == 0 and f["gc"] == 0 for f in found), found
    records = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert len(records) == 2
    for r in records:  # standing by PD passes standing still, and a small push while standing
        assert r["success"] and r["error"] is None and r["act_in"] == "plugin" and r["act_ms_p95"] > 0, r
        assert r["terrain_info"] == "map"


def test_the_same_search_in_the_runners_process_does_find_the_simulator(tmp_path, plugin_package):
    """What the isolation prevents: a controller object run in-process reaches the runner's MjData."""
    plugin_package("spypkg", searcher=SEARCHER)
    from spypkg.searcher import Searcher

    log = tmp_path / "found.jsonl"
    spec = load_robot("quadruped")
    record = run_episode(spec, Searcher(spec, log=str(log)), "flat:vx=0,duration=0.2", seed=0)
    assert record["error"] is None
    assert any(f["frames"] > 0 for f in _found(log))


SLEEPER = '''
    import time

    from locobench.controllers import make_controller


    class Sleeper:
        """stand, 15 ms per act()."""
        name = "sleeper"

        def __init__(self, spec):
            self.inner = make_controller("stand", spec)
            self.control_dt, self.stats = self.inner.control_dt, self.inner.stats

        def reset(self, spec, state):
            self.inner.reset(spec, state)

        def act(self, state, command):
            time.sleep(0.015)
            return self.inner.act(state, command)
'''


def test_realtime_timing_uses_the_act_time_measured_in_the_plugins_process(plugin_package):
    plugin_package("sleeppkg", sleeper=SLEEPER)
    record = run_episode("quadruped", "sleeppkg.sleeper:Sleeper", "flat:vx=0,duration=0.5,vary=0", seed=0,
                         timing="realtime")
    assert record["error"] is None and record["act_in"] == "plugin"
    assert record["act_ms_mean"] >= 15.0 and record["command_delay_ms_mean"] >= 16.0  # 15 ms -> 8 physics steps
