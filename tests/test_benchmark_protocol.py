"""The benchmark's protocol: what a seed varies, what success means, what a controller may read,
when its command acts, and what a dying worker costs."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import mujoco
import numpy as np
import pytest
from locobench.envs.locomotion_env import LocomotionEnv
from locobench.envs.robots import load_robot
from locobench.eval.episode import EpisodeSpec
from locobench.eval.runner import run_episode
from locobench.eval.sweep import run_sweep

TIMINGS = ("wall_s", "act_ms", "solve_ms", "solve_tick_act_ms", "command_delay_ms")  # wall-clock: differ by run


def _without_timings(record: dict) -> dict:
    return {k: v for k, v in record.items() if not k.startswith(TIMINGS)}


def test_seeds_push_at_different_times_and_a_repeated_seed_repeats():
    scenario = "push:dv=0.3,dir=90,vx=0"
    records = [run_episode("quadruped", "stand", scenario, seed=s) for s in (0, 1, 2)]
    starts = [r["push_start_s"][0] for r in records]
    assert len(set(starts)) == 3 and all(2.0 <= t <= 4.0 for t in starts)  # within four trot cycles after 2 s
    phases = [((t - 2.0) % 0.5) / 0.5 for t in starts]  # seeds 0, 1, 2: strata 0, 4, 2 of the cycle's eight
    assert all(k / 8 <= phase < (k + 1) / 8 for k, phase in zip((0, 4, 2), phases, strict=True)), phases
    from locobench.eval.scenarios import push_stratum

    assert sorted(push_stratum(k) for k in range(8)) == list(range(8))  # eight seeds: every eighth once
    assert len({r["friction"] for r in records}) == 3 and len({r["command_start_s"] for r in records}) == 3
    assert len({round(r["distance_m"], 9) for r in records}) == 3  # three different episodes
    again = run_episode("quadruped", "stand", scenario, seed=1)
    assert _without_timings(again) == _without_timings(records[1])
    fixed = [run_episode("quadruped", "stand", scenario + ",vary=0", seed=s) for s in (0, 1)]
    assert fixed[0]["push_start_s"] == fixed[1]["push_start_s"] == [2.0]
    # ... and the joints start off home by up to 0.02 rad, differently per seed, with no foot in the ground
    from locobench.eval.scenarios import parse_scenario

    spec = load_robot("quadruped")
    starts = []
    for seed in (0, 1):
        env = LocomotionEnv(robot=spec, action_mode="motor", **parse_scenario(scenario, spec).env_kwargs)
        env.reset(seed=seed)
        starts.append(env.robot_state().q)
        assert env.data.ncon == 0 or env.data.contact.dist[: env.data.ncon].min() >= -1e-9
    assert 0 < np.abs(starts[0] - spec.q_home).max() <= 0.02 and not np.allclose(starts[0], starts[1])


def test_standing_still_does_not_pass_a_walking_case_and_walking_does():
    stand = run_episode("quadruped", "stand", "flat:vx=0.5,duration=6", seed=0)
    assert not stand["fell"] and not stand["success"]
    assert stand["failure"].startswith("progress") and abs(stand["progress"]) < 0.05
    walk = run_episode("quadruped", "convex_mpc", "flat:vx=0.5,duration=6", seed=0)
    assert walk["success"] and walk["progress"] >= 0.9 and walk["vel_rmse_cycle"] <= 0.15, walk
    assert walk["achieved"][0] == pytest.approx(0.5 * walk["progress"], rel=0.05)


class ScaledCommand:
    """A plug-in that hands a controller 72 % of the command: it walks, but not at the speed asked."""

    def __init__(self, spec, inner: str = "convex_mpc", scale: float = 0.72):
        from locobench.controllers.registry import make_controller

        self.inner = make_controller(inner, spec)
        self.scale = scale
        self.name, self.control_dt, self.stats = f"scaled {inner}", self.inner.control_dt, self.inner.stats

    def reset(self, spec, state):
        self.inner.reset(spec, state)

    def act(self, state, command):
        from locobench.envs.types import Command

        return self.inner.act(state, Command(self.scale * command.vx, self.scale * command.vy,
                                             self.scale * command.yaw_rate))


@pytest.mark.parametrize("vx", [0.5, 0.8, 1.0, 1.5])
def test_a_controller_walking_at_72_percent_of_the_command_fails_and_the_controller_itself_passes(vx):
    spec = load_robot("quadruped")
    scenario = f"flat:vx={vx:g},duration=8"
    scaled = run_episode(spec, ScaledCommand(spec), scenario, seed=0)
    assert not scaled["success"]
    plain = run_episode(spec, "convex_mpc", scenario, seed=0)
    if plain["success"]:  # where the controller itself tracks, the scaled one walks, and fails on its speed
        assert not scaled["fell"] and scaled["failure"].startswith("progress"), scaled
        assert scaled["progress"] < 0.8 and scaled["achieved"][0] < 0.8 * vx
    else:  # convex_mpc's forward threshold is about 1.1 m/s
        assert vx > 1.0, plain


def _arrays_reachable(obj: object, seen: set[int] | None = None, depth: int = 0) -> list[np.ndarray]:
    """Every numpy array reachable from obj through fields, attributes, containers, bound methods
    and closures: what a controller could dig out of what it is handed."""
    seen = set() if seen is None else seen
    if id(obj) in seen or depth > 6 or isinstance(obj, (str, bytes, int, float, bool, type(None))):
        return []
    seen.add(id(obj))
    if isinstance(obj, np.ndarray):
        return [obj]
    children: list[object] = []
    if isinstance(obj, dict):
        children = list(obj.values())
    elif isinstance(obj, (list, tuple, set)):
        children = list(obj)
    else:
        if hasattr(obj, "__self__"):  # a bound method: its object
            children.append(obj.__self__)
        if getattr(obj, "__closure__", None):
            children += [c.cell_contents for c in obj.__closure__]
        if dataclasses.is_dataclass(obj):
            children += [getattr(obj, f.name) for f in dataclasses.fields(obj)]
        children += list(getattr(obj, "__dict__", {}).values())
    return [a for c in children for a in _arrays_reachable(c, seen, depth + 1)]


def test_nothing_a_controller_receives_reaches_the_hidden_step():
    env = LocomotionEnv(robot="quadruped", task="terrain", action_mode="motor",
                        terrain={"type": "hidden_step", "size": 0.05})
    env.reset(seed=0)
    hidden = env.terrain.boxes[env.terrain.box_hidden]
    assert len(hidden) and hidden[:, 5].max() == pytest.approx(0.05)
    x = np.linspace(hidden[:, 0].min(), hidden[:, 1].max(), 50)
    assert env.terrain.height(x, 0.0, include_hidden=True).max() == pytest.approx(0.05)  # the truth has it
    state = env.robot_state()
    assert np.all(state.terrain_height(x, 0.0) == env.terrain.floor_z)  # the map the controller gets does not
    with pytest.raises(TypeError):
        state.terrain_height(x, 0.0, include_hidden=True)
    for array in _arrays_reachable(state) + _arrays_reachable(env.command):  # in any layout
        flat = np.asarray(array, dtype=np.float64).ravel() if array.dtype.kind in "fiu" else np.zeros(0)
        for row in hidden:
            windows = np.lib.stride_tricks.sliding_window_view(flat, row.size) if flat.size >= row.size else []
            assert not any(np.array_equal(w, row) for w in windows)
    blind = LocomotionEnv(robot="quadruped", task="terrain", action_mode="motor", terrain_info="blind",
                          terrain={"type": "hidden_step", "size": 0.05})
    blind.reset(seed=0)
    state = blind.robot_state()
    assert state.terrain_height is None and np.isnan(state.foot_terrain_height).all()
    assert state.terrain_info == "blind"


def test_every_record_says_what_the_controller_read():
    mpc = run_episode("quadruped", "convex_mpc", "flat:vx=0.3,duration=1.5", seed=0)
    blind = run_episode("quadruped", "convex_mpc", "flat:vx=0.3,duration=1.5", seed=0, terrain_info="blind")
    ppo = run_episode("quadruped", "ppo", "flat:vx=0.3,duration=1.5", seed=0)
    assert (mpc["terrain_info"], blind["terrain_info"], ppo["terrain_info"]) == ("map", "blind", "blind")
    assert mpc["state_source"] == ppo["state_source"] == "true"
    assert mpc["timing"] == "sync"


SLEEP_S = 0.015


class _Marker:
    """act() sleeps SLEEP_S and returns stand's command with q_des[0] = the number of the call, so
    the physics can be watched for when each command starts to act."""

    name = "marker"
    control_dt = 0.02

    def __init__(self, spec, sleep_s: float = SLEEP_S):
        from locobench.controllers.base import ControllerStats
        from locobench.controllers.stand import StandController

        self.sleep_s = sleep_s
        self.stand = StandController()
        self.stats = ControllerStats()
        self.calls = 0

    def reset(self, spec, state):
        self.stand.reset(spec, state)

    def act(self, state, command):
        import time

        time.sleep(self.sleep_s)
        out = self.stand.act(state, command)
        self.calls += 1
        out.q_des = out.q_des.copy()
        out.q_des[0] = 100.0 + self.calls
        return out


def _first_steps_acting(monkeypatch, timing: str) -> tuple[dict, dict[int, int]]:
    """{call number: first physics step at which its command acted}, from every mj_step call."""
    acting: dict[int, int] = {}
    step = [0]
    real_step = mujoco.mj_step

    def logged(m, d, nstep=1):
        marker = int(round(d.ctrl[0])) - 100
        for _ in range(nstep):
            if marker > 0:
                acting.setdefault(marker, step[0])
            real_step(m, d)
            step[0] += 1

    monkeypatch.setattr(mujoco, "mj_step", logged)
    record = run_episode("quadruped", _Marker(None), "flat:vx=0,duration=0.5,vary=0", seed=0, timing=timing)
    monkeypatch.undo()
    return record, acting


def test_realtime_timing_applies_a_command_after_the_compute_it_took(monkeypatch):
    sync, acting = _first_steps_acting(monkeypatch, "sync")
    ticks = 10  # physics steps per control step (0.02 s / 0.002 s)
    assert sync["timing"] == "sync" and all(acting[k] == (k - 1) * ticks for k in (1, 2, 5, 10))
    real, acting = _first_steps_acting(monkeypatch, "realtime")
    assert real["timing"] == "realtime"
    lags_ms = [2.0 * (acting[k] - (k - 1) * ticks) for k in range(1, 20)]
    need = 2.0 * math.ceil(SLEEP_S / 0.002)  # 15 ms of compute, rounded up to the 2 ms physics step: 16 ms
    assert min(lags_ms) >= need and np.median(lags_ms) <= need + 4.0, lags_ms  # sleep() may overshoot a little
    assert real["command_delay_ms_mean"] >= need and real["ticks_held"] == 0


def test_a_controller_slower_than_its_control_period_is_not_called_while_it_computes():
    """A 30 ms act() at a 20 ms period: a single-threaded loop on a robot falls behind, so the next
    call comes only once the last command acts; the ticks in between hold the old command."""
    slow = _Marker(None, sleep_s=0.03)
    record = run_episode("quadruped", slow, "flat:vx=0,duration=1,vary=0", seed=0, timing="realtime")
    ticks = round(1.0 / 0.02)
    assert record["ticks_held"] >= ticks // 3 and slow.calls + record["ticks_held"] == ticks
    assert record["command_delay_ms_mean"] >= 30.0


KILLER = '''
import os, signal
from locobench.controllers.stand import StandController


class Killer(StandController):
    """stand, except that with die=1 its worker process is killed with SIGKILL in the first act() (a
    plug-in runs in a process of its own, started by the worker: its parent)."""

    def __init__(self, spec, die=0.0):
        super().__init__()
        self.die = bool(die)

    def act(self, state, command):
        if self.die:
            os.kill(os.getppid(), signal.SIGKILL)
        return super().act(state, command)
'''


def test_a_killed_worker_costs_only_its_episode(tmp_path, plugin_package):
    plugin_package("killpkg", killer=KILLER)
    out = tmp_path / "out"
    scenario = "flat:vx=0,duration=1"
    jobs = [EpisodeSpec("quadruped", "killpkg.killer:Killer", scenario, seed=s) for s in range(4)]
    jobs.insert(1, EpisodeSpec("quadruped", "killpkg.killer:Killer:die=1", scenario, seed=0))
    records = run_sweep(jobs, out, workers=2, progress=False)
    assert len(records) == 5
    died = [r for r in records if r["error"]]
    assert len(died) == 1 and died[0]["controller"].endswith("die=1") and "WorkerDied" in died[0]["error"]
    assert all(r["success"] for r in records if not r["error"])
    # through the CLI: the same sweep exits non-zero, and the next run reruns only the errored episode
    cli = [sys.executable, "-m", "locobench.eval.cli", "eval", "--robot", "quadruped", "--controller",
           "killpkg.killer:Killer", "killpkg.killer:Killer:die=1", "--scenario", scenario, "--episodes", "2",
           "--workers", "2", "--out", str(tmp_path / "cli"), "--no-progress"]
    result = subprocess.run(cli, capture_output=True, text=True, timeout=300)
    assert result.returncode == 1, result.stderr
    lines = [json.loads(x) for x in (tmp_path / "cli" / "results.jsonl").read_text().splitlines()]
    assert sorted(bool(r["error"]) for r in lines) == [False, False, True, True]
    again = subprocess.run(cli, capture_output=True, text=True, timeout=300)  # reruns only the two that died
    assert again.returncode == 1
    rerun = [json.loads(x) for x in (tmp_path / "cli" / "results.jsonl").read_text().splitlines()][len(lines):]
    assert len(rerun) == 2 and all(r["controller"].endswith("die=1") and r["error"] for r in rerun)
