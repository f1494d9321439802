"""The two types an evaluation passes between processes: the episode to run (built once, in the
main process, with its resume key) and the record a worker returns for it (one results.jsonl line).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any

from locobench.eval.code_identity import CodeIdentity
from locobench.eval.scenarios import PROTOCOL_VERSION

# robot, controller, scenario, seed, quick, terrain offered, timing, protocol, source, model, policy
EpisodeKey = tuple[str, str, str, int, bool, str, str, int, str, str, str]


@dataclass(frozen=True)
class EpisodeSpec:
    """One episode to run. Its key says what answers it: a record with the same key (the same code,
    robot model and policy file; `code` from eval/provenance.py) is that episode, already run."""

    robot: str
    controller: str
    scenario: str
    seed: int
    quick: bool = False
    terrain_info: str = "map"  # what the controller is offered: "map" or "blind" (records: terrain_offered)
    timing: str = "sync"  # "sync" (the sim waits for act()) or "realtime" (commands act after act()'s wall time)
    code: CodeIdentity = CodeIdentity()

    @property
    def key(self) -> EpisodeKey:
        return (self.robot, self.controller, self.scenario, self.seed, self.quick, self.terrain_info, self.timing,
                PROTOCOL_VERSION, self.code.source, self.code.model, self.code.policy)

    def with_seed(self, seed: int) -> EpisodeSpec:
        return replace(self, seed=seed)


def record_key(record: dict[str, Any]) -> EpisodeKey:
    """The key of the episode a results.jsonl line answers (a line of another protocol, or one that
    names no code, answers no episode of this version)."""
    code = CodeIdentity.from_dict(record.get("code")) or CodeIdentity()
    return (record["robot"], record["controller"], record["scenario"], int(record["seed"]),
            bool(record.get("quick", False)), record.get("terrain_offered", "map"), record.get("timing", "sync"),
            int(record.get("protocol", 1)), code.source, code.model, code.policy)


# what an episode measured of the robot (EpisodeRecord.unmeasured empties them)
MOTION_FIELDS = ("distance_m", "achieved", "progress", "yaw_progress", "vel_rmse", "yaw_rate_rmse", "vel_rmse_cycle",
                 "yaw_rate_rmse_cycle", "cost_of_transport", "electrical_cost_of_transport", "touchdown_count",
                 "touchdown_speed_median", "touchdown_speed_max", "touchdown_impulse_median", "peak_force_bw",
                 "penetration_p95_mm", "penetration_max_mm", "leg_penetration_max_mm", "slip_speed_median",
                 "slip_speed_p95", "slip_events", "envelope_frac")


@dataclass
class EpisodeRecord:
    """What one episode measured (README "Outputs" lists every field). `success` is the scenario's
    own rule (eval/scenarios.py); tracking fields are None where the episode gave nothing to measure."""

    # what ran
    robot: str
    controller: str
    scenario: str
    seed: int
    controller_options: dict[str, Any] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)
    quick: bool = False
    state_source: str = "true"
    terrain_info: str = "map"  # what the controller read: "map" only if it was offered one and uses it
    terrain_offered: str = "map"
    timing: str = "sync"
    protocol: int = PROTOCOL_VERSION  # what the scenario string meant (eval/scenarios.py)
    code: dict[str, Any] = field(default_factory=dict)  # CodeIdentity: commit, dirty, version and hashes
    locobench_version: str = "unknown"
    # outcome
    success: bool = False
    failure: str | None = "error"  # None, "fell", "error", "timeout", or why the command was not tracked
    fell: bool = False
    fall_time_s: float | None = None
    error: str | None = None
    lost: bool = False  # the machine lost the episode (a worker died): it says nothing about the controller
    duration_s: float = 0.0
    distance_m: float = 0.0
    wall_s: float = 0.0
    # tracking: what was asked and what was done
    commanded: list[float] | None = None  # (vx, vy, yaw rate) after the ramp
    achieved: list[float | None] | None = None  # mean heading-frame (vx, vy, yaw rate) after the ramp
    progress: float | None = None  # distance along the command after the ramp / commanded distance
    yaw_progress: float | None = None
    vel_rmse: float | None = None  # raw forward + lateral error after the first second (m/s)
    yaw_rate_rmse: float | None = None
    vel_rmse_cycle: float | None = None  # the errors averaged over each gait cycle: what success reads
    yaw_rate_rmse_cycle: float | None = None
    # energy and contact (envs/metering.py)
    cost_of_transport: float | None = None
    electrical_cost_of_transport: float | None = None
    touchdown_count: int = 0
    touchdown_speed_median: float | None = None
    touchdown_speed_max: float | None = None
    touchdown_impulse_median: float | None = None
    peak_force_bw: list[float] | None = None
    penetration_p95_mm: float | None = None
    penetration_max_mm: float = 0.0
    leg_penetration_max_mm: float = 0.0
    slip_speed_median: float | None = None
    slip_speed_p95: float | None = None
    slip_events: int = 0
    envelope_frac: float = 0.0
    # the controller's clock and solver (controllers/base.py ControllerStats.summary)
    solver_failures: int = 0
    act_ms_mean: float | None = None
    act_ms_p95: float | None = None
    act_ms_max: float | None = None
    solve_ms_mean: float | None = None
    solve_ms_p95: float | None = None
    solve_ms_max: float | None = None
    solve_tick_act_ms_mean: float | None = None
    solve_tick_act_ms_p95: float | None = None
    solve_tick_act_ms_max: float | None = None
    act_ms_quantiles: list[float] | None = None
    solve_ms_quantiles: list[float] | None = None
    act_in: str = "runner"  # where act() was timed: "runner" (in-process) or "plugin" (its own process)
    machine: str | None = None  # realtime: the CPU its act() times were measured on
    command_delay_ms_mean: float = 0.0
    command_delay_ms_max: float = 0.0
    ticks_held: int = 0  # realtime: control ticks skipped because act() was still running
    # what the seed drew
    friction: float | None = None
    push_start_s: list[float] = field(default_factory=list)
    command_start_s: float | None = None
    # what the scenario adds (push: impulse_Ns, resume_error, recovery_time_s; terrain: reached_goal, goal_x)
    extra: dict[str, Any] = field(default_factory=dict)

    def unmeasured(self) -> EpisodeRecord:
        """This record with every measurement of the robot's motion, energy and contact back at its
        empty value: after a diverged simulation those numbers describe a broken state, not the
        controller. What ran, the outcome, the clock, the controller's own stats and the draws stay."""
        empty = EpisodeRecord(self.robot, self.controller, self.scenario, self.seed)
        return replace(self, **{name: getattr(empty, name) for name in MOTION_FIELDS}, extra={})

    def as_dict(self) -> dict[str, Any]:
        """The results.jsonl line: every field, with the scenario's own ones at the top level."""
        out = asdict(self)
        out.update(out.pop("extra"))
        if not out["lost"]:
            del out["lost"]
        return out

    @classmethod
    def failed(cls, spec: EpisodeSpec, error: str, lost: bool = False) -> EpisodeRecord:
        """The record of an episode that produced none: it could not start (a controller that cannot be
        built: the controller failed) or the machine lost it (`lost`: says nothing about the controller)."""
        from locobench.eval.code_identity import package_version

        return cls(spec.robot, spec.controller, spec.scenario, spec.seed, quick=spec.quick,
                   terrain_info=spec.terrain_info, terrain_offered=spec.terrain_info, timing=spec.timing,
                   code=spec.code.as_dict(), locobench_version=package_version(), error=error, lost=lost)
