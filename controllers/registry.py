"""make_controller: build a controller by name, with options as keywords or in scenario syntax.

A controller string is a registered name with options (`convex_mpc:gait=bound,horizon=12`), or the
import path of a controller from another package, `package.module:Factory`, optionally followed by
`:key=value,...`. The factory (a class or a function) is called as `Factory(spec, **options)` with
the robot's RobotSpec, and must return an object with the Controller protocol's attributes.
"""

from __future__ import annotations

import importlib
import numbers
import os
import re
from collections.abc import Callable
from typing import Any

from locobench.controllers.base import Controller, limit_blas_threads
from locobench.controllers.convex_mpc import convex_mpc
from locobench.controllers.ilqg import ilqg_controller
from locobench.controllers.lip_dcm import make_lip_dcm
from locobench.controllers.nmpc import nmpc
from locobench.controllers.ppo import PPOController
from locobench.controllers.stand import StandController
from locobench.envs.robots import RobotSpec, load_robot


def _ppo(spec: RobotSpec, policy: str | os.PathLike | None = None) -> PPOController:
    if policy is not None and not isinstance(policy, (str, os.PathLike)):
        raise ValueError(f"ppo: policy must be a file path, got {policy!r}")
    return PPOController(spec, policy)


# name -> factory(spec, **options); each model-based controller adds itself here as it lands.
CONTROLLERS: dict[str, Callable[..., Controller]] = {
    "stand": lambda spec, **options: StandController(**options),
    "convex_mpc": convex_mpc,
    "lip_dcm": lambda spec, **options: make_lip_dcm(spec, **options),
    "nmpc": nmpc,
    "ilqg": ilqg_controller,
    "ppo": _ppo,
}
# package.module:Factory, then optionally :options
IMPORT_PATH = re.compile(r"^(?P<module>[A-Za-z_][\w.]*):(?P<attr>[A-Za-z_]\w*)(?::(?P<options>.*))?$")
PROTOCOL = ("name", "control_dt", "stats", "reset", "act")


def parse_spec_string(text: str) -> tuple[str, dict[str, Any]]:
    """'name:key=value,key=value' -> (name, {key: value}); numbers become floats, true/false bools.
    A key given twice is an error (which one was meant?)."""
    name, _, rest = text.partition(":")
    return name.strip(), parse_options(rest, text)


def parse_options(rest: str, text: str) -> dict[str, Any]:
    options: dict[str, Any] = {}
    for part in filter(None, (p.strip() for p in rest.split(","))):
        key, eq, value = part.partition("=")
        key = key.strip()
        if not eq or not key:
            raise ValueError(f"bad option {part!r} in {text!r}: expected key=value")
        if key in options:
            raise ValueError(f"option {key!r} given twice in {text!r}")
        options[key] = _parse_value(value.strip())
    return options


def split_controller(text: str) -> tuple[str, dict[str, Any]]:
    """(the registered name or `module:Factory` import path, options) of a controller string."""
    match = IMPORT_PATH.match(text.strip())
    if match and match["module"] not in CONTROLLERS:
        return f"{match['module']}:{match['attr']}", parse_options(match["options"] or "", text)
    return parse_spec_string(text)


def is_import_path(base: str) -> bool:
    return ":" in base


def _parse_value(value: str) -> Any:
    if value.lower() in ("true", "false"):
        return value.lower() == "true"
    try:
        return float(value)
    except ValueError:
        return value


def import_factory(path: str) -> Callable[..., Controller]:
    """The object a `module:Factory` path names; import failures are ValueErrors naming the path."""
    module_name, _, attr = path.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ValueError(f"cannot import controller module {module_name!r} ({exc}); is it installed or on "
                         f"PYTHONPATH?") from exc
    except Exception as exc:  # the module itself is broken (SyntaxError, NameError at import, ...)
        raise ValueError(f"importing controller module {module_name!r} failed: {type(exc).__name__}: {exc}") from exc
    factory = getattr(module, attr, None)
    if factory is None or not callable(factory):
        raise ValueError(f"module {module_name!r} has no callable {attr!r} (controller path {path!r})")
    return factory


def make_controller(name: str, robot: str | RobotSpec, **options: Any) -> Controller:
    """A controller for `robot`. `name` may carry options ("stand:kp_scale=2"), or be the import path
    of a controller elsewhere ("mypkg.walkers:MyWalker:gain=2"); keywords win."""
    base, parsed = split_controller(name)
    parsed.update(options)
    if is_import_path(base):
        factory = import_factory(base)
    elif base in CONTROLLERS:
        factory = CONTROLLERS[base]
    else:
        raise ValueError(f"unknown controller {base!r}; available: {', '.join(CONTROLLERS)}, "
                         f"or package.module:Factory")
    limit_blas_threads()
    spec = load_robot(robot)
    try:
        controller = factory(spec, **parsed)
    except TypeError as exc:
        call = f"{base}(spec, **options)" if is_import_path(base) else base
        raise ValueError(f"bad option for controller {call}: {exc}") from exc
    missing = [a for a in PROTOCOL if not hasattr(controller, a)]
    if missing:
        raise ValueError(f"controller {base!r} has no {', '.join(missing)}: a controller needs name, control_dt, "
                         f"stats, reset(spec, state) and act(state, command)")
    dt = getattr(controller, "control_dt", None)
    if isinstance(dt, bool) or not isinstance(dt, numbers.Real) or not dt > 0:
        raise ValueError(f"controller {base!r}: control_dt must be a positive number of seconds, got {dt!r}")
    return controller
