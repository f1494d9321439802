"""make_controller: build a controller by name, with options as keywords or in scenario syntax.

A controller string is a registered name with options (`convex_mpc:gait=bound,horizon=12`), or the
import path of a controller from another package, `package.module:Factory`, optionally followed by
`:key=value,...`. The factory (a class or a function) is called as `Factory(spec, **options)` with
the robot's RobotSpec, and must return an object with the Controller protocol's attributes.
"""

from __future__ import annotations

import importlib
import inspect
import numbers
import re
import types
import typing
from collections.abc import Callable
from typing import Any

from locobench.controllers.base import Controller, limit_blas_threads
from locobench.envs.robots import RobotSpec, load_robot

# name -> "module:factory", factory(spec, **options). Imported only when a controller of that name is
# built, so an episode loads (and its results' resume key hashes, eval/provenance.py) the code of its
# own controller and not of the others: editing the stepping stack reruns convex_mpc, not ppo.
CONTROLLERS: dict[str, str] = {
    "stand": "locobench.controllers.stand:stand_controller",
    "convex_mpc": "locobench.controllers.convex_mpc:convex_mpc",
    "lip_dcm": "locobench.controllers.lip_dcm:make_lip_dcm",
    "nmpc": "locobench.controllers.nmpc:nmpc",
    "ilqg": "locobench.controllers.ilqg:ilqg_controller",
    "ppo": "locobench.controllers.ppo:ppo_controller",
}


def factory_module(name: str) -> str:
    """The module that defines a registered controller's factory."""
    return CONTROLLERS[name].partition(":")[0]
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


def typed_options(factory: Callable[..., Controller], options: dict[str, Any], path: str) -> dict[str, Any]:
    """A plug-in's options converted to its signature: a string's numbers are floats, so `n=3` becomes
    the int 3 where the parameter is annotated `int` (or defaults to an int), and `n=2.5` is an error
    naming it."""
    try:
        target = factory.__init__ if inspect.isclass(factory) else factory
        hints = typing.get_type_hints(target)
        params = inspect.signature(factory).parameters
    except (TypeError, ValueError, NameError):  # no signature to read: pass the options as parsed
        return options
    out = dict(options)
    for key, value in options.items():
        param = params.get(key)
        hint = hints.get(key)
        if typing.get_origin(hint) in (typing.Union, types.UnionType):  # int | None, Optional[int]
            kinds = set(typing.get_args(hint)) - {type(None)}
            hint = kinds.pop() if len(kinds) == 1 else None
        wants_int = hint is int or (hint is None and param is not None and type(param.default) is int)
        if wants_int and isinstance(value, float):
            if not value.is_integer():
                raise ValueError(f"controller {path}: option {key}={value:g} must be a whole number")
            out[key] = int(value)
    return out


def make_controller(name: str, robot: str | RobotSpec, **options: Any) -> Controller:
    """A controller for `robot`. `name` may carry options ("stand:kp_scale=2"), or be the import path
    of a controller elsewhere ("mypkg.walkers:MyWalker:gain=2"); keywords win."""
    base, parsed = split_controller(name)
    parsed.update(options)
    if is_import_path(base):
        factory = import_factory(base)
    elif base in CONTROLLERS:
        factory = import_factory(CONTROLLERS[base])
    else:
        raise ValueError(f"unknown controller {base!r}; available: {', '.join(CONTROLLERS)}, "
                         f"or package.module:Factory")
    limit_blas_threads()
    spec = load_robot(robot)
    if is_import_path(base):
        parsed = typed_options(factory, parsed, base)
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
