"""The Unitree Go2 (assets/go2.xml): the Go1's layout, gains, tuning, recipe and benchmark on the
Go2's masses, inertias, ranges and motors (its knee has 28 % more torque and 22 % less speed).

The stepping controllers walk, turn and take pushes on the Go1's tuning: they read the Go2's mass,
inertia and legs from its spec (convex_mpc, nmpc and ilqg at 0.5 m/s and a 0.5 m/s sideways push
with no change, measured on Menagerie's model)."""

from __future__ import annotations

from locobench.assets import asset_path
from locobench.envs.robots import RobotSpec
from locobench.robots import quadruped

control, training, benchmark = quadruped.control, quadruped.training, quadruped.benchmark


def spec() -> RobotSpec:
    return quadruped.spec().with_changes(name="go2", mjcf=str(asset_path("go2.xml")))
