"""`locobench train` end to end, both frameworks and both robots (CI-sized), and resuming."""

import json

import pytest
import torch
from locobench.controllers import make_controller
from locobench.eval.cli import main
from locobench.eval.runner import run_episode


@pytest.mark.parametrize("framework", ["rsl_rl", "sb3"])
@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_train_writes_a_policy_the_ppo_controller_runs(tmp_path, robot, framework):
    out = tmp_path / "run"
    args = ["train", "--robot", robot, "--framework", framework, "--steps", "768", "--num-envs", "16",
            "--out", str(out), "--no-eval"]
    assert main(args) == 0
    summary = json.loads((out / "train.json").read_text())
    assert summary["iterations"] == 2 and summary["env_steps"] == 768
    ctrl = make_controller("ppo", robot, policy=str(out / "policy.pt"))
    record = run_episode(robot, ctrl, "flat:vx=0,duration=0.5", seed=0)
    assert record["error"] is None and record["act_ms_p95"] > 0


def test_rsl_rl_resume_continues_from_the_saved_iteration(tmp_path):
    first = tmp_path / "first"
    assert main(["train", "--robot", "quadruped", "--steps", "768", "--num-envs", "16", "--out", str(first),
                 "--no-eval"]) == 0
    checkpoints = sorted((first / "logs").glob("model_*.pt"))
    assert checkpoints, "rsl-rl wrote no checkpoint"
    saved = torch.load(checkpoints[-1], map_location="cpu", weights_only=False)
    second = tmp_path / "second"
    assert main(["train", "--robot", "quadruped", "--steps", "768", "--num-envs", "16", "--out", str(second),
                 "--resume", str(checkpoints[-1]), "--no-eval"]) == 0
    summary = json.loads((second / "train.json").read_text())
    assert summary["iterations"] == saved["iter"] + 2  # two more iterations on top of the saved ones


def test_train_rejects_bad_values(tmp_path, capsys):
    assert main(["train", "--robot", "hexapod", "--out", str(tmp_path)]) == 2
    assert "hexapod" in capsys.readouterr().err
