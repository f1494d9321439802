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
from locobench.envs.rewards import OTHER_TERMS, SQUARED_TERMS
from locobench.training.curriculum import CurriculumState, TerrainCurriculum


@dataclass
class BatchStep:
    obs: dict[str, np.ndarray]  # {"policy": (N, actor), "critic": (N, privileged)}
    reward: np.ndarray  # (N,)
    terminated: np.ndarray  # (N,) bool: a fall
    truncated: np.ndarray  # (N,) bool: the time limit, without a fall (bootstrap these)
    final_obs: dict[str, np.ndarray]  # the last observation of each env that finished (rows of done envs)
    finished: list[tuple[int, float, int]] = field(default_factory=list)  # (env, return, length) of ended episodes
    finished_terms: np.ndarray | None = None  # (len(finished), n_terms): each ended episode's weighted term sums

    @property
    def done(self) -> np.ndarray:
        return self.terminated | self.truncated


class BatchedTask:
    """N episodes of one EnvConfig with same-step autoreset; env i is seeded with seed + i.

    With a `curriculum`, every episode's terrain comes from it (the config's terrain is unused)."""

    TERM_NAMES = SQUARED_TERMS + OTHER_TERMS

    def __init__(self, config: EnvConfig, num_envs: int, seed: int = 0,
                 curriculum: TerrainCurriculum | None = None):
        self.core = LocomotionCore(replace(config, privileged_obs=True), num_envs)
        self.num_envs = num_envs
        self.curriculum = None if curriculum is None else CurriculumState(curriculum, num_envs)
        self.returns = np.zeros(num_envs)
        self.lengths = np.zeros(num_envs, dtype=np.int64)
        cfg = self.core.config
        # reward bookkeeping per term: weight * dt, as total_reward applies it (before any clipping)
        self._term_scale = None if cfg.reward is None else cfg.reward.weights() * self.core.control_dt
        self.term_sums = np.zeros((num_envs, len(self.TERM_NAMES)))
        self.max_x = np.zeros(num_envs)  # furthest base x this episode (what the curriculum promotes on)
        self.on_step: Callable[[int], None] | None = None  # called with the env steps taken (progress bars)
        self.reset(seed)

    def _reset_env(self, i: int) -> None:
        if self.curriculum is None:
            self.core.reset(i)
        else:
            self.core.reset(i, self.curriculum.terrain(i), self.curriculum.command(i))

    def reset(self, seed: int | None = None) -> dict[str, np.ndarray]:
        for i in range(self.num_envs):
            if seed is not None:
                self.core.seed(i, seed + i)
            self._reset_env(i)
        self.returns[:] = 0.0
        self.lengths[:] = 0
        self.term_sums[:] = 0.0
        self.max_x[:] = self.core.qpos[:, 0]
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
        diverged = core.diverged.copy()
        if self._term_scale is not None:  # a diverged row's terms are the blown-up state's: not logged
            self.term_sums += np.where(diverged[:, None], 0.0, core.reward_terms * self._term_scale)
        np.maximum(self.max_x, np.where(diverged, self.max_x, core.qpos[:, 0]), out=self.max_x)
        finished: list[tuple[int, float, int]] = []
        finished_terms = None
        final = {k: v[done].copy() for k, v in obs.items()}
        if done.any():
            ended = np.flatnonzero(done)
            finished_terms = self.term_sums[ended].copy()
            for i in ended:
                finished.append((int(i), float(self.returns[i]), int(self.lengths[i])))
                if self.curriculum is not None and not diverged[i]:  # a blow-up says nothing of the level
                    self.curriculum.episode_ended(i, bool(fell[i]), float(self.max_x[i]))
                self._reset_env(i)
                self.returns[i], self.lengths[i] = 0.0, 0
                self.term_sums[i] = 0.0
                self.max_x[i] = core.qpos[i, 0]
            core.derive()
            obs = core.observations()
        self.obs = obs
        if self.on_step is not None:
            self.on_step(self.num_envs)
        return BatchStep(obs, reward, fell, truncated, final, finished, finished_terms)

    def episode_log(self, out: BatchStep) -> dict[str, float]:
        """Means over the episodes that ended in this step, and the curriculum's levels: the keys
        rsl-rl (extras["log"]) and the SB3 adapter log."""
        if not out.finished:
            return {}
        log = {"/episode_return": float(np.mean([r for _, r, _ in out.finished])),
               "/episode_length": float(np.mean([n for _, _, n in out.finished]))}
        if out.finished_terms is not None:
            means = out.finished_terms.mean(axis=0)
            log.update({f"/reward_{name}": float(v) for name, v, w in
                        zip(self.TERM_NAMES, means, self._term_scale, strict=True) if w != 0.0})
        if self.curriculum is not None:
            log.update({f"/terrain_level_{t}": v for t, v in self.curriculum.mean_level().items()})
        return log
