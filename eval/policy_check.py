"""`locobench policy check`: does a policy file, under its contract, run on this robot?

First the contract against the robot (known terms, joint names, sizes, a control rate the physics
step divides, the robot it names), then two short episodes, a stand and a walk, watched for falls,
saturated actions and the speed achieved against the one commanded (joints resting on their
limits are reported, not failed: some policies are trained to lean on a stop). A
failing policy is then rerun with one fact of its contract changed at a time (the joint order with
two legs swapped, or by joint type instead of by leg; the action scale x1/4 to x4; the control rate
x1/2 and x2): a change that makes it walk is a measured hint at the mistake, not a guess.
"""

from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from locobench.controllers.policy_contract import PolicyContract, contract_differences, format_values
from locobench.envs.robots import RobotSpec, load_robot

STAND = "flat:vx=0,duration=3"
SATURATED = 0.5  # the share of actions at their clip that fails the check
AT_LIMIT = 0.2  # the share of steps with a joint within LIMIT_MARGIN of its range that is reported
LIMIT_MARGIN = 0.02  # rad
MIN_PROGRESS = 0.6  # achieved / commanded distance on the walk


@dataclass
class Watch:
    """What one episode showed."""

    scenario: str
    fell: bool
    progress: float | None
    saturated: float  # share of actions (steps x joints) at their clip
    at_limit: float  # share of control steps with any joint within LIMIT_MARGIN of its range
    limit_joint: str  # the joint most often there
    error: str | None = None

    def passed(self, walking: bool) -> bool:
        return (self.error is None and not self.fell and self.saturated < SATURATED
                and (not walking or (self.progress is not None and self.progress >= MIN_PROGRESS)))

    def line(self) -> str:
        if self.error:
            return f"{self.scenario}: error: {self.error}"
        progress = "" if self.progress is None else f", {100 * self.progress:.0f} % of the commanded distance"
        return (f"{self.scenario}: {'fell' if self.fell else 'stayed up'}{progress}; "
                f"{100 * self.saturated:.0f} % of actions at their clip, a joint at its limit in "
                f"{100 * self.at_limit:.0f} % of steps" + (f" (mostly {self.limit_joint})" if self.at_limit else ""))


@dataclass
class PolicyCheck:
    problems: list[str] = field(default_factory=list)
    watches: list[Watch] = field(default_factory=list)
    hints: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.problems

    def text(self, policy: str, robot: str) -> str:
        lines = [f"policy check: {policy} on {robot}: {'PASS' if self.ok else 'FAIL'}"]
        lines += [f"  {w.line()}" for w in self.watches]
        lines += [f"  problem: {p}" for p in self.problems]
        lines += [f"  hint: {h}" for h in self.hints]
        return "\n".join(lines)


class _Watched:
    """A controller whose actions and joint positions are counted as the episode runs."""

    def __init__(self, inner: Any, spec: RobotSpec):
        self.inner, self.steps, self.saturated, self.at_limit = inner, 0, 0.0, 0
        self.per_joint = np.zeros(spec.n_joints)
        rng = spec.joint_range
        self.low, self.high = rng[:, 0] + LIMIT_MARGIN, rng[:, 1] - LIMIT_MARGIN
        self.clip = inner.contract.action_clip

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def reset(self, spec: RobotSpec, state: Any) -> None:
        self.inner.reset(spec, state)

    def act(self, state: Any, command: Any) -> Any:
        cmd = self.inner.act(state, command)
        self.steps += 1
        if self.clip is not None:
            self.saturated += float(np.mean(np.abs(self.inner.last_action) >= self.clip))
        there = (state.q <= self.low) | (state.q >= self.high)
        self.per_joint += there
        self.at_limit += bool(there.any())
        return cmd


def _watch(spec: RobotSpec, controller: Any, scenario: str, seed: int) -> Watch:
    from locobench.eval.runner import run_episode

    watched = _Watched(controller, spec)
    record = run_episode(spec, watched, scenario, seed=seed)
    n = max(watched.steps, 1)
    return Watch(scenario, bool(record["fell"]), record.get("progress"), watched.saturated / n,
                 watched.at_limit / n, spec.joint_names[int(np.argmax(watched.per_joint))], record.get("error"))


