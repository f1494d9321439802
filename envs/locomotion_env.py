"""LocomotionEnv: one robot, one episode, as a gymnasium.Env (the batched core with N = 1)."""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Any

import gymnasium as gym
import numpy as np
from locobench.envs.core import EnvConfig, LocomotionCore
from locobench.envs.metering import MeterSummary
from locobench.envs.rendering import DEFAULT_CAMERA, SlotRenderer, available_render_modes
from locobench.envs.types import Command, JointCommand, RobotState

RENDER_MODES = ("human", "rgb_array")


def make_config(**kwargs: Any) -> EnvConfig:
    """EnvConfig from keyword arguments, naming any unknown one."""
    known = {f.name for f in fields(EnvConfig)}
    unknown = sorted(set(kwargs) - known)
    if unknown:
        raise TypeError(f"unknown env option(s) {unknown}; expected some of: {', '.join(sorted(known))}")
    return EnvConfig(**kwargs)


def observation_space(core: LocomotionCore) -> gym.Space:
    clip = core.config.observation.clip
    actor = gym.spaces.Box(-clip, clip, (core.actor_dim,), np.float32)
    if not core.config.privileged_obs:
        return actor
    critic = gym.spaces.Box(-clip, clip, (core.privileged_dim,), np.float32)
    return gym.spaces.Dict({"policy": actor, "critic": critic})


def action_space(core: LocomotionCore) -> gym.spaces.Box:
    """Position mode: [-1, 1] per joint. Motor mode: the flat JointCommand with physical bounds."""
    spec, nj = core.spec, core.spec.n_joints
    if core.config.action_mode == "position":
        return gym.spaces.Box(-1.0, 1.0, (nj,), np.float32)
    lo = np.concatenate([spec.joint_range[:, 0], np.full(nj, -30.0), np.zeros(nj), np.zeros(nj), -spec.torque_limit])
    hi = np.concatenate([spec.joint_range[:, 1], np.full(nj, 30.0), np.full(nj, 500.0), np.full(nj, 50.0),
                         spec.torque_limit])
    return gym.spaces.Box(lo.astype(np.float32), hi.astype(np.float32), dtype=np.float32)


