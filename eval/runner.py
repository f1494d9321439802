"""One episode: a controller, a robot, a scenario and a seed -> one results.jsonl record.

`run(spec)` runs an `EpisodeSpec` (what sweeps send their workers) and returns its typed
`EpisodeRecord`; `run_episode(...)` is the same for Python callers, with a robot, controller or
scenario given as an object too, and returns the record as a dict. A controller named by import
path (`package.module:Factory`) runs in a process of its own (eval/plugin_host.py) and receives only
the RobotState and command, so a plug-in cannot read the simulator.
"""

from __future__ import annotations

import os
import platform
import time
import traceback
from functools import cache
from typing import Any

import numpy as np
from locobench.controllers.base import Controller, summarise_stats
from locobench.controllers.registry import is_import_path, make_controller, split_controller
from locobench.envs.locomotion_env import LocomotionEnv
from locobench.envs.robots import RobotSpec, load_robot
from locobench.eval.code_identity import CodeIdentity, package_version
from locobench.eval.episode import EpisodeRecord, EpisodeSpec
from locobench.eval.metrics import EpisodeTrace, cost_of_transport, heading_velocity
from locobench.eval.scenarios import EpisodeEnd, Scenario, parse_scenario
from locobench.eval.sensor_noise import SensorNoise

GRAVITY = 9.81
TIMINGS = ("sync", "realtime")


def check_run_labels(terrain_info: str, timing: str) -> None:
    from locobench.envs.core import TERRAIN_INFO

    if terrain_info not in TERRAIN_INFO:
        raise ValueError(f"unknown terrain_info {terrain_info!r}; expected one of: {', '.join(TERRAIN_INFO)}")
    if timing not in TIMINGS:
        raise ValueError(f"unknown timing {timing!r}; expected one of: {', '.join(TIMINGS)}")


def terrain_label(controller: object, terrain_info: str) -> str:
    """What the controller read of the terrain: "map" only if it was given the map and uses one
    (a controller says so with `uses_terrain_map`; one that does not say is taken to use it)."""
    return "map" if terrain_info == "map" and getattr(controller, "uses_terrain_map", True) else "blind"


@cache
def cpu_model() -> str:
    """This machine's CPU and core count (realtime records depend on them)."""
    name = platform.processor() or "unknown CPU"
    try:
        for line in open("/proc/cpuinfo").read().splitlines():
            if line.startswith("model name"):
                name = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{name}, {os.cpu_count()} cores"


def build_controller(text: str, spec: RobotSpec) -> Controller:
    """A controller string's controller: built-ins in this process, plug-ins in a process of their own."""
    if is_import_path(split_controller(text)[0]):
        from locobench.eval.plugin_host import PluginController

        return PluginController(text, spec)
    return make_controller(text, spec)


def run(spec: EpisodeSpec, render_mode: str | None = None, frames: list | None = None,
        frame_dt: float = 0.02) -> EpisodeRecord:
    """Run one episode. A controller or env error ends it as a failure with the error in `error`, so
    a sweep keeps going; the controller's own solver failures are in `solver_failures`."""
    robot = load_robot(spec.robot)
    scen = parse_scenario(spec.scenario, robot, quick=spec.quick)
    return _run(robot, spec.controller, scen, spec, render_mode, frames, frame_dt)


