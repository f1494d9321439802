"""`locobench train --set section.field=value` changes exactly that field of the recipe."""

from pathlib import Path

import pytest
from locobench.training.overrides import parse_assignment
from locobench.training.train import TrainConfig, _check_same_recipe, training_curriculum, training_env


def test_each_section_reaches_its_config():
    sets = ("reward.action_rate=-0.02", "training.tracking_sigma=0.2", "env.physics_dt=0.004",
            "curriculum.levels=5", "training.push_dv=(0.1, 0.5)")
    base, env = training_env("quadruped", "rough"), training_env("quadruped", "rough", sets)
    assert env.reward.action_rate == -0.02 and base.reward.action_rate != -0.02
    assert env.reward.tracking_sigma == 0.2
    assert env.physics_dt == 0.004 and base.physics_dt == 0.002
    assert env.push.dv_range == (0.1, 0.5)
    assert training_curriculum("quadruped", "rough", sets).levels == 5
    # everything not set is the recipe's default
    assert env.friction == base.friction and env.reward.feet_clearance == base.reward.feet_clearance


def test_ppo_overrides_land_in_the_train_config():
    cfg = TrainConfig(robot="biped", overrides=("ppo.learning_rate=1e-4", "ppo.hidden=(64, 64)", "ppo.epochs=3"))
    assert cfg.ppo.learning_rate == 1e-4 and cfg.ppo.hidden == (64, 64) and cfg.ppo.epochs == 3


@pytest.mark.parametrize("text, message", [
    ("reward.action_rate", "section.field=value"),
    ("rewards.action_rate=1", "unknown section 'rewards'"),
    ("reward.no_such_term=1", "has no field 'no_such_term'"),
    ("ppo.epochs=2.5", "expected int"),
    ("ppo.learning_rate=fast", "expected float"),
    ("ppo.learning_rate=-1", "learning_rate"),  # the config's own range check
])
def test_bad_assignments_are_named(text, message):
    with pytest.raises(ValueError, match=message):
        TrainConfig(robot="quadruped", overrides=(text,))  # every section is checked at construction


@pytest.mark.parametrize("text, message", [
    ("training.gait_weights=('a', 'b')", "expected float"),
    ("training.gait_weights=(1.0,)", "a tuple of 2"),
    ("training.gait_weights=0.5", "a tuple"),
    ("reward.action_rate=1e400", "finite"),
    ("env.robot=biped", "set by --robot"),
    ("env.action_mode=motor", "position mode"),
    ("curriculum.no_such_field=1", "no field"),  # checked on a flat run too
])
def test_types_lengths_and_fixed_fields_are_checked(text, message):
    with pytest.raises(ValueError, match=message):
        TrainConfig(robot="quadruped", task="flat", overrides=(text,))


def test_a_number_where_a_range_is_the_default_is_a_fixed_value():
    assert training_env("quadruped", "flat", ("env.motor_strength=1.0",)).motor_strength == 1.0
    assert training_env("quadruped", "flat", ("env.friction=None",)).friction is None


def test_values_parse_as_literals():
    assert parse_assignment("training.gait=walk") == ("training", "gait", "walk")
    assert parse_assignment("training.command_ranges=[[-1, 1], [0, 0], [0, 0]]")[2] == ((-1, 1), (0, 0), (0, 0))


def test_a_resumed_run_keeps_its_recipe():
    cfg = TrainConfig(robot="quadruped", overrides=("reward.action_rate=-0.02",))
    _check_same_recipe(Path("m.pt"), {"overrides": ["reward.action_rate=-0.02"]}, cfg)
    with pytest.raises(ValueError, match="keeps its recipe"):
        _check_same_recipe(Path("m.pt"), {"overrides": []}, cfg)
    with pytest.raises(ValueError, match="keeps its recipe"):
        _check_same_recipe(Path("m.pt"), {}, cfg)  # a checkpoint from before --set: the defaults
    with pytest.raises(ValueError, match="keeps its recipe"):
        _check_same_recipe(Path("m.pt"), None, cfg)  # one from before the run identity existed
    with pytest.raises(ValueError, match="0.004 s physics"):
        _check_same_recipe(Path("m.pt"), {"overrides": ["reward.action_rate=-0.02"], "physics_dt": 0.004}, cfg)
