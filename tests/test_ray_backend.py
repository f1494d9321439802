"""--backend ray: the same sweep on a real local Ray cluster writes the same records as local workers."""

from __future__ import annotations

import pytest
from locobench.eval.episode import EpisodeSpec
from locobench.eval.sweep import run_sweep
from test_user_robots import LIGHT_GO1

ray = pytest.importorskip("ray", reason="Ray is not installed (pip install 'locobench[ray]'; make test installs it)")

NOT_COMPARED = ("wall_s", "act_ms", "solve_ms", "solve_tick_act_ms", "command_delay_ms")  # timings differ by run


def _comparable(record: dict) -> dict:
    return {k: v for k, v in record.items() if not k.startswith(NOT_COMPARED)}


def test_a_sweep_through_ray_gives_the_records_of_local_workers(tmp_path, plugin_package):
    plugin_package("raybots", light=LIGHT_GO1)  # a robot from outside the package: each Ray task imports it
    jobs = [EpisodeSpec("quadruped", "stand", s, seed) for s in ("flat:vx=0,duration=1", "push:dv=0.2,dir=90,vx=0")
            for seed in (0, 1)] + [EpisodeSpec("raybots.light:light_go1", "stand", "flat:vx=0,duration=1", 0)]
    local = run_sweep(jobs, tmp_path / "local", workers=2, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = run_sweep(jobs, tmp_path / "ray", backend="ray", progress=False)
    finally:
        ray.shutdown()
    key = lambda r: (r["robot"], r["scenario"], r["seed"])  # noqa: E731
    assert len(local) == len(remote) == 5
    assert [_comparable(r) for r in sorted(local, key=key)] == [_comparable(r) for r in sorted(remote, key=key)]
    assert all(r["error"] is None for r in remote)
    assert [r["robot"] for r in remote].count("raybots.light:light_go1") == 1
