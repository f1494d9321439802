"""`locobench robot check`: the shipped robots pass; broken copies of the quadruped (each a mistake
made once converting Menagerie's Go2) are named."""

from __future__ import annotations

import re
from pathlib import Path

import mujoco
import pytest
from locobench.envs.robots import load_robot
from locobench.eval.cli import main
from locobench.eval.robot_check import check_robot, declared_speeds

INHERITING_DEFAULT = ('<dcmotor input="pos vel ff" nominal="24 23.7 30.1" saturation="23.7 0 0" '
                      'controller="0 0 0 0 0 24"/>')


def _write(tmp_path: Path, name: str, xml: str):
    path = tmp_path / f"{name}.xml"
    path.write_text(xml)
    return load_robot("quadruped").with_changes(name=name, mjcf=str(path))


def _edited(tmp_path: Path, name: str, edit) -> object:
    spec = mujoco.MjSpec.from_file(load_robot("quadruped").mjcf)
    edit(spec)
    return _write(tmp_path, name, spec.to_xml())


def _feet_in_floor(spec: mujoco.MjSpec) -> None:
    spec.keys[0].qpos[2] -= 0.017


def _sticky_feet(spec: mujoco.MjSpec) -> None:
    for leg in ("FL", "FR", "RL", "RR"):
        foot = spec.geom(f"{leg}_foot")
        foot.priority, foot.friction = 1, [0.8, 0.02, 0.01]


def _swapped_rear_legs():
    spec = load_robot("quadruped")
    legs = ("FL", "FR", "RR", "RL")
    return spec.with_changes(leg_names=legs, foot_sites=tuple(f"{leg}_foot" for leg in legs),
                             foot_geoms=tuple(f"{leg}_foot" for leg in legs),
                             joint_names=tuple(f"{leg}_{j}" for leg in legs for j in ("hip_abd", "hip_pitch", "knee")),
                             contact_ok_bodies=tuple(f"{leg}_calf" for leg in legs))


@pytest.mark.parametrize("robot", ["quadruped", "biped", "go2"])
def test_the_shipped_robots_pass_with_facts_to_read(robot):
    found = check_robot(load_robot(robot))
    assert found.passed, found.errors
    facts = dict(found.facts)
    assert facts["mass"].startswith(f"{load_robot(robot).total_mass:.2f} kg")
    assert "leg order" in facts and "home height" in facts


def test_a_wrong_leg_order_is_an_error():
    found = check_robot(_swapped_rear_legs())
    assert any("leg 'RR' is listed as the rear-left leg" in e for e in found.errors), found.errors


def test_feet_in_the_floor_at_home_are_an_error(tmp_path):
    found = check_robot(_edited(tmp_path, "sunk", _feet_in_floor))
    assert len([e for e in found.errors if re.search(r"is 1[67]\.\d mm in the floor", e)]) == 4, found.errors


def test_feet_that_override_the_ground_friction_are_an_error(tmp_path):
    found = check_robot(_edited(tmp_path, "sticky", _sticky_feet))
    named = [e for e in found.errors if "has priority 1" in e and "replace the scenario's ground friction" in e]
    assert len(named) == 4, found.errors


def _feet_with_a_margin(spec: mujoco.MjSpec) -> None:
    spec.geom("FL_foot").margin = 0.005


def test_a_foot_margin_is_an_error_since_the_terrains_priority_does_not_cover_it(tmp_path):
    """MuJoCo takes the larger margin of two geoms whatever their priority: this foot would stand on
    a cushion 5 mm above the ground."""
    found = check_robot(_edited(tmp_path, "margin", _feet_with_a_margin))
    named = [e for e in found.errors if "'FL_foot' has margin 0.005" in e and "5.0 mm above it" in e]
    assert len(named) == 1, found.errors


def test_a_dcmotor_speed_inherited_from_a_parent_class_is_named(tmp_path):
    xml = Path(load_robot("quadruped").mjcf).read_text()
    # a dcmotor in the top default: the knee class under it compiles to another no-load speed
    xml = xml.replace("<default>\n", f"<default>\n    {INHERITING_DEFAULT}\n", 1)
    spec = _write(tmp_path, "inherited", xml)
    assert declared_speeds(spec.mjcf)["FL_knee"] == pytest.approx(20.06)
    assert spec.speed_limit[2] != pytest.approx(20.06, rel=0.01)  # the MuJoCo behaviour the check guards against
    found = check_robot(spec)
    knees = [w for w in found.warnings if "_knee" in w and "no-load speed" in w and "names 20.06" in w]
    assert len(knees) == 4, found.warnings


def test_the_cli_passes_a_shipped_robot_and_fails_a_broken_one(tmp_path, capsys):
    assert main(["robot", "check", "quadruped"]) == 0
    out = capsys.readouterr().out
    assert "smoke: convex_mpc" in out and out.rstrip().splitlines()[-1].startswith("PASS")
    module = tmp_path / "sunk_robot.py"
    _edited(tmp_path, "sunk", _feet_in_floor)
    mjcf = str(tmp_path / "sunk.xml")
    module.write_text("from locobench.envs import load_robot\n\n"
                      "def sunk():\n"
                      f"    return load_robot('quadruped').with_changes(name='sunk', mjcf={mjcf!r})\n")
    assert main(["robot", "check", f"{module}:sunk"]) == 1
    out = capsys.readouterr().out
    assert re.search(r"error: foot 'FL_foot' is 1[67]\.\d mm in the floor", out) and "FAIL" in out
    assert "smoke" not in out


def test_the_smoke_walk_is_at_the_robots_own_scale():
    from locobench.eval.cli import smoke_episodes

    walks = {r: dict(smoke_episodes(load_robot(r)))["convex_mpc"] for r in ("quadruped", "biped")}
    assert walks == {"quadruped": "flat:vx=0.3,duration=6", "biped": "flat:vx=0.2,duration=6"}