def _use_contract(ctrl: Any, contract: PolicyContract, spec: RobotSpec) -> None:
    """Run the same network under a changed contract."""
    from locobench.controllers.policy_contract import ActionMap, ObservationBuilder

    ctrl.contract, ctrl.control_dt = contract, contract.control_dt
    ctrl.observe, ctrl.command_of = ObservationBuilder(contract, spec), ActionMap(contract, spec)


def static_problems(contract: PolicyContract, spec: RobotSpec, physics_dt: float) -> list[str]:
    """What is wrong with the contract for this robot before anything runs."""
    problems = []
    ratio = contract.control_dt / physics_dt
    if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
        problems.append(f"control_dt {contract.control_dt:g} s is not a whole number of physics steps "
                        f"({physics_dt:g} s)")
    return problems


def _recorded(ctrl: Any, spec: RobotSpec) -> PolicyContract | None:
    """The contract the policy file itself records (inside it, or a native file's meta); None where
    it records none, or a meta too malformed to say."""
    from locobench.controllers.policy_contract import native_contract

    if ctrl.embedded is not None:
        return ctrl.embedded
    try:
        return None if ctrl.meta is None else native_contract(ctrl.meta, spec)
    except (KeyError, TypeError, ValueError):
        return None


def _walk_scenario(spec: RobotSpec) -> str:
    """A 4 s walk at the speed of the robot's training check (its recipe's flat walk)."""
    from locobench.training.recipe import training_of

    speed = re.search(r"vx=([-+0-9.eE]+)", training_of(spec).check_scenario)
    return f"flat:vx={float(speed.group(1)) if speed else 0.5:g},duration=4"


def _passes(spec: RobotSpec, ctrl: Any, walk: str, seed: int) -> tuple[bool, list[Watch]]:
    stand = _watch(spec, ctrl, STAND, seed)
    if not stand.passed(walking=False):
        return False, [stand]
    walked = _watch(spec, ctrl, walk, seed)
    return walked.passed(walking=True), [stand, walked]


