"""locobench.controllers: the Controller protocol, make_controller, and every controller."""

from locobench.controllers.base import Controller, ControllerStats
from locobench.controllers.registry import CONTROLLERS, make_controller, parse_spec_string
from locobench.controllers.stand import StandController

__all__ = ["CONTROLLERS", "Controller", "ControllerStats", "StandController", "make_controller", "parse_spec_string"]
