"""`locobench train --set section.field=value`: change any field of the training recipe from the
command line, so every branch of a training is one reproducible command.

Sections: `ppo` (PPOConfig), `reward` (RewardConfig), `training` (the robot's RobotTraining),
`env` (EnvConfig: physics_dt, friction, motor_strength, ...), `curriculum` (TerrainCurriculum).
Values are Python literals (`0.5`, `(0.6, 0.6)`, `True`, `'walk'`); a bare word is a string.
A value must have the field's type (an int where a float is expected is taken as a float).
"""

from __future__ import annotations

import ast
import dataclasses
import math
from collections.abc import Sequence
from typing import Any

SECTIONS = ("ppo", "reward", "training", "env", "curriculum")
# what the training itself decides: --robot and --task, and the policy's position-mode actions
FIXED = {("env", "robot"): "--robot", ("env", "task"): "--task", ("env", "action_mode"): "position mode"}


def parse_assignment(text: str) -> tuple[str, str, Any]:
    """'reward.action_rate=-0.01' -> ('reward', 'action_rate', -0.01); errors name the bad text."""
    key, sep, raw = text.partition("=")
    section, dot, name = key.strip().partition(".")
    if not sep or not dot or not name:
        raise ValueError(f"--set {text!r}: expected section.field=value, e.g. ppo.learning_rate=1e-4")
    if section not in SECTIONS:
        raise ValueError(f"--set {text!r}: unknown section {section!r}; expected one of: {', '.join(SECTIONS)}")
    name = name.strip()
    if (section, name) in FIXED:
        raise ValueError(f"--set {text!r}: {section}.{name} is set by {FIXED[section, name]}, not --set")
    try:
        value = ast.literal_eval(raw.strip())
    except (ValueError, SyntaxError):
        value = raw.strip()  # a bare word: a string
    return section, name, _tuples(value)


def check_assignments(assignments: Sequence[str]) -> None:
    """Parse every assignment now, so a typo fails before any training starts."""
    for text in assignments:
        parse_assignment(text)


def apply(obj: Any, section: str, assignments: Sequence[str]) -> Any:
    """`obj` (a dataclass) with the assignments of `section` applied, each checked against the
    field's current type."""
    changes: dict[str, Any] = {}
    fields = {f.name: f for f in dataclasses.fields(obj)}
    for text in assignments:
        sec, name, value = parse_assignment(text)
        if sec != section:
            continue
        if name not in fields:
            raise ValueError(f"--set {text!r}: {type(obj).__name__} has no field {name!r}; "
                             f"fields: {', '.join(sorted(fields))}")
        changes[name] = _typed(text, getattr(obj, name), value, str(fields[name].type))
    return dataclasses.replace(obj, **changes) if changes else obj


def _typed(text: str, current: Any, value: Any, hint: str = "") -> Any:
    """value as the field's type: the current value's, or a number or None where the field's
    annotation allows it (e.g. `float | tuple[float, float] | None`); tuples element by element."""
    def bad(expected: str) -> ValueError:
        return ValueError(f"--set {text!r}: expected {expected}, got {type(value).__name__} {value!r}")

    members = _union_members(hint)

    if isinstance(value, float) and not math.isfinite(value):
        raise bad("a finite number")
    if isinstance(current, bool) or isinstance(value, bool):
        if not isinstance(value, bool) or not isinstance(current, bool | type(None)):
            raise bad(type(current).__name__)
        return value
    if value is None:
        if current is None or "None" in members:
            return None
        raise bad(type(current).__name__)
    if isinstance(value, int | float) and not isinstance(current, int | float) and "float" in members:
        return float(value)  # a fixed value where a range (or nothing) is the default
    if isinstance(current, tuple) and not isinstance(value, tuple):
        raise bad("a tuple")
    if isinstance(current, tuple) and isinstance(value, tuple):
        if not current:
            return value
        if "..." in hint or isinstance(current[0], tuple):  # any length (hidden sizes, command ranges)
            return tuple(_typed(text, current[0], v) for v in value)
        if len(value) != len(current):
            raise bad(f"a tuple of {len(current)}")
        return tuple(_typed(text, c, v) for c, v in zip(current, value, strict=True))
    if isinstance(current, float) and isinstance(value, int):
        return float(value)
    if current is None or isinstance(value, type(current)):
        return value
    raise bad(type(current).__name__)


def _union_members(hint: str) -> set[str]:
    """'float | tuple[float, float] | None' -> {'float', 'tuple[float, float]', 'None'} (top level only)."""
    members, depth, start = set(), 0, 0
    for i, ch in enumerate(hint + "|"):
        depth += ch == "["
        depth -= ch == "]"
        if ch == "|" and depth == 0:
            members.add(hint[start:i].strip())
            start = i + 1
    return members


def _tuples(value: Any) -> Any:
    """Lists as tuples (the configs are frozen dataclasses of tuples), recursively."""
    if isinstance(value, list | tuple):
        return tuple(_tuples(v) for v in value)
    return value
