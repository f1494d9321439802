"""RL stepping of the batched core: same-step autoreset and episode statistics, for the adapters.

Stable-baselines3 and rsl-rl both expect an env that resets a finished episode inside the step
that ended it and returns the new episode's first observation (the last one separately, to
bootstrap a time-out). This wraps LocomotionCore that way, once, for both adapters.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from locobench.envs.core import EnvConfig, LocomotionCore


@dataclass
class BatchStep:
    obs: dict[str, np.ndarray]  # {"policy": (N, actor), "critic": (N, privileged)}
    reward: np.ndarray  # (N,)
    terminated: np.ndarray  # (N,) bool: a fall
    truncated: np.ndarray  # (N,) bool: the time limit, without a fall (bootstrap these)
    final_obs: dict[str, np.ndarray]  # the last observation of each env that finished (rows of done envs)
    finished: list[tuple[int, float, int]] = field(default_factory=list)  # (env, return, length) of ended episodes

    @property
    def done(self) -> np.ndarray:
        return self.terminated | self.truncated


class BatchedTask:
    """N episodes of one EnvConfig with same-step autoreset; env i is seeded with seed + i."""

    def __init__(self, config: EnvConfig, num_envs: int, seed: int = 0):
        self.core = LocomotionCore(replace(config, privileged_obs=True), num_envs)
        self.num_envs = num_envs
        self.returns = np.zeros(num_envs)
        self.lengths = np.zeros(num_envs, dtype=np.int64)
        self.on_step: Callable[[int], None] | None = None  # called with the env steps taken (progress bars)
        self.reset(seed)

    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        for i in range(self.num_envs):
            if seed is not None:
                self.core.seed(i, seed + i)
            self.core.reset(i)
        self.returns[:] = 0.0
        self.lengths[:] = 0
        self.core.derive()
        self.obs = self.core.observations()
        return self.obs

    def step(self, actions: np.ndarray) -> BatchStep:
        core = self.core
        contact_before = core.foot_contact.copy()
        core.step(actions)
        obs, reward, fell, truncated = core.evaluate(contact_before)
        truncated = truncated & ~fell
        done = fell | truncated
        self.returns += reward
        self.lengths += 1
        finished: list[tuple[int, float, int]] = []
        final = {k: v[done].copy() for k, v in obs.items()}
        if done.any():
            for i in np.flatnonzero(done):
                finished.append((int(i), float(self.returns[i]), int(self.lengths[i])))
                core.reset(i)
                self.returns[i], self.lengths[i] = 0.0, 0
            core.derive()
            obs = core.observations()
        self.obs = obs
        if self.on_step is not None:
            self.on_step(self.num_envs)
        return BatchStep(obs, reward, fell, truncated, final, finished)
