"""The Controller protocol and the timing statistics every controller reports."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from locobench.envs.robots import RobotSpec
from locobench.envs.types import Command, JointCommand, RobotState
from threadpoolctl import threadpool_limits


@runtime_checkable
class Controller(Protocol):
    """What the runner drives: `act()` is called every `control_dt` seconds of simulated time.

    Optional: `uses_terrain_map` (bool). A controller that sets it False never reads
    RobotState.terrain_height, and its results are labelled terrain_info="blind" even where a map
    was offered; one without it is taken to read the map when given one.
    """

    name: str
    control_dt: float
    stats: ControllerStats

    def reset(self, spec: RobotSpec, state: RobotState) -> None: ...

    def act(self, state: RobotState, command: Command) -> JointCommand: ...


QUANTILES = np.linspace(0.0, 100.0, 21)  # %: each record keeps its act() and solve-time distributions at these


@dataclass
class ControllerStats:
    """Per-call timings (ms), solver timings (ms) and failures; solve lists stay empty without a solver."""

    act_ms: list[float] = field(default_factory=list)
    solve_ms: list[float] = field(default_factory=list)
    solve_tick_act_ms: list[float] = field(default_factory=list)  # act() calls that ran the solver
    solver_iterations: list[int] = field(default_factory=list)
    solver_failures: int = 0

    def clear(self) -> None:
        self.act_ms.clear()
        self.solve_ms.clear()
        self.solve_tick_act_ms.clear()
        self.solver_iterations.clear()
        self.solver_failures = 0

    def summary(self) -> dict[str, float | int | list[float] | None]:
        """Mean / p95 / max of the timings; None where nothing was measured (no solver)."""
        out: dict[str, float | int | list[float] | None] = {"solver_failures": self.solver_failures}
        for name, values in (("act_ms", self.act_ms), ("solve_ms", self.solve_ms),
                             ("solve_tick_act_ms", self.solve_tick_act_ms)):
            v = np.asarray(values)
            has = v.size > 0
            out[f"{name}_mean"] = float(v.mean()) if has else None
            out[f"{name}_p95"] = float(np.percentile(v, 95)) if has else None
            out[f"{name}_max"] = float(v.max()) if has else None
        for name, values in (("act_ms", self.act_ms), ("solve_ms", self.solve_ms)):  # the report's CDFs
            v = np.asarray(values)
            out[f"{name}_quantiles"] = np.percentile(v, QUANTILES).round(5).tolist() if v.size else None
        return out


def summarise_stats(stats: ControllerStats | dict) -> dict[str, float | int | list[float] | None]:
    """The timing fields of a results record, from ControllerStats or from a plain dict with the
    same keys ("act_ms", "solve_ms" lists, "solver_failures"), as a third-party controller may keep."""
    if isinstance(stats, ControllerStats):
        return stats.summary()
    return ControllerStats(act_ms=list(stats.get("act_ms", [])), solve_ms=list(stats.get("solve_ms", [])),
                           solver_failures=int(stats.get("solver_failures", 0))).summary()


class Timer:
    """Context manager appending the elapsed wall time (ms) to a list."""

    def __init__(self, sink: list[float]):
        self.sink = sink

    def __enter__(self) -> Timer:
        self._t0 = time.perf_counter()
        return self

    def __exit__(self, *exc: object) -> None:
        self.sink.append((time.perf_counter() - self._t0) * 1e3)


_blas_limited = False


def limit_blas_threads() -> None:
    """Pin BLAS to one thread: controller math is small matrices, where two threads on two cores
    were measured 30x slower."""
    global _blas_limited
    if not _blas_limited:
        threadpool_limits(limits=1, user_api="blas")
        _blas_limited = True
