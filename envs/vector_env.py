"""LocomotionVectorEnv: the native batched env behind gym.make_vec(..., "vector_entry_point").

Many MjData in one process, observations and rewards computed with numpy over the batch. Env i
reset with seed s + i behaves exactly like a LocomotionEnv reset with seed s + i. Autoreset follows
gymnasium's default (next step): the step after an episode ends resets that env and returns its
first observation with reward 0.
"""

from __future__ import annotations

import numbers
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from locobench.envs.core import LocomotionCore
from locobench.envs.locomotion_env import RENDER_MODES, action_space, make_config, observation_space
from locobench.envs.rendering import DEFAULT_CAMERA, SlotRenderer


class LocomotionVectorEnv(VectorEnv):
    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.NEXT_STEP, "render_fps": 50}

    def __init__(self, num_envs: int = 16, render_mode: str | None = None, max_episode_steps: int | None = None,
                 width: int = 640, height: int = 480, camera: str | int = DEFAULT_CAMERA, **kwargs: Any):
        """`max_episode_steps` (what gym.make_vec passes from the registration or its own argument)
        truncates episodes after that many steps, as gym.make's TimeLimit does for the single env
        (`max_episode_s` still applies: whichever comes first)."""
        if render_mode is not None and render_mode != "rgb_array":
            raise ValueError(f"render_mode {render_mode!r} not supported by the vector env; use 'rgb_array' "
                             f"(of {', '.join(RENDER_MODES)} only the single env opens a viewer)")
        if isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral) or num_envs < 1:
            raise ValueError(f"num_envs must be a whole number >= 1, got {num_envs!r}")
        renderer = SlotRenderer(render_mode, width, height, camera) if render_mode else None
        if max_episode_steps is not None:
            if isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, numbers.Integral) \
                    or max_episode_steps < 1:
                raise ValueError(f"max_episode_steps must be a whole number >= 1, got {max_episode_steps!r}")
        self.core = LocomotionCore(make_config(**kwargs), num_envs=num_envs)
        if max_episode_steps is not None:  # as gym.make's TimeLimit: whichever limit comes first
            self.core.max_steps = min(self.core.max_steps, int(max_episode_steps))
        self.num_envs = num_envs
        self.robot = self.core.spec
        self.single_observation_space = observation_space(self.core)
        self.single_action_space = action_space(self.core)
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self.render_mode = render_mode
        if renderer is not None:
            renderer.camera_id(self.core.slots[0].model)  # a camera the model lacks is named now
        self._renderer = renderer
        self._needs_reset = np.zeros(num_envs, dtype=bool)
        self._started = False

    def reset(self, *, seed: int | list[int | None] | None = None, options: dict | None = None):
        """Seed s gives env i the seed s + i (gymnasium's convention); a list seeds each env."""
        n = self.num_envs
        integral = isinstance(seed, numbers.Integral)
        super().reset(seed=int(seed) if integral else None)
        if seed is None and not self._started:
            seeds = [int(s) for s in self.np_random.integers(2**63, size=n)]
        elif integral:
            seeds = [int(seed) + i for i in range(n)]
        elif seed is None:
            seeds = [None] * n
        else:
            if len(seed) != n:
                raise ValueError(f"got {len(seed)} seeds for {n} envs")
            seeds = list(seed)
        for i, s in enumerate(seeds):
            if s is not None:
                self.core.seed(i, s)
            self.core.reset(i)
        self._started = True
        self._needs_reset[:] = False
        self.core.derive()
        return self.core.observations(), {}

    def step(self, actions):
        core, resetting = self.core, self._needs_reset.copy()
        if not self._started:
            raise RuntimeError("call reset() before step()")
        contact_before = core.foot_contact.copy()
        core.step(actions, active=~resetting)
        for i in np.flatnonzero(resetting):
            core.reset(i)
            contact_before[i] = core.foot_contact[i]
        obs, rewards, fell, truncated = core.evaluate(contact_before, stepped=~resetting)
        fell[resetting], truncated[resetting], rewards[resetting] = False, False, 0.0
        self._needs_reset = fell | truncated
        if core.diverged.any():  # gymnasium's vector info: a value per env and a mask of where it is set
            return obs, rewards, fell, truncated, {"diverged": core.diverged.copy(), "_diverged": core.diverged.copy()}
        return obs, rewards, fell, truncated, {}

    def render(self):
        if self._renderer is None:
            gym.logger.warn("render() called without render_mode='rgb_array'")
            return None
        slot = self.core.slots[0]
        return self._renderer.render(slot.model, slot.data)

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
