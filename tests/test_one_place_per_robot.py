"""What the package knows about a robot lives in the robot's module (locobench.robots), never in a
choice by its number of legs; a robot without its own settings gets the Go1's scaled to its size."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from locobench.controllers.gait import BIPED_GAITS
from locobench.controllers.profiles import profile_for
from locobench.envs.robots import load_robot, robot_part
from locobench.eval.robot_benchmark import benchmark_of, scaled_benchmark
from locobench.training.recipe import scaled_training, training_of

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("envs", "controllers", "training", "eval", "robots")
# a table indexed or keyed by the leg count, or a literal leg count compared: a choice by number of legs
LEG_COUNT_CHOICE = re.compile(r"n_legs\s*[=!<>]=?\s*\d|\d\s*[=!<>]=?\s*[\w.]*n_legs\b|\[[\w.()\"' ]*n_legs\s*\]"
                              r"|\.get\([\w.()]*n_legs")
# a requirement, not a choice: the LIP/DCM walker is a biped's
ALLOWED = {("controllers/lip_dcm.py", 'if spec.n_legs != 2 or spec.foot_type != "flat":')}


def test_no_module_chooses_by_number_of_legs():
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for line in path.read_text().splitlines():
                rel = str(path.relative_to(ROOT))
                if LEG_COUNT_CHOICE.search(line) and (rel, line.strip()) not in ALLOWED:
                    found.append(f"{rel}: {line.strip()}")
    assert not found, "robot knowledge chosen by leg count (put it in the robot's module):\n" + "\n".join(found)


@pytest.mark.parametrize("robot", ["quadruped", "biped", "go2"])
def test_each_shipped_robot_gives_every_part(robot):
    spec = load_robot(robot)
    for part in ("control", "training", "benchmark"):
        assert robot_part(spec, part) is not None, part


def test_a_changed_copy_keeps_its_names_settings_and_a_renamed_one_gets_the_scaled_default():
    heavier = load_robot("biped").with_changes(kp=(120.0,) * 12)  # still the biped
    assert benchmark_of(heavier) == benchmark_of(load_robot("biped"))
    assert robot_part(load_robot("biped").with_changes(name="tall"), "benchmark") is None


def test_a_robot_of_the_go1s_size_gets_the_go1s_benchmark_recipe_and_tuning():
    copy = load_robot("quadruped").with_changes(name="copy")  # built in place: no module
    assert robot_part(copy, "benchmark") is None
    go1 = profile_for(load_robot("quadruped"))
    scaled = profile_for(copy)
    assert scaled.default_gait == go1.default_gait and scaled.swing == go1.swing
    for gait, settings in go1.gaits.items():  # the Go1's gait settings, periods at its own size
        assert {k: v for k, v in scaled.gaits[gait].items() if k != "period"} == pytest.approx(
            {k: v for k, v in settings.items() if k != "period"}), gait
    ours, scaled = benchmark_of(load_robot("quadruped")), benchmark_of(copy)
    for name in ("gait_cycle_s", "push_vx", "terrain_vx", "mismatch_vx", "stair_tread"):
        assert getattr(scaled, name) == pytest.approx(getattr(ours, name), rel=0.01), name
    assert dict(scaled.terrain_highs) == pytest.approx(dict(ours.terrain_highs), rel=0.01)
    recipe, go1_recipe = training_of(copy), training_of(load_robot("quadruped"))
    assert recipe.gait == "trot" and recipe.clearance == pytest.approx(go1_recipe.clearance, rel=0.01)
    assert np.array(recipe.command_ranges) == pytest.approx(np.array(go1_recipe.command_ranges), rel=0.01)
    assert recipe.push_dv == pytest.approx(go1_recipe.push_dv, rel=0.01)
    assert (recipe.tracking_sigma, recipe.gait_weights, recipe.swing_height, recipe.stumble) == (
        go1_recipe.tracking_sigma, go1_recipe.gait_weights, go1_recipe.swing_height, go1_recipe.stumble)


def test_a_bigger_robot_gets_longer_cycles_and_larger_terrain():
    tall = load_robot("biped").with_changes(name="tall")
    s = tall.leg_length / load_robot("quadruped").leg_length
    b = scaled_benchmark(tall)
    walk = profile_for(tall).gaits["walk"]["period"]  # the cycle its controllers walk
    assert b.gait_cycle_s == pytest.approx(walk) and walk == pytest.approx(BIPED_GAITS["walk"].period * s ** 0.5)
    assert b.terrain_highs["rise"] == pytest.approx(0.25 * s, rel=1e-3) and b.terrain_highs["deg"] == 45.0
    assert scaled_training(tall).gait == "walk"
