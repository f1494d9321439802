"""A policy trained by plain stable-baselines3 on a `gym.make` env, exported to ONNX with its
contract, checked, and scored by the benchmark: the README's "Bring your own policy" in a minute.

    python examples/bring_your_own_policy.py [OUT_DIR]

The training here is 512 steps, far too short to walk (the README's 200k steps is a start), so
`policy check` is expected to say FAIL and why; the export, the contract and the scoring are the
real thing.
"""

import sys
import tempfile
from pathlib import Path

import gymnasium as gym
import locobench.envs  # noqa: F401  (registers the env ids)
from locobench.controllers.policy_contract import read_contract, sidecar_path
from locobench.eval.cli import main
from stable_baselines3 import PPO

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp())
model = PPO("MlpPolicy", gym.make("locobench/QuadrupedFlat-v0"), n_steps=256, batch_size=64, n_epochs=1, seed=0)
model.learn(total_timesteps=512)
model.save(out / "sb3_policy.zip")

onnx = out / "policy.onnx"
assert main(["export", "--checkpoint", str(out / "sb3_policy.zip"), "--robot", "quadruped", "--format", "onnx",
             "--out", str(onnx)]) == 0
contract = read_contract(sidecar_path(onnx))
print(f"contract: {contract.robot}, {contract.control_dt} s, {contract.obs_size} inputs "
      f"({', '.join(t.name for t in contract.observation)})")
verdict = main(["policy", "check", str(onnx), "--robot", "quadruped"])
print(f"policy check exit status: {verdict}")
sys.exit(main(["eval", "--robot", "quadruped", "--controller", f"ppo:policy={onnx}", "--scenario",
               "flat:vx=0.5,duration=2", "--episodes", "1", "--out", str(out / "scored"), "--no-progress"]))
