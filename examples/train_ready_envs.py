"""The envs from any Gymnasium library: one env, the native batched env, and the privileged groups.

    python examples/train_ready_envs.py
"""

import gymnasium as gym
import locobench.envs  # noqa: F401  (registers locobench/QuadrupedFlat-v0 and the other ids)
import numpy as np

# one env, position actions in [-1, 1] around the home pose (what RL policies output)
env = gym.make("locobench/QuadrupedPush-v0", command={"vx": 0.5})
obs, info = env.reset(seed=0)
for _ in range(50):
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample() * 0.2)
print("single env: obs", obs.shape, "reward", round(reward, 4), "t", info["time"])

# 64 episodes stepped in one process, numpy over the batch (not 64 Python envs)
vec = gym.make_vec("locobench/BipedFlat-v0", num_envs=64, vectorization_mode="vector_entry_point")
obs, _ = vec.reset(seed=0)
obs, rewards, terminated, truncated, _ = vec.step(np.zeros(vec.action_space.shape))
print("batched env: obs", obs.shape, "rewards", rewards.shape)

# asymmetric actor-critic: {"policy": proprioception, "critic": privileged state + height scan}
env = gym.make("locobench/QuadrupedTerrain-v0", privileged_obs=True)
obs, _ = env.reset(seed=0)
print("groups:", {k: v.shape for k, v in obs.items()})