def run_episode(
    robot: str | RobotSpec,
    controller: str | Controller,
    scenario: str | Scenario,
    seed: int = 0,
    quick: bool = False,
    render_mode: str | None = None,
    frames: list | None = None,
    frame_dt: float = 0.02,
    terrain_info: str = "map",
    timing: str = "sync",
    code: CodeIdentity | None = None,
) -> dict[str, Any]:
    """Run one episode and return its record (README "Outputs" lists the fields).

    `terrain_info="blind"` gives the controller no terrain map. `timing="realtime"` makes each
    command act only after the wall time its act() took (rounded up to physics steps), as on a
    robot whose controller computes while the world moves on; "sync" (default) waits for it. With
    `frames`, a rendered frame is appended every `frame_dt` seconds of simulated time. `code` is the
    identity to record (sweeps give it; eval/provenance.py).
    """
    check_run_labels(terrain_info, timing)
    spec_robot = load_robot(robot)
    scen = scenario if isinstance(scenario, Scenario) else parse_scenario(scenario, spec_robot, quick=quick)
    text = controller if isinstance(controller, str) else controller.name
    spec = EpisodeSpec(spec_robot.ref or spec_robot.name, text, scen.text, seed, quick, terrain_info, timing,
                       code or CodeIdentity())
    return _run(spec_robot, controller, scen, spec, render_mode, frames, frame_dt).as_dict()


def _run(robot: RobotSpec, controller: str | Controller, scen: Scenario, spec: EpisodeSpec,
         render_mode: str | None, frames: list | None, frame_dt: float) -> EpisodeRecord:
    check_run_labels(spec.terrain_info, spec.timing)
    wall0 = time.perf_counter()
    ctrl = build_controller(controller, robot) if isinstance(controller, str) else controller
    try:
        return _episode(robot, ctrl, controller, scen, spec, render_mode, frames, frame_dt, wall0)
    finally:
        if isinstance(controller, str) and hasattr(ctrl, "close"):  # built here: a plug-in's process
            ctrl.close()


