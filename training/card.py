"""Policy cards: what a shipped policy is, how it was made, and what it does on the benchmark.

A policy trained in several sittings (`locobench train --resume`, sometimes with the training
defaults changed in between) lists every segment: its command, iterations, wall time and the
commit whose defaults it ran, so the card says exactly how to make the policy again.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class TrainingSegment:
    """One sitting of a training run."""

    command: str  # the `locobench train ...` line
    first_iteration: int
    last_iteration: int
    wall_s: float
    commit: str  # the commit whose code and defaults this segment ran
    note: str = ""  # what changed from the previous segment, how it ended


FINAL_METRICS = ("Training/mean_reward", "Training/mean_episode_length", "Model/mean_policy_std", "Loss/value")
# rsl-rl-lib 5.x logged these under other names; a run trained with it (the shipped policies') still reads
OLD_TAGS = {"Train/mean_reward": "Training/mean_reward", "Train/mean_episode_length": "Training/mean_episode_length",
            "Policy/mean_std": "Model/mean_policy_std"}


def final_training_metrics(log_dir: Path, up_to_step: int, tags: tuple[str, ...] = FINAL_METRICS) -> dict[str, float]:
    """The last value of each tag logged at or before iteration `up_to_step` (the shipped one), over
    a run's rsl-rl TensorBoard event files (all its segments): a card's final training metrics."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    last: dict[str, tuple[int, float]] = {}
    for events in sorted(Path(log_dir).glob("events.out.tfevents.*")):
        acc = EventAccumulator(str(events), size_guidance={"scalars": 0})
        acc.Reload()
        for logged in acc.Tags()["scalars"]:
            tag = OLD_TAGS.get(logged, logged)
            if tag not in tags:
                continue
            points = [p for p in acc.Scalars(logged) if p.step <= up_to_step]
            if points and (tag not in last or points[-1].step >= last[tag][0]):
                last[tag] = (points[-1].step, float(points[-1].value))
    if not last:
        raise ValueError(f"no training metrics up to iteration {up_to_step} in {log_dir} (an rsl-rl run's logs/)")
    return {tag: round(value, 4) for tag, (_, value) in sorted(last.items())}


def policy_card(summary: dict[str, Any], records: list[dict[str, Any]], command: str | None = None,
                segments: list[TrainingSegment] | None = None) -> str:
    """Markdown card from a policy's meta (or a `locobench train` summary) and `locobench eval`
    records. Give `command` for a run in one sitting, or `segments` for one trained in several."""
    if (command is None) == (segments is None):
        raise ValueError("give the training command or its segments (exactly one)")
    wall = summary["wall_s"] if segments is None else sum(s.wall_s for s in segments)
    wall_text = "unknown" if wall is None else f"{wall / 60:.1f} min"
    lines = [f"# {summary['robot']} PPO policy ({summary['framework']})", ""]
    if segments is None:
        lines.append(f"- trained with: `{command}`")
    lines += [
        f"- environment steps: {summary['env_steps']:,} ({summary['iterations']} iterations), seed {summary['seed']}",
        f"- wall time: {wall_text} on {summary['machine']}",
        f"- task: {summary['task']}; final training metrics: {summary.get('metrics', {})}",
        f"- control: {1 / summary['control_dt']:.0f} Hz position targets, evaluated at the benchmark's 0.002 s physics",
    ]
    if segments is not None:
        lines += ["", "## Training segments", "",
                  "| iterations | command | commit | wall (min) | notes |", "|---|---|---|---|---|"]
        for s in segments:
            lines.append(f"| {s.first_iteration}–{s.last_iteration} | `{s.command}` | `{s.commit}` | "
                         f"{s.wall_s / 60:.1f} | {s.note or '–'} |")
    lines += ["", "## Benchmark results (`locobench eval`, one seed)", "",
              "| scenario | success | vel RMSE (m/s) | fall time (s) |", "|---|---|---|---|"]
    for r in records:
        vel = "–" if r["vel_rmse"] is None else f"{r['vel_rmse']:.3f}"
        fall = "–" if r["fall_time_s"] is None else f"{r['fall_time_s']:.2f}"
        lines.append(f"| `{r['scenario']}` | {'yes' if r['success'] else 'no'} | {vel} | {fall} |")
    return "\n".join(lines) + "\n"


def ship_policy(policy: Path, segments: list[TrainingSegment], out_dir: Path | None = None,
                seed: int = 0, log_dir: Path | None = None) -> str:
    """Copy policy.pt to the default-policy place (assets/policies/<robot>.pt), evaluate it on
    the robot's card scenarios (RobotTraining.card_scenarios) and write its card (<robot>.md) next to
    it; returns the card. With the run's `log_dir`, the card's training metrics are the
    TensorBoard log's last values."""
    from locobench.controllers.ppo import PPOController, load_policy, shipped_policy
    from locobench.envs.robots import load_robot
    from locobench.eval.runner import run_episode
    from locobench.training.recipe import training_of

    _, meta = load_policy(policy)
    if log_dir is not None:
        metrics = final_training_metrics(log_dir, up_to_step=int(meta["iterations"]) - 1)
        meta = {**meta, "metrics": {**meta.get("metrics", {}), **metrics}}
    spec = load_robot(meta["robot"])
    target = shipped_policy(spec) if out_dir is None else out_dir / f"{spec.name}.pt"
    target.parent.mkdir(parents=True, exist_ok=True)
    if Path(policy).resolve() != target.resolve():
        shutil.copyfile(policy, target)
    records = [run_episode(spec, PPOController(spec, target), s, seed=seed) for s in training_of(spec).card_scenarios]
    card = policy_card(meta, records, segments=segments)
    target.with_suffix(".md").write_text(card)
    return card
