"""make_controller: build a controller by name, with options as keywords or in scenario syntax."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from locobench.controllers.base import Controller, limit_blas_threads
from locobench.controllers.convex_mpc import ConvexMPC
from locobench.controllers.lip_dcm import make_lip_dcm
from locobench.controllers.ppo import PPOController
from locobench.controllers.stand import StandController
from locobench.envs.robots import RobotSpec, load_robot

# name -> factory(spec, **options); each model-based controller adds itself here as it lands.
CONTROLLERS: dict[str, Callable[..., Controller]] = {
    "stand": lambda spec, **options: StandController(**options),
    "convex_mpc": lambda spec, **options: ConvexMPC(spec, **options),
    "lip_dcm": lambda spec, **options: make_lip_dcm(spec, **options),
    "ppo": lambda spec, policy=None: PPOController(spec, policy),
}
PLANNED = ("nmpc", "ilqg")


def parse_spec_string(text: str) -> tuple[str, dict[str, Any]]:
    """'name:key=value,key=value' -> (name, {key: value}); numbers become floats, true/false bools."""
    name, _, rest = text.partition(":")
    options: dict[str, Any] = {}
    for part in filter(None, (p.strip() for p in rest.split(","))):
        key, eq, value = part.partition("=")
        if not eq or not key.strip():
            raise ValueError(f"bad option {part!r} in {text!r}: expected key=value")
        options[key.strip()] = _parse_value(value.strip())
    return name.strip(), options


def _parse_value(value: str) -> Any:
    if value.lower() in ("true", "false"):
        return value.lower() == "true"
    try:
        return float(value)
    except ValueError:
        return value


def make_controller(name: str, robot: str | RobotSpec, **options: Any) -> Controller:
    """A controller for `robot`. `name` may carry options ("stand:kp_scale=2"); keywords win."""
    base, parsed = parse_spec_string(name)
    parsed.update(options)
    if base not in CONTROLLERS:
        later = f" ({base!r} is planned but not implemented yet)" if base in PLANNED else ""
        raise ValueError(f"unknown controller {base!r}{later}; available: {', '.join(CONTROLLERS)}")
    limit_blas_threads()
    spec = load_robot(robot)
    try:
        return CONTROLLERS[base](spec, **parsed)
    except TypeError as exc:
        raise ValueError(f"bad option for controller {base!r}: {exc}") from exc