def _episode(robot: RobotSpec, ctrl: Controller, controller: str | Controller, scen: Scenario, spec: EpisodeSpec,
             render_mode: str | None, frames: list | None, frame_dt: float, wall0: float) -> EpisodeRecord:
    options = split_controller(controller)[1] if isinstance(controller, str) else {}
    info = terrain_label(ctrl, spec.terrain_info)
    env = LocomotionEnv(robot=robot, action_mode="motor", control_dt=ctrl.control_dt, measure_energy=True,
                        render_mode=render_mode, terrain_info=info, **scen.env_kwargs_for(spec.seed))
    env.reset(seed=spec.seed)
    draws = env.episode_draws()
    end_s = scen.end_s(tuple(draws["push_start_s"]))
    sensors = SensorNoise(scen.params.get("noise", 0.0), spec.seed)  # what the controller reads
    state = env.robot_state()
    realtime = spec.timing == "realtime"
    delays: list[int] = []  # realtime: physics steps each command waited for its compute
    busy_until, held = 0, 0  # realtime: the physics step the controller's last computation ends at
    start = state.base_pos.copy()
    trace = EpisodeTrace()
    fell, reached, diverged, error = False, False, False, None
    next_frame = 0.0
    goal_x = scen.goal_x
    try:
        ctrl.reset(robot, sensors.noisy(state))
        while True:
            command = env.core.command[0].copy()
            if realtime and env.physics_step < busy_until:
                # still computing the last command (a single-threaded loop falls behind): no new call
                held += 1
                terminated, truncated = env.hold()
            else:
                seen, wanted = sensors.noisy(state), env.command
                t_act = time.perf_counter()
                joint_command = ctrl.act(seen, wanted)
                # a plug-in's act() is timed in its own process (the pipe is the runner's cost)
                delay_s = getattr(ctrl, "last_act_s", time.perf_counter() - t_act) if realtime else 0.0
                if realtime:
                    delays.append(env.delay_steps(delay_s))
                    busy_until = env.physics_step + delays[-1]
                terminated, truncated = env.advance(joint_command, delay_s=delay_s)  # no obs/reward
            state = env.robot_state()
            v = heading_velocity(state.base_rot, state.base_lin_vel_world)
            trace.add(state.time, command, v[:2], float(state.base_ang_vel_world[2]))
            if frames is not None and state.time >= next_frame - 1e-9:
                frames.append(env.render())
                next_frame += frame_dt
            if terminated:
                diverged = bool(env.core.diverged[0])
                if diverged:  # not the controller's fall: the numbers after it mean nothing
                    error = (f"SimulationDiverged: MuJoCo found a NaN, Inf or huge value in the state at "
                             f"t={state.time:.3f} s")
                else:
                    fell = True
                break
            if goal_x is not None and state.base_pos[0] >= goal_x:
                reached = True
                break
            if truncated or state.time >= end_s - 1e-9:
                break
    except Exception as exc:  # a crashing controller is a failed episode, not a lost sweep
        error = f"{type(exc).__name__}: {exc}"
        traceback.print_exc()
    finally:
        contact = env.contact_metrics()
        env.close()
    stats = summarise_stats(ctrl.stats)
    end = EpisodeEnd(trace, fell, error, reached, float(draws["command_start_s"]), tuple(draws["push_start_s"]))
    failure = scen.failure(end)
    ramp_end = scen.ramp_end_s(end.command_start_s)
    distance = float(np.linalg.norm(state.base_pos[:2] - start[:2]))
    vel_rmse, yaw_rmse = trace.tracking_rmse()
    cycle_rmse = trace.cycle_rmse(scen.cycle_s, ramp_end)
    progress, yaw_progress = trace.progress(ramp_end)
    achieved = trace.achieved(ramp_end)
    sim_t = env.time
    record = EpisodeRecord(
        robot=spec.robot, controller=spec.controller, scenario=scen.text, seed=spec.seed, controller_options=options,
        params=scen.params, quick=spec.quick, state_source=state.source, terrain_info=info,
        terrain_offered=spec.terrain_info, timing=spec.timing, code=spec.code.as_dict(),
        locobench_version=package_version(),
        success=failure is None, failure=failure, fell=fell, fall_time_s=sim_t if fell else None, error=error,
        duration_s=sim_t, distance_m=distance, wall_s=time.perf_counter() - wall0,
        commanded=[float(scen.params.get(k, 0.0)) for k in ("vx", "vy", "yaw")],
        achieved=None if achieved[0] is None else list(achieved),
        progress=progress, yaw_progress=yaw_progress, vel_rmse=vel_rmse, yaw_rate_rmse=yaw_rmse,
        vel_rmse_cycle=cycle_rmse[0], yaw_rate_rmse_cycle=cycle_rmse[1],
        cost_of_transport=cost_of_transport(env.mechanical_energy, robot.total_mass, GRAVITY, distance),
        # the motors' electrical energy (mechanical power plus copper loss, none regenerated) per m g d
        electrical_cost_of_transport=cost_of_transport(contact.electrical_energy_j, robot.total_mass, GRAVITY,
                                                       distance),
        touchdown_count=contact.touchdown_count, touchdown_speed_median=contact.touchdown_speed_median,
        touchdown_speed_max=contact.touchdown_speed_max, touchdown_impulse_median=contact.touchdown_impulse_median,
        peak_force_bw=contact.peak_force_bw, penetration_p95_mm=contact.penetration_p95_mm,
        penetration_max_mm=contact.penetration_max_mm, leg_penetration_max_mm=contact.leg_penetration_max_mm,
        slip_speed_median=contact.slip_speed_median, slip_speed_p95=contact.slip_speed_p95,
        slip_events=contact.slip_events, envelope_frac=contact.envelope_frac,
        **stats,
        act_in="plugin" if hasattr(ctrl, "last_act_s") else "runner", machine=cpu_model() if realtime else None,
        command_delay_ms_mean=(1e3 * env.physics_dt * float(np.mean(delays))) if delays else 0.0,
        command_delay_ms_max=(1e3 * env.physics_dt * max(delays)) if delays else 0.0,
        ticks_held=held, friction=draws["friction"], push_start_s=list(draws["push_start_s"]),
        command_start_s=draws["command_start_s"], extra=scen.measures(end, robot),
    )
    return record.unmeasured() if diverged else record


def failed_record(spec: EpisodeSpec, error: str, lost: bool = False) -> dict[str, Any]:
    """The results.jsonl line of an episode that produced none (every field present)."""
    return EpisodeRecord.failed(spec, error, lost).as_dict()