class LocomotionEnv(gym.Env):
    """A legged robot walking to a velocity command, with optional pushes and terrain.

    Keyword arguments are the fields of `EnvConfig` (robot, task, control_dt, action_mode, command,
    push, terrain, max_episode_s, friction, ...), plus render_mode and, as Gymnasium's MuJoCo envs
    have them, the frame's `width` and `height` and the `camera` (name or id; default the robot's
    tracking camera). Model-based controllers use action_mode="motor" and read `robot_state()`; RL
    uses the default position mode.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 50}

    def __init__(self, render_mode: str | None = None, width: int = 640, height: int = 480,
                 camera: str | int = DEFAULT_CAMERA, **kwargs: Any):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(f"unknown render_mode {render_mode!r}; expected one of: {', '.join(RENDER_MODES)}")
        renderer = SlotRenderer(render_mode, width, height, camera) if render_mode else None  # checks first
        self.core = LocomotionCore(make_config(**kwargs), num_envs=1)
        self.config = self.core.config
        self.robot = self.core.spec  # RobotSpec (env.spec is gymnasium's EnvSpec)
        self.observation_space = observation_space(self.core)
        self.action_space = action_space(self.core)
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.core.control_dt),
                         "render_modes": available_render_modes()}
        if renderer is not None:
            renderer.camera_id(self.core.slots[0].model)  # a camera the model lacks is named now
        self._renderer = renderer
        self._started = False

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.core.seed(0, seed)
        elif not self._started:  # first reset without a seed: draw one from gymnasium's generator
            self.core.seed(0, int(self.np_random.integers(2**63)))
        self.core.reset(0)
        self.core.derive()
        self._started = True
        if self.render_mode == "human":
            self.render()
        return _row(self.core.observations()), self._info()

    def step(self, action):
        core = self.core
        if not self._started:
            raise RuntimeError("call reset() before step()")
        contact_before = core.foot_contact.copy()
        action = np.asarray(action, dtype=np.float64)
        core.step(action.reshape(1, -1) if action.ndim == 1 else action)
        obs, reward, fell, truncated = core.evaluate(contact_before)
        if self.render_mode == "human":
            self.render()
        return _row(obs), float(reward[0]), bool(fell[0]), bool(truncated[0]), self._info()

    def _info(self) -> dict[str, Any]:
        slot = self.core.slots[0]
        return {"time": slot.step * self.core.physics_dt, "command": self.core.command[0].copy(),
                "push_force": slot.push_force.copy(), "diverged": bool(self.core.diverged[0])}

    # ---- what model-based controllers and the runner use --------------------------------------
    def robot_state(self) -> RobotState:
        return self.core.robot_state(0)

    @property
    def command(self) -> Command:
        return self.core.current_command(0)

    def advance(self, command: JointCommand, delay_s: float = 0.0) -> tuple[bool, bool]:
        """Step control_dt under a JointCommand (motor mode) and return (terminated, truncated).

        The control-loop path: no observation or reward is computed (a model-based controller reads
        `robot_state()` instead), which makes it several times cheaper than step() at 500 Hz. Use one
        of step() or advance() per episode: advance() does not keep the reward's history.
        The command acts `delay_s` (rounded up to physics steps; plus any command_latency_s) after
        the call; until then the previous one does (the runner's realtime timing: compute time).
        """
        if not (math.isfinite(delay_s) and delay_s >= 0):
            raise ValueError(f"delay_s must be a finite number >= 0, got {delay_s!r}")
        if self.config.action_mode != "motor":
            raise ValueError(f"advance() takes a JointCommand: make the env with action_mode='motor', "
                             f"not {self.config.action_mode!r}")
        if not self._started:
            raise RuntimeError("call reset() before advance()")
        self.core.step(command.flat()[None], delay_steps=self.delay_steps(delay_s))
        if self.render_mode == "human":
            self.render()
        return bool(self.core.terminated()[0]), bool(self.core.truncated()[0])

    def hold(self) -> tuple[bool, bool]:
        """Step control_dt with no new command (the last one keeps acting); (terminated, truncated)."""
        if not self._started:
            raise RuntimeError("call reset() before hold()")
        self.core.hold()
        if self.render_mode == "human":
            self.render()
        return bool(self.core.terminated()[0]), bool(self.core.truncated()[0])

    @property
    def physics_step(self) -> int:
        """Physics steps since reset."""
        return self.core.slots[0].step

    def delay_steps(self, delay_s: float) -> int:
        """Physics steps that cover delay_s (a command cannot act between steps)."""
        return self.core.delay_steps(delay_s)

    def episode_draws(self) -> dict[str, Any]:
        """What this episode's seed drew that a record should show: the ground friction, the push
        start times and when the command starts (call after reset, before stepping)."""
        slot = self.core.slots[0]
        dt = self.core.physics_dt
        return {"friction": float(slot.friction), "push_start_s": [p.start_step * dt for p in slot.pushes.queue],
                "command_start_s": float(slot.command.t_change)}

    @property
    def physics_dt(self) -> float:
        return self.core.physics_dt

    @property
    def terrain(self):
        return self.core.slots[0].terrain

    @property
    def model(self):
        return self.core.slots[0].model

    @property
    def data(self):
        return self.core.slots[0].data

    @property
    def time(self) -> float:
        return self.core.slots[0].step * self.core.physics_dt

    @property
    def mechanical_energy(self) -> float:
        """J of |tau . dq| integrated this episode (with measure_energy=True)."""
        return self.core.slots[0].energy

    def contact_metrics(self) -> MeterSummary:
        """Touch-down speed, penetration, slip, envelope time and copper heat of this episode
        (with measure_energy=True; envs/metering.py)."""
        meter = self.core.slots[0].meter
        if meter is None:
            raise RuntimeError("contact_metrics() needs an env made with measure_energy=True")
        return meter.summary()

    def base_height_above_terrain(self) -> float:
        return float(self.core.qpos[0, 2] - self.core.base_terrain_height[0])

    def render(self):
        if self._renderer is None:
            gym.logger.warn("render() called without a render_mode")
            return None
        return self._renderer.render(self.model, self.data)

    def close(self):
        if self._renderer is not None:
            self._renderer.close()


def _row(obs):
    if isinstance(obs, dict):
        return {k: v[0] for k, v in obs.items()}
    return obs[0]
