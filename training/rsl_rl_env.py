"""An rsl-rl-lib 5.x VecEnv over the batched core: TensorDict groups "policy" and "critic"."""

from __future__ import annotations

import numpy as np
import torch
from locobench.envs.core import EnvConfig
from locobench.training.batched import BatchedTask
from locobench.training.curriculum import TerrainCurriculum
from rsl_rl.env import VecEnv
from tensordict import TensorDict


class LocomotionRslRlVecEnv(VecEnv):
    """rsl-rl's VecEnv: `step` returns (obs, rewards, dones, extras) with extras["time_outs"]
    (truncations to bootstrap) and extras["log"] (episode means, keys starting with "/")."""

    def __init__(self, config: EnvConfig, num_envs: int, seed: int = 0, device: str = "cpu",
                 curriculum: TerrainCurriculum | None = None):
        self.task = BatchedTask(config, num_envs, seed, curriculum)
        core = self.task.core
        self.num_envs = num_envs
        self.num_actions = core.n_action
        self.max_episode_length = core.max_steps
        self.device = device
        self.cfg = {"env": repr(core.config)}

    @property
    def episode_length_buf(self) -> torch.Tensor:
        return torch.as_tensor(self.task.core.episode_steps, device=self.device)

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        """rsl-rl may spread episode starts over the time limit (init_at_random_ep_len)."""
        steps = value.detach().cpu().numpy().astype(np.int64)
        self.task.core.episode_steps[:] = steps
        self.task.lengths[:] = steps

    def _tensordict(self, obs: dict[str, np.ndarray]) -> TensorDict:
        return TensorDict({k: torch.as_tensor(v, device=self.device) for k, v in obs.items()},
                          batch_size=[self.num_envs], device=self.device)

    def get_observations(self) -> TensorDict:
        return self._tensordict(self.task.obs)

    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        out = self.task.step(actions.detach().cpu().numpy().astype(np.float64))
        extras: dict = {"time_outs": torch.as_tensor(out.truncated, device=self.device)}
        log = self.task.episode_log(out)
        if log:
            extras["log"] = log
        reward = torch.as_tensor(out.reward, dtype=torch.float32, device=self.device)
        dones = torch.as_tensor(out.done, device=self.device).to(torch.long)
        return self._tensordict(out.obs), reward, dones, extras
