"""Robots from outside the package: named by `package.module:factory` or an entry point, they work
wherever a shipped robot's name does (the env, every CLI command, worker processes, plug-ins), and
their code is part of each record's identity."""

from __future__ import annotations

import json
import sys
from importlib.metadata import EntryPoint

import pytest
from locobench.envs import robots
from locobench.envs.robots import RobotSpec, load_robot, robot_factory_path, robot_names
from locobench.eval import provenance
from locobench.eval.cli import main
from locobench.eval.provenance import code_identity, module_closure

# the shipped quadruped with other default gains: a robot whose spec lives in the user's code
LIGHT_GO1 = '''
from locobench.envs import load_robot

KP = 30.0

def light_go1():
    return load_robot("quadruped").with_changes(name="light_go1", kp=(KP,) * 12)

def not_a_robot():
    return 42
'''


def _forget_user_modules() -> None:
    """Each test writes its packages afresh in its own tmp_path: drop the last test's imports."""
    for name in [m for m in sys.modules if m.split(".")[0] in ("userbots", "userctl")]:
        del sys.modules[name]
    robots._robot_by_text.cache_clear()
    module_closure.cache_clear()


@pytest.fixture
def user_robot(plugin_package):
    _forget_user_modules()
    plugin_package("userbots", light=LIGHT_GO1)
    yield "userbots.light:light_go1"
    _forget_user_modules()


def test_a_factory_path_loads_a_robot_that_remembers_its_path(user_robot):
    spec = load_robot(user_robot)
    assert isinstance(spec, RobotSpec) and spec.name == "light_go1" and spec.kp == (30.0,) * 12
    assert spec.ref == user_robot
    assert load_robot(user_robot) is spec  # one per process: its compiled model is shared
    assert load_robot("quadruped").ref == "quadruped"
    assert robot_factory_path(user_robot) == user_robot
    assert robot_factory_path("quadruped") == "locobench.robots.quadruped:spec" and robot_factory_path("go3") is None
    assert spec.with_changes(kp=(31.0,) * 12).ref == ""  # a changed copy is not what the path loads


@pytest.mark.parametrize("text, needle", [
    ("userbots.nowhere:light_go1", "cannot import robot module 'userbots.nowhere'"),
    ("userbots.light:missing", "has no callable 'missing'"),
    ("userbots.light:not_a_robot", "returned int, not a RobotSpec"),
    ("go3", "unknown robot 'go3'"),
])
def test_a_bad_robot_string_is_an_error_naming_it(user_robot, text, needle):
    with pytest.raises(ValueError, match=needle):
        load_robot(text)


def test_a_robot_registered_as_an_entry_point_is_known_by_name(user_robot, monkeypatch):
    point = EntryPoint(name="light_go1", value=user_robot, group=robots.ENTRY_POINT_GROUP)
    monkeypatch.setattr(robots, "entry_points", lambda group: [point] if group == robots.ENTRY_POINT_GROUP else [])
    assert "light_go1" in robot_names()
    spec = load_robot("light_go1")
    assert spec.kp == (30.0,) * 12 and spec.ref == "light_go1"
    assert robot_factory_path("light_go1") == user_robot