def _slots(contract: PolicyContract, spec: RobotSpec) -> list[tuple[int, int]]:
    """(leg, joint within the leg) of each of the policy's joints, from the robot joint it drives
    (a RobotSpec lists its joints leg by leg, the same number per leg)."""
    from locobench.controllers.policy_contract import joint_index

    per_leg = spec.n_joints // spec.n_legs
    return [(int(i) // per_leg, int(i) % per_leg) for i in joint_index(contract, spec)]


def variants(contract: PolicyContract, spec: RobotSpec) -> list[tuple[str, PolicyContract]]:
    """The contract with one fact changed, each with the hint it would confirm."""
    out: list[tuple[str, PolicyContract]] = []
    slots = _slots(contract, spec)
    where = {slot: k for k, slot in enumerate(slots)}
    legs = spec.leg_names
    for a, b in itertools.combinations(range(spec.n_legs), 2):  # leg a's joints where leg b's were, and back
        order = [where[(b if leg == a else a if leg == b else leg, j)] for leg, j in slots]
        out.append((f"joint order: with the {legs[a]} and {legs[b]} legs' joints swapped in joint_names it walks; "
                    f"the contract's joint order is not the network's", _reorder(contract, order)))
    for label, key in (("by joint type", lambda k: (slots[k][1], slots[k][0])),  # Isaac Lab's order
                       ("by leg", lambda k: slots[k])):
        order = sorted(range(len(slots)), key=key)
        if order != list(range(len(slots))):
            out.append((f"joint order: with joint_names grouped {label} it walks; the network was trained with "
                        f"that grouping", _reorder(contract, order)))
    for factor in (0.25, 0.5, 2.0, 4.0):
        scale = np.asarray(contract.action_scale) * factor
        out.append((f"action scale: at {format_values(scale)} instead of {format_values(contract.action_scale)} it "
                    f"walks",
                    replace(contract, action_scale=_as_scale(scale))))
    physics_dt = float(spec.model.opt.timestep)
    for factor in (0.5, 2.0):
        dt = contract.control_dt * factor
        if static_problems(replace(contract, control_dt=dt), spec, physics_dt):
            continue  # not a rate the physics step divides
        out.append((f"control rate: at control_dt {dt:g} s instead of {contract.control_dt:g} s it walks",
                    replace(contract, control_dt=dt)))
    return out


def _reorder(contract: PolicyContract, order: list[int]) -> PolicyContract:
    """The contract whose k-th joint is the original's order[k]: the names and every per-joint value
    (default, gains, action scale, per-entry scales of the joint terms) move with it."""
    def pick(values: Any) -> Any:
        return None if values is None else tuple(values[i] for i in order)

    def per_joint(value: Any) -> Any:
        return pick(value) if isinstance(value, tuple) else value

    terms = tuple(replace(t, scale=per_joint(t.scale)) if t.name in ("joint_pos", "joint_vel", "last_action") else t
                  for t in contract.observation)
    return replace(contract, joint_names=pick(contract.joint_names), default_joint_pos=pick(contract.default_joint_pos),
                   kp=pick(contract.kp), kd=pick(contract.kd), action_scale=per_joint(contract.action_scale),
                   observation=terms)


def _as_scale(scale: np.ndarray) -> float | tuple[float, ...]:
    return float(scale) if scale.ndim == 0 else tuple(float(v) for v in scale)


def check_policy(policy: str | Path, robot: str | RobotSpec, contract: str | None = None, other_robot: bool = False,
                 seed: int = 0, search: bool = True, trust_code: bool = False) -> PolicyCheck:
    """The verdict on `policy` for `robot` (see the module docstring)."""
    from locobench.controllers.ppo import PPOController

    spec = load_robot(robot)
    report = PolicyCheck()
    try:
        ctrl = PPOController(spec, Path(policy), other_robot=other_robot, contract=contract, trust_code=trust_code)
    except (ValueError, FileNotFoundError) as exc:
        report.problems.append(str(exc))
        if "was trained on robot" in str(exc):
            report.hints.append("wrong robot: check it with --robot set to the robot it names, or pass "
                                "--other-robot to measure a transfer")
        return report
    report.problems += static_problems(ctrl.contract, spec, float(spec.model.opt.timestep))
    if report.problems:
        report.hints.append("control rate: set control_dt to the policy's training rate (a whole number of physics "
                            "steps)")
        return report
    recorded = _recorded(ctrl, spec)
    for what, text in contract_differences(ctrl.contract, recorded, spec) if recorded is not None else []:
        report.problems.append(f"the contract contradicts the file: {text}")
        report.hints.append(f"{what}: the contract given differs from the one the file records; fix whichever is "
                            f"wrong")
    walk = _walk_scenario(spec)
    ok, report.watches = _passes(spec, ctrl, walk, seed)
    if ok:
        return report
    report.problems.append("the policy does not stand and walk under its contract")
    last = report.watches[-1]
    if last.at_limit >= AT_LIMIT:
        report.hints.append(f"{last.limit_joint} sits at its limit in {100 * last.at_limit:.0f} % of steps: joint "
                            f"order, default_joint_pos or the action's sign?")
    if last.saturated >= SATURATED:
        report.hints.append(f"{100 * last.saturated:.0f} % of actions are at their clip: action scale, or an "
                            f"observation scale the network was not trained with?")
    if search:
        for hint, variant in variants(ctrl.contract, spec):
            _use_contract(ctrl, variant, spec)
            if _passes(spec, ctrl, walk, seed)[0]:
                report.hints.append(hint)
                break
        else:
            report.hints.append("no single change of joint order, action scale or control rate makes it walk: "
                                "check the observation terms, their order and scales, and default_joint_pos")
    return report
