"""A plug-in controller in a process of its own, so that "blind" and `state_source` hold for code we
did not write.

A controller named by import path (`package.module:Factory`) is built and run in a fresh Python
process started for its episode. The runner sends it what its labels allow and nothing else: the
robot's name (it loads the robot's RobotSpec itself, from the MJCF, with no simulation state), at
reset the terrain map when it is offered one, and at every control step the RobotState (without
the map, which it keeps) and the command. It answers with the JointCommand and the wall time its
act() took, measured there: that is the act() time of its record and, under `--timing realtime`,
the delay before its command acts. Nothing of the runner's simulator — MjData, the hidden pieces
of a terrain, the push, the friction — exists in that process.

Messages are pickled over a socket pair between two processes of this package (the plug-in's own
objects never cross: only RobotState, Command, JointCommand, numbers and strings).
"""

from __future__ import annotations

import dataclasses
import os
import socket
import subprocess
import sys
import time
import traceback
from multiprocessing.connection import Connection
from typing import Any

import numpy as np
from locobench.controllers.base import ControllerStats
from locobench.envs.robots import RobotSpec
from locobench.envs.types import Command, JointCommand, RobotState

START_TIMEOUT_S = 120.0  # importing torch-heavy plug-ins on a loaded machine can take a while
ANSWER_TIMEOUT_S = 600.0  # one act() that takes longer than this is a hung plug-in


class PluginError(RuntimeError):
    """The plug-in raised, or its process ended."""


class PluginController:
    """The runner's side: the Controller protocol, forwarded to the plug-in's process."""

    def __init__(self, text: str, spec: RobotSpec):
        if not spec.ref:
            raise ValueError(f"a plug-in controller runs in its own process, which loads robots by name; robot "
                             f"{spec.name!r} was built in place: name it (a shipped robot, an entry point, or "
                             f"package.module:factory) and load it with load_robot()")
        parent, child = socket.socketpair()
        # the plug-in imports from where this process does (a script's folder, PYTHONPATH, site-packages)
        path = os.pathsep.join(os.getcwd() if p == "" else p for p in sys.path)
        env = {**os.environ, "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS", "1"), "PYTHONPATH": path}
        self._process = subprocess.Popen([sys.executable, "-m", "locobench.eval.plugin_host", str(child.fileno())],
                                         pass_fds=(child.fileno(),), env=env)
        child.close()
        self._conn = Connection(parent.detach())
        self._dead: str | None = None  # why the process cannot answer any more
        self._act_ms: list[float] = []
        self.last_act_s = 0.0
        try:
            info = self._ask(("build", text, spec.ref), START_TIMEOUT_S)
        except BaseException:
            self.close()
            raise
        self.name: str = info["name"]
        self.control_dt: float = info["control_dt"]
        self.uses_terrain_map: bool = info["uses_terrain_map"]

    def _ask(self, message: tuple, timeout_s: float = ANSWER_TIMEOUT_S) -> Any:
        """Send a request and wait for its answer; a process that hangs is killed, and one that ended
        (or was killed) answers nothing again."""
        if self._dead:
            raise PluginError(self._dead)
        try:
            self._conn.send(message)
            if not self._conn.poll(timeout_s):
                self._process.kill()
                self._dead = f"the plug-in did not answer {message[0]!r} within {timeout_s:g} s (killed)"
                raise PluginError(self._dead)
            answer = self._conn.recv()
        except (EOFError, OSError) as exc:
            self._dead = f"the plug-in's process ended (exit code {self._process.poll()}) during {message[0]!r}"
            raise PluginError(self._dead) from exc
        if not (isinstance(answer, tuple) and len(answer) == 2 and answer[0] in ("ok", "error")):
            self._dead = f"the plug-in's process answered {message[0]!r} with something else"
            raise PluginError(self._dead)
        status, payload = answer
        if status == "error":
            raise PluginError(payload)
        return payload

    def reset(self, spec: RobotSpec, state: RobotState) -> None:
        self._act_ms.clear()
        self._ask(("reset", _bare(state), state.terrain_height))

    def act(self, state: RobotState, command: Command) -> JointCommand:
        arrays, act_s = self._ask(("act", _bare(state), command))
        self.last_act_s = act_s
        self._act_ms.append(1e3 * act_s)
        return JointCommand(*arrays)

    @property
    def stats(self) -> dict[str, Any]:
        """The plug-in's solver statistics, with act() as timed in its process."""
        try:
            theirs = self._ask(("stats",))
        except PluginError:
            theirs = {}
        return {**(theirs if isinstance(theirs, dict) else {}), "act_ms": list(self._act_ms)}

    def close(self) -> None:
        if not self._dead:
            try:
                self._conn.send(("close",))
            except OSError:
                pass
        try:
            self._process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()
        self._conn.close()


def _bare(state: RobotState) -> RobotState:
    """The state without its map (sent once, at reset)."""
    return dataclasses.replace(state, terrain_height=None)


def _stats_dict(stats: Any) -> dict[str, Any]:
    if isinstance(stats, ControllerStats):
        return {"solve_ms": list(stats.solve_ms), "solver_failures": int(stats.solver_failures)}
    if isinstance(stats, dict):
        return {"solve_ms": [float(x) for x in stats.get("solve_ms", [])],
                "solver_failures": int(stats.get("solver_failures", 0))}
    return {}


def serve(conn: Connection) -> None:
    """The plug-in's side: build it, then answer reset/act/stats until told to close."""
    from locobench.controllers.registry import make_controller
    from locobench.envs.robots import load_robot

    controller, spec, known_map = None, None, None
    while True:
        try:
            message = conn.recv()
        except EOFError:
            return
        kind = message[0]
        try:
            if kind == "close":
                return
            if kind == "build":
                _, text, robot = message
                spec = load_robot(robot)
                controller = make_controller(text, spec)
                answer: Any = {"name": str(controller.name), "control_dt": float(controller.control_dt),
                               "uses_terrain_map": bool(getattr(controller, "uses_terrain_map", True))}
            elif kind == "reset":
                _, state, known_map = message
                controller.reset(spec, dataclasses.replace(state, terrain_height=known_map))
                answer = None
            elif kind == "act":
                _, state, command = message
                state = dataclasses.replace(state, terrain_height=known_map)
                t0 = time.perf_counter()
                out = controller.act(state, command)
                act_s = time.perf_counter() - t0
                answer = ([np.asarray(getattr(out, f), dtype=np.float64) for f in
                           ("q_des", "dq_des", "kp", "kd", "tau_ff")], act_s)
            elif kind == "stats":
                answer = _stats_dict(getattr(controller, "stats", None))
            else:
                answer = None
            conn.send(("ok", answer))
        except Exception as exc:
            traceback.print_exc()
            conn.send(("error", f"{type(exc).__name__}: {exc}"))


if __name__ == "__main__":
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    serve(Connection(int(sys.argv[1])))