def test_the_cli_scores_a_user_robot_in_worker_processes_and_names_it_in_records(user_robot, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["eval", "--robot", user_robot, "--controller", "stand", "--scenario", "flat:vx=0,duration=1",
            "push:dv=0.2,dir=90,vx=0", "--episodes", "2", "--workers", "2", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    records = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert len(records) == 4
    assert all(r["error"] is None and r["success"] and r["robot"] == user_robot for r in records)
    assert main(args) == 0  # resumed: the same robot string and code answer the same episodes
    assert len((out / "results.jsonl").read_text().splitlines()) == 4
    capsys.readouterr()


def test_a_plugin_controller_runs_on_a_user_robot_in_its_own_process(user_robot, plugin_package, tmp_path):
    from locobench.eval.runner import run_episode

    plugin_package("userctl", hold="""
        from locobench.controllers.registry import make_controller

        def hold(spec):
            return make_controller("stand", spec)
    """)
    r = run_episode(user_robot, "userctl.hold:hold", "flat:vx=0,duration=1", seed=0)
    assert r["error"] is None and r["success"] and r["act_in"] == "plugin"


def test_a_user_robot_s_code_is_in_its_records_identity(user_robot, plugin_package, tmp_path):
    before = code_identity(user_robot, "stand")
    assert before.source != code_identity("quadruped", "stand").source
    plugin_package("userbots", light=LIGHT_GO1.replace("KP = 30.0", "KP = 31.0"))
    _forget_user_modules()
    after = code_identity(user_robot, "stand")
    assert after.source != before.source  # an edited spec is other code: its episodes run again


def test_a_helper_module_of_the_robots_package_is_in_its_identity_too(plugin_package):
    _forget_user_modules()
    light = LIGHT_GO1.replace("KP = 30.0", "from userbots.gains import KP")
    plugin_package("userbots", light=light, gains="KP = 30.0\n")
    before = code_identity("userbots.light:light_go1", "stand").source
    plugin_package("userbots", light=light, gains="KP = 31.0\n")
    _forget_user_modules()
    assert code_identity("userbots.light:light_go1", "stand").source != before
    _forget_user_modules()


def test_a_file_robot_is_named_by_its_absolute_path(tmp_path, monkeypatch):
    (tmp_path / "mybot.py").write_text(LIGHT_GO1)
    monkeypatch.chdir(tmp_path)
    robots._robot_by_text.cache_clear()
    spec = load_robot("mybot.py:light_go1")
    assert spec.ref == f"{tmp_path / 'mybot.py'}:light_go1" and spec.kp == (30.0,) * 12
    assert load_robot(spec.ref) is spec  # the same robot from anywhere
    robots._robot_by_text.cache_clear()


def test_a_file_robots_helper_module_beside_it_is_part_of_its_code(tmp_path, monkeypatch):
    """Gains in a module next to the robot file change no compiled model: their edit must still
    change the records' source hash, or old episodes would answer for the new robot."""
    (tmp_path / "mybot.py").write_text(LIGHT_GO1.replace("KP = 30.0", "from mybot_gains import KP"))
    monkeypatch.syspath_prepend(str(tmp_path))
    robot = f"{tmp_path / 'mybot.py'}:light_go1"
    hashes = []
    for kp in ("30.0", "31.0"):
        (tmp_path / "mybot_gains.py").write_text(f"KP = {kp}\n")
        module_closure.cache_clear()
        hashes.append(code_identity(robot, "stand").source)
    assert hashes[0] != hashes[1]


def test_an_entry_point_naming_a_class_attribute_is_hashed_with_its_module(plugin_package, monkeypatch):
    """An entry point's value may be `module:Class.attr`; its record's code identity is read, not a
    traceback."""
    _forget_user_modules()
    plugin_package("userbots", nested=LIGHT_GO1 + "\n\nclass Robots:\n    spec = staticmethod(light_go1)\n")
    point = EntryPoint(name="nested_go1", value="userbots.nested:Robots.spec", group=robots.ENTRY_POINT_GROUP)
    monkeypatch.setattr(robots, "entry_points", lambda group: [point] if group == robots.ENTRY_POINT_GROUP else [])
    try:
        assert [p.name for p in provenance.plugin_files("userbots.nested:Robots.spec")] == ["nested.py"]
        assert load_robot("nested_go1").kp == (30.0,) * 12
        assert code_identity("nested_go1", "stand").source
    finally:
        _forget_user_modules()


def test_export_and_compare_name_a_file_robot_as_records_and_training_do(tmp_path, monkeypatch):
    """Training records a file robot by its absolute path; `export --robot mybot.py:f` and `compare
    --robot mybot.py:f` must mean the same robot, without loading it."""
    from locobench.eval.cli import _robot_ref

    monkeypatch.chdir(tmp_path)
    assert _robot_ref("mybot.py:light_go1") == f"{tmp_path / 'mybot.py'}:light_go1"
    assert _robot_ref(" quadruped ") == "quadruped"
    assert _robot_ref("userbots.light:light_go1") == "userbots.light:light_go1"
