"""run_episode: one controller, one robot, one scenario, one seed -> one results.jsonl record."""

from __future__ import annotations

import time
import traceback
from dataclasses import asdict
from importlib.metadata import PackageNotFoundError, version
from typing import Any

import numpy as np
from locobench.controllers.base import Controller, ControllerStats, summarise_stats
from locobench.controllers.registry import make_controller, split_controller
from locobench.envs.locomotion_env import LocomotionEnv
from locobench.envs.robots import RobotSpec, load_robot
from locobench.eval.metrics import EpisodeTrace, TrackingRule, cost_of_transport, heading_velocity
from locobench.eval.scenarios import PROTOCOL_VERSION, Scenario, parse_scenario
from locobench.eval.sensor_noise import SensorNoise

GRAVITY = 9.81
TIMINGS = ("sync", "realtime")
TRACKING = TrackingRule()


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


def locobench_version() -> str:
    try:
        return version("locobench")
    except PackageNotFoundError:
        return "unknown"


def failed_record(robot: str, controller: str, scenario: str, seed: int, quick: bool, error: str,
                  terrain_info: str = "map", timing: str = "sync") -> dict[str, Any]:
    """The record of an episode that could not even start (every results.jsonl field present)."""
    record: dict[str, Any] = {
        "robot": robot, "controller": controller, "controller_options": {}, "scenario": scenario, "params": {},
        "seed": seed, "success": False, "fell": False, "fall_time_s": None, "duration_s": 0.0, "distance_m": 0.0,
        "vel_rmse": None, "yaw_rate_rmse": None, "cost_of_transport": None,
        **summarise_stats(ControllerStats()),
        "state_source": "true", "terrain_info": terrain_info, "terrain_offered": terrain_info, "timing": timing,
        "wall_s": 0.0,
        "locobench_version": locobench_version(), "protocol": PROTOCOL_VERSION, "quick": quick, "failure": "error",
        "error": error,
    }
    return record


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
) -> dict[str, Any]:
    """Run one episode and return its record (every field of DESIGN.md's results.jsonl).

    A controller or env error ends the episode as a failure with the error in `error`, so a sweep
    keeps going; the controller's own solver failures are in `solver_failures`. With `frames`, a
    rendered frame is appended every `frame_dt` seconds of simulated time.
    `terrain_info="blind"` gives the controller no terrain map. `timing="realtime"` makes each
    command act only after the wall time its act() took (rounded up to physics steps), as on a
    robot whose controller computes while the world moves on; "sync" (default) waits for it.
    """
    check_run_labels(terrain_info, timing)
    wall0 = time.perf_counter()
    spec = load_robot(robot)
    scen = scenario if isinstance(scenario, Scenario) else parse_scenario(scenario, spec, quick=quick)
    if isinstance(controller, str):
        ctrl_text = controller
        ctrl_options = split_controller(controller)[1]
        ctrl = make_controller(controller, spec)
    else:
        ctrl, ctrl_text, ctrl_options = controller, controller.name, {}
    info = terrain_label(ctrl, terrain_info)
    env = LocomotionEnv(robot=spec, action_mode="motor", control_dt=ctrl.control_dt, measure_energy=True,
                        render_mode=render_mode, terrain_info=info, **scen.env_kwargs)
    env.reset(seed=seed)
    draws = env.episode_draws()
    sensors = SensorNoise(scen.params.get("noise", 0.0), seed)  # what the controller reads
    state = env.robot_state()
    realtime = timing == "realtime"
    delays: list[int] = []  # realtime: physics steps each command waited for its compute
    busy_until, held = 0, 0  # realtime: the physics step the controller's last computation ends at
    start = state.base_pos.copy()
    ctrl.reset(spec, sensors.noisy(state))
    trace = EpisodeTrace()
    fell, reached, error = False, False, None
    next_frame = 0.0
    goal_x = env.terrain.goal_x if scen.name == "terrain" else None
    try:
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
                delay_s = time.perf_counter() - t_act if realtime else 0.0
                if realtime:
                    delays.append(env.delay_steps(delay_s))
                    busy_until = env.physics_step + delays[-1]
                # no obs/reward: the controller reads state
                terminated, truncated = env.advance(joint_command, delay_s=delay_s)
            state = env.robot_state()
            v = heading_velocity(state.base_rot, state.base_lin_vel_world)
            trace.add(state.time, command, v[:2], float(state.base_ang_vel_world[2]))
            if frames is not None and state.time >= next_frame - 1e-9:
                frames.append(env.render())
                next_frame += frame_dt
            if terminated:
                fell = True
                break
            if goal_x is not None and state.base_pos[0] >= goal_x:
                reached = True
                break
            if truncated:
                break
    except Exception as exc:  # a crashing controller is a failed episode, not a lost sweep
        error = f"{type(exc).__name__}: {exc}"
        traceback.print_exc()
    finally:
        contact = env.contact_metrics()
        env.close()
    vel_rmse, yaw_rmse = trace.tracking_rmse()
    distance = float(np.linalg.norm(state.base_pos[:2] - start[:2]))
    sim_t = env.time
    failure = _failure(scen, trace, fell, error, reached)
    linear_progress, yaw_progress = trace.progress()
    cycle_rmse = trace.cycle_rmse(scen.cycle_s)
    record: dict[str, Any] = {
        "robot": spec.name,
        "controller": ctrl_text,
        "controller_options": ctrl_options,
        "scenario": scen.text,
        "params": scen.params,
        "seed": seed,
        "success": failure is None,
        "failure": failure,  # None, "fell", "error", "timeout", or why the command was not tracked
        "fell": fell,
        "fall_time_s": sim_t if fell else None,
        "duration_s": sim_t,
        "distance_m": distance,
        "vel_rmse": vel_rmse,
        # the same errors averaged over each gait cycle: what success reads (README "Scenarios")
        "vel_rmse_cycle": cycle_rmse[0],
        "yaw_rate_rmse_cycle": cycle_rmse[1],
        "yaw_rate_rmse": yaw_rmse,
        "progress": linear_progress,  # distance along the command / commanded distance (None: none commanded)
        "yaw_progress": yaw_progress,
        "cost_of_transport": cost_of_transport(env.mechanical_energy, spec.total_mass, GRAVITY, distance),
        # heat in the windings (sum R/K^2 tau^2 dt, the reference robot's motor constants) per m g d
        "electrical_cost_of_transport": cost_of_transport(contact.copper_heat_j, spec.total_mass, GRAVITY, distance),
        **{k: v for k, v in asdict(contact).items() if k != "copper_heat_j"},
        **summarise_stats(ctrl.stats),
        "state_source": state.source,
        "terrain_info": info,  # what the controller read: "map" only if it was offered one and uses it
        "terrain_offered": terrain_info,
        "timing": timing,
        "command_delay_ms_mean": (1e3 * env.physics_dt * float(np.mean(delays))) if delays else 0.0,
        "command_delay_ms_max": (1e3 * env.physics_dt * max(delays)) if delays else 0.0,
        "ticks_held": held,  # realtime: control ticks skipped because act() was still running
        **draws,
        "wall_s": time.perf_counter() - wall0,
        "locobench_version": locobench_version(),
        "protocol": PROTOCOL_VERSION,  # what the scenario string meant (eval/scenarios.py)
        "quick": quick,
        "error": error,
    }
    if scen.name == "terrain":
        record["reached_goal"] = reached
        record["goal_x"] = goal_x
    if scen.name == "push":
        record["impulse_Ns"] = spec.total_mass * scen.params["dv"]
    return record


def _failure(scen: Scenario, trace: EpisodeTrace, fell: bool, error: str | None, reached: bool) -> str | None:
    """None if the episode did its task (README "Scenarios"), else what it missed. An episode that
    did not fall, err or reach a terrain goal ran to its time limit."""
    name = scen.name
    if error is not None:
        return "error"
    if fell:
        return "fell"
    if name == "terrain":
        return None if reached else "timeout"
    if name == "flat":
        return TRACKING.walking_failure(trace, scen.cycle_s)
    if name == "push":
        return TRACKING.resume_failure(trace)
    return None
