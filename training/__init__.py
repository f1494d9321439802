"""locobench.training: PPO on the batched env.

So far: the same-step-autoreset batch (batched.py) and the stable-baselines3 and rsl-rl-lib VecEnv
adapters over it. The `locobench train` command, configs, checkpoints and the shipped policies are
the PPO issue's next steps.
"""
