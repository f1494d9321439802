"""A robot defined outside locobench, used by name everywhere: `--robot user_robot:payload_go1`.

The robot is the shipped Go1-class quadruped carrying a 3 kg sensor box on its back, written as
its own MJCF (generated from the shipped one with MjSpec, as one would adapt a Menagerie model).
A `package.module:factory` string is all a command needs: every worker process, Ray task and
plug-in process imports the module and calls the factory itself, so nothing has to be
registered by hand in each (put the module on PYTHONPATH, or install its package and register
the name as an entry point in the group "locobench.robots"). The module is the robot's one
place: beside the factory it may define `control()`, `training()` and `benchmark()` (as the
shipped robots' modules in locobench.robots do); what it leaves out is the Go1's, scaled to the
robot's size.

    PYTHONPATH=examples locobench eval --robot user_robot:payload_go1 --controller stand convex_mpc \
        --scenario flat:vx=0.5 --workers 2 --out /tmp/payload_go1

Run as a script, it scores `stand` (standing) and `convex_mpc` (0.5 m/s) on it for one seed.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import mujoco
from locobench.envs import RobotSpec, load_robot
from locobench.robots import quadruped

PAYLOAD_KG = 3.0
NAME = "payload_go1"

# A Go1 with a payload is still a Go1: the stepping controllers' tuning, the training recipe and the
# benchmark's settings are its (the controllers read mass and inertia from the spec)
control, training, benchmark = quadruped.control, quadruped.training, quadruped.benchmark


def _payload_mjcf() -> Path:
    """The shipped quadruped's MJCF with a box on the trunk, written once per content."""
    base = load_robot("quadruped")
    spec = mujoco.MjSpec.from_file(base.mjcf)
    box = spec.body("trunk").add_body(name="payload", pos=[-0.02, 0.0, 0.08])
    box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.08, 0.05, 0.025], mass=PAYLOAD_KG, rgba=[0.2, 0.2, 0.2, 1])
    xml = spec.to_xml()
    digest = hashlib.sha256(xml.encode()).hexdigest()[:12]
    path = Path(tempfile.gettempdir()) / "locobench-examples" / f"{NAME}-{digest}.xml"
    if not path.exists():  # two workers may both write it: each writes whole, then renames
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(xml)
        tmp.replace(path)
    return path


def payload_go1() -> RobotSpec:
    """The factory `--robot user_robot:payload_go1` calls (no arguments, returns a RobotSpec)."""
    return load_robot("quadruped").with_changes(name=NAME, mjcf=str(_payload_mjcf()))


if __name__ == "__main__":
    from locobench.eval.runner import run_episode

    spec = load_robot("user_robot:payload_go1")
    print(f"{spec.name}: {spec.total_mass:.2f} kg (the shipped quadruped: {load_robot('quadruped').total_mass:.2f})")
    for controller, scenario in (("stand", "flat:vx=0,duration=5"), ("convex_mpc", "flat:vx=0.5,duration=6")):
        r = run_episode("user_robot:payload_go1", controller, scenario, seed=0)
        print(f"{controller:>10} {scenario}: success {r['success']}, fell {r['fell']}, "
              f"achieved {r['achieved'][0] if r['achieved'] else float('nan'):.2f} m/s")
