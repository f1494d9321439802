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
from locobench.eval.metrics import EpisodeTrace, cost_of_transport, heading_velocity
from locobench.eval.scenarios import Scenario, parse_scenario

GRAVITY = 9.81


def locobench_version() -> str:
    try:
        return version("locobench")
    except PackageNotFoundError:
        return "unknown"


def failed_record(robot: str, controller: str, scenario: str, seed: int, quick: bool, error: str) -> dict[str, Any]:
    """The record of an episode that could not even start (every results.jsonl field present)."""
    record: dict[str, Any] = {
        "robot": robot, "controller": controller, "controller_options": {}, "scenario": scenario, "params": {},
        "seed": seed, "success": False, "fell": False, "fall_time_s": None, "duration_s": 0.0, "distance_m": 0.0,
        "vel_rmse": None, "yaw_rate_rmse": None, "cost_of_transport": None,
        **summarise_stats(ControllerStats()),
        "state_source": "true", "wall_s": 0.0, "locobench_version": locobench_version(), "quick": quick,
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
) -> dict[str, Any]:
    """Run one episode and return its record (every field of DESIGN.md's results.jsonl).

    A controller or env error ends the episode as a failure with the error in `error`, so a sweep
    keeps going; the controller's own solver failures are in `solver_failures`. With `frames`, a
    rendered frame is appended every `frame_dt` seconds of simulated time.
    """
    wall0 = time.perf_counter()
    spec = load_robot(robot)
    scen = scenario if isinstance(scenario, Scenario) else parse_scenario(scenario, spec, quick=quick)
    if isinstance(controller, str):
        ctrl_text = controller
        ctrl_options = split_controller(controller)[1]
        ctrl = make_controller(controller, spec)
    else:
        ctrl, ctrl_text, ctrl_options = controller, controller.name, {}
    env = LocomotionEnv(robot=spec, action_mode="motor", control_dt=ctrl.control_dt, measure_energy=True,
                        render_mode=render_mode, **scen.env_kwargs)
    env.reset(seed=seed)
    state = env.robot_state()
    start = state.base_pos.copy()
    ctrl.reset(spec, state)
    trace = EpisodeTrace()
    fell, reached, timed_out, error = False, False, False, None
    next_frame = 0.0
    goal_x = env.terrain.goal_x if scen.name == "terrain" else None
    try:
        while True:
            command = env.core.command[0].copy()
            joint_command = ctrl.act(state, env.command)
            terminated, truncated = env.advance(joint_command)  # no obs/reward: the controller reads state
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
                timed_out = True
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
    success = not fell and error is None and (reached if scen.name == "terrain" else timed_out)
    record: dict[str, Any] = {
        "robot": spec.name,
        "controller": ctrl_text,
        "controller_options": ctrl_options,
        "scenario": scen.text,
        "params": scen.params,
        "seed": seed,
        "success": bool(success),
        "fell": fell,
        "fall_time_s": sim_t if fell else None,
        "duration_s": sim_t,
        "distance_m": distance,
        "vel_rmse": vel_rmse,
        "yaw_rate_rmse": yaw_rmse,
        "cost_of_transport": cost_of_transport(env.mechanical_energy, spec.total_mass, GRAVITY, distance),
        # heat in the windings (sum R/K^2 tau^2 dt, the reference robot's motor constants) per m g d
        "electrical_cost_of_transport": cost_of_transport(contact.copper_heat_j, spec.total_mass, GRAVITY, distance),
        **{k: v for k, v in asdict(contact).items() if k != "copper_heat_j"},
        **summarise_stats(ctrl.stats),
        "state_source": state.source,
        "wall_s": time.perf_counter() - wall0,
        "locobench_version": locobench_version(),
        "quick": quick,
        "error": error,
    }
    if scen.name == "terrain":
        record["reached_goal"] = reached
        record["goal_x"] = goal_x
    if scen.name == "push":
        record["impulse_Ns"] = spec.total_mass * scen.params["dv"]
    return record
