"""PPO training on the batched env (stable-baselines3, rsl-rl-lib): see the PPO issue."""
