"""A stable-baselines3 VecEnv over the batched core (not N Python envs)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from locobench.envs.core import EnvConfig
from locobench.envs.locomotion_env import action_space
from locobench.training.batched import BatchedTask
from locobench.training.curriculum import TerrainCurriculum
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvObs, VecEnvStepReturn


class LocomotionSB3VecEnv(VecEnv):
    """Actor observations only (SB3's PPO has one observation for actor and critic)."""

    def __init__(self, config: EnvConfig, num_envs: int, seed: int = 0,
                 curriculum: TerrainCurriculum | None = None):
        self.task = BatchedTask(config, num_envs, seed, curriculum)
        self.last_log: dict[str, float] = {}  # episode_log of the last step that ended episodes
        core = self.task.core
        clip = core.config.observation.clip
        obs_space = gym.spaces.Box(-clip, clip, (core.actor_dim,), np.float32)
        super().__init__(num_envs, obs_space, action_space(core))
        self._actions: np.ndarray | None = None
        self._seed = seed

    def reset(self) -> VecEnvObs:
        return self.task.reset(self._seed)["policy"]

    def seed(self, seed: int | None = None) -> Sequence[None | int]:
        self._seed = 0 if seed is None else int(seed)
        return [self._seed + i for i in range(self.num_envs)]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float64)

    def step_wait(self) -> VecEnvStepReturn:
        out = self.task.step(self._actions)
        done = out.done
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        for row, i in enumerate(np.flatnonzero(done)):
            infos[i]["terminal_observation"] = out.final_obs["policy"][row]
            infos[i]["TimeLimit.truncated"] = bool(out.truncated[i])
        for i, ret, length in out.finished:
            infos[i]["episode"] = {"r": ret, "l": length}
        if out.finished:
            self.last_log = self.task.episode_log(out)
        return out.obs["policy"], out.reward.astype(np.float32), done, infos

    def close(self) -> None:
        pass

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self, attr_name, None) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        raise NotImplementedError(f"{method_name!r}: the batched env has no per-env methods")

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._indices(indices)]

    def _indices(self, indices) -> list[int]:
        if indices is None:
            return list(range(self.num_envs))
        return [indices] if isinstance(indices, int) else list(indices)
