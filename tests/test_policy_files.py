"""Bring your own policy: ONNX and TorchScript out and in, contracts that map by joint name, and
`policy check` catching the usual mistakes."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch
from locobench.controllers.policy_contract import (
    PolicyContract,
    native_contract,
    read_contract,
    shipped_contracts,
    sidecar_path,
)
from locobench.controllers.ppo import PolicyNetwork, PPOController, load_policy, save_policy, shipped_policy
from locobench.envs import LocomotionEnv, load_robot
from locobench.envs.types import Command
from locobench.eval.cli import main
from locobench.eval.runner import run_episode

ROBOTS = ("quadruped", "biped")
WALK = "flat:vx=0.4,duration=3"
NOT_COMPARED = ("controller", "controller_options", "code", "wall_s", "act_ms", "solve", "quantiles")  # names, timing


def _outcome(record: dict) -> dict:
    """A record without the controller's name, the code identity and wall-clock timings."""
    return {k: v for k, v in record.items() if not any(k.startswith(n) or n in k for n in NOT_COMPARED)}


@pytest.fixture(scope="module")
def exported(tmp_path_factory) -> dict[tuple[str, str], Path]:
    """The shipped policies as TorchScript and ONNX files, written by `locobench export`."""
    out = tmp_path_factory.mktemp("exported")
    files = {}
    for robot in ROBOTS:
        for fmt, suffix in (("torchscript", ".ts"), ("onnx", ".onnx")):
            path = out / fmt / f"{robot}{suffix}"
            assert main(["export", "--policy", robot, "--format", fmt, "--out", str(path)]) == 0
            files[robot, fmt] = path
    return files


def _observations(robot: str, n: int = 1000) -> np.ndarray:
    """n observations the native controller fed its network on walks (recorded)."""
    spec = load_robot(robot)
    ctrl = PPOController(spec)
    seen = []
    builder = ctrl.observe

    def recording(state, command, last):
        obs = builder(state, command, last)
        seen.append(obs)
        return obs

    ctrl.observe = recording
    ctrl.observe.reset = builder.reset
    while len(seen) < n:
        run_episode(spec, ctrl, "flat:vx=0.4,duration=10", seed=len(seen))
    return np.array(seen[:n])


@pytest.mark.parametrize("robot", ROBOTS)
def test_exported_files_give_the_native_networks_actions_on_1000_recorded_observations(robot, exported):
    from locobench.controllers.policy_files import open_policy

    obs = _observations(robot)
    network, _ = load_policy(shipped_policy(load_robot(robot)))
    with torch.no_grad():
        native = network(torch.as_tensor(obs)).numpy()
    for fmt in ("torchscript", "onnx"):
        runner, contract, _ = open_policy(exported[robot, fmt], trust_code=True)
        assert contract == native_contract(load_policy(shipped_policy(load_robot(robot)))[1], load_robot(robot))
        actions = np.array([runner(o) for o in obs])
        assert np.max(np.abs(actions - native)) <= 1e-5, fmt


@pytest.mark.parametrize("robot", ROBOTS)
def test_eval_of_the_torchscript_file_gives_the_native_records_and_onnx_the_same_outcome(robot, exported):
    spec = load_robot(robot)
    native = run_episode(spec, PPOController(spec), WALK, seed=1)
    script = run_episode(spec, PPOController(spec, exported[robot, "torchscript"], trust_code=True), WALK, seed=1)
    onnx = run_episode(spec, PPOController(spec, exported[robot, "onnx"]), WALK, seed=1)
    assert native["success"] and native["distance_m"] > 0.5
    assert len(_outcome(native)) > 30 and _outcome(script) == _outcome(native)
    assert onnx["success"] == native["success"]
    assert onnx["distance_m"] == pytest.approx(native["distance_m"], rel=0.01)


def _permuted_reexport(robot: str, out: Path) -> tuple[Path, PolicyContract]:
    """The shipped network rewired to read its joints grouped by type (every leg's first joint, then
    every leg's second, ...: a permutation that is not its own inverse) and its joint velocities at
    twice the scale, and to output its actions in that order, written with the contract that says so."""
    spec = load_robot(robot)
    network, meta = load_policy(shipped_policy(spec))
    contract = native_contract(meta, spec)
    per_leg = spec.n_joints // spec.n_legs
    order = [leg * per_leg + j for j in range(per_leg) for leg in range(spec.n_legs)]  # new joint k: old order[k]
    assert [order[i] for i in order] != list(range(spec.n_joints))
    entries, columns = [], []
    offset = 0
    for term in contract.observation:  # the input index each new entry reads, and the factor on it
        size = contract.term_size(term)
        idx = [offset + order[k] for k in range(size)] if size == spec.n_joints else list(range(offset, offset + size))
        entries += idx
        columns += [2.0 if term.name == "joint_vel" else 1.0] * size
        offset += size
    rewired = PolicyNetwork(contract.obs_size, spec.n_joints, network.hidden, network.activation)
    rewired.load_state_dict(network.state_dict())
    with torch.no_grad():
        factor = torch.tensor(columns)
        rewired.obs_mean.copy_(network.obs_mean[entries] * factor)
        rewired.obs_scale.copy_(network.obs_scale[entries] * factor)
        first, last = rewired.linear_layers()[0], rewired.linear_layers()[-1]
        first.weight.copy_(network.linear_layers()[0].weight[:, entries])
        last.weight.copy_(network.linear_layers()[-1].weight[order])
        last.bias.copy_(network.linear_layers()[-1].bias[order])
    terms = tuple(replace(t, scale=t.scale * 2) if t.name == "joint_vel" else t for t in contract.observation)
    names = tuple(f"j{k}" for k in range(spec.n_joints))  # the policy's own joint names, mapped to the robot's
    joint_map = {names[k]: spec.joint_names[order[k]] for k in range(spec.n_joints)}
    new = replace(contract, joint_names=names, joint_map=joint_map,
                  default_joint_pos=tuple(contract.default_joint_pos[i] for i in order),
                  kp=tuple(contract.kp[i] for i in order), kd=tuple(contract.kd[i] for i in order),
                  observation=terms)
    path = out / f"{robot}_permuted.pt"
    save_policy(path, rewired, meta)
    sidecar_path(path).write_text(new.dumps())
    return path, new


@pytest.mark.parametrize("robot", ROBOTS)
def test_a_policy_with_permuted_joints_and_other_scales_runs_the_same_episode_under_its_contract(robot, tmp_path):
    spec = load_robot(robot)
    path, contract = _permuted_reexport(robot, tmp_path)
    original, permuted = PPOController(spec), PPOController(spec, path, contract=sidecar_path(path))
    assert permuted.contract == contract and contract.joint_names != tuple(spec.joint_names)
    env = LocomotionEnv(robot=robot, action_mode="motor", control_dt=0.02, command={"vx": 0.4})
    env.reset(seed=2)
    original.reset(spec, env.robot_state())
    permuted.reset(spec, env.robot_state())
    for _ in range(50):  # on the same states, the same joint commands for the same joints
        state = env.robot_state()
        a, b = original.act(state, Command(0.4)), permuted.act(state, Command(0.4))
        np.testing.assert_allclose(b.q_des, a.q_des, atol=1e-5)
        np.testing.assert_array_equal(b.kp, a.kp)
        env.advance(a)
    first, second = run_episode(spec, original, WALK, seed=1), run_episode(spec, permuted, WALK, seed=1)
    assert first["success"] and second["success"]
    assert second["distance_m"] == pytest.approx(first["distance_m"], rel=1e-3)


def _fault(contract: PolicyContract, fault: str, spec) -> PolicyContract:
    if fault == "joint order swapped":
        per_leg = spec.n_joints // spec.n_legs
        order = list(range(per_leg, 2 * per_leg)) + list(range(per_leg)) + list(range(2 * per_leg, spec.n_joints))
        return replace(contract, joint_names=tuple(contract.joint_names[i] for i in order))
    if fault == "action scale x4":
        return replace(contract, action_scale=contract.action_scale * 4)
    if fault == "rate x2":
        return replace(contract, control_dt=contract.control_dt * 2)
    return replace(contract, robot="go2")


@pytest.fixture(scope="module")
def bare_torchscript(tmp_path_factory) -> Path:
    """The shipped quadruped network as TorchScript with no contract inside: only what it does shows."""
    path = tmp_path_factory.mktemp("bare") / "quadruped.ts"
    network = load_policy(shipped_policy(load_robot("quadruped")))[0].eval()
    torch.jit.save(torch.jit.trace(network, torch.zeros(1, 47)), str(path))
    return path


@pytest.mark.parametrize("fault,hint", [
    ("joint order swapped", "hint: joint order: with the FL and FR legs' joints swapped in joint_names it walks"),
    ("action scale x4", "hint: action scale: at 0.5 instead of 2 it walks")])
def test_policy_check_finds_a_fault_in_a_file_without_a_contract_by_what_makes_it_walk(
        fault, hint, bare_torchscript, exported, tmp_path, capsys):
    bad = tmp_path / "bad.contract.json"
    bad.write_text(_fault(read_contract(sidecar_path(exported["quadruped", "onnx"])), fault,
                          load_robot("quadruped")).dumps())
    assert main(["policy", "check", str(bare_torchscript), "--robot", "quadruped", "--contract", str(bad),
                 "--trust-code"]) == 1
    out = capsys.readouterr().out
    assert ": FAIL" in out and hint in out and "contradicts the file" not in out, out


@pytest.mark.parametrize("fault,problem,hint", [
    ("joint order swapped", "contradicts the file: joint_names name the robot's joints in another order",
     "hint: joint order"),
    ("action scale x4", "contradicts the file: action_scale is [2, 2,", "hint: action scale"),
    ("rate x2", "contradicts the file: control_dt is 0.04 s, the file records 0.02 s", "hint: control rate"),
    ("wrong robot", "was trained on robot 'go2', not 'quadruped'", "hint: wrong robot")])
def test_policy_check_catches_each_seeded_fault_with_a_hint_naming_it(fault, problem, hint, exported, tmp_path,
                                                                      capsys):
    spec = load_robot("quadruped")
    path = exported["quadruped", "onnx"]
    bad = tmp_path / "bad.contract.json"
    bad.write_text(_fault(read_contract(sidecar_path(path)), fault, spec).dumps())
    assert main(["policy", "check", str(path), "--robot", "quadruped", "--contract", str(bad)]) == 1
    out = capsys.readouterr().out
    assert ": FAIL" in out and problem in out and hint in out, out


def test_the_joint_order_variants_are_the_orders_they_name():
    from locobench.eval.policy_check import variants

    spec = load_robot("go2")
    contract = read_contract("unitree_rl_gym_go2")  # by leg, FL FR RL RR
    by_hint = dict((hint, c) for hint, c in variants(contract, spec))
    by_type = next(c for h, c in by_hint.items() if "grouped by joint type" in h)
    assert by_type.robot_joint_names()[:4] == ("FL_hip_abd", "FR_hip_abd", "RL_hip_abd", "RR_hip_abd")
    assert by_type.default_joint_pos[:4] == (0.1, -0.1, 0.1, -0.1)  # the values moved with their joints
    back = next(c for h, c in variants(by_type, spec) if "grouped by leg" in h)
    assert back.robot_joint_names() == contract.robot_joint_names()
    assert back.default_joint_pos == contract.default_joint_pos
    swapped = next(c for h, c in by_hint.items() if "FL and FR legs" in h)
    assert swapped.robot_joint_names()[:6] == ("FR_hip_abd", "FR_hip_pitch", "FR_knee", "FL_hip_abd", "FL_hip_pitch",
                                               "FL_knee")
    assert not any("grouped by leg" in h for h in by_hint)  # it is grouped by leg already


def test_a_contract_beside_a_file_that_contradicts_the_file_is_refused(exported, tmp_path):
    import shutil

    spec = load_robot("quadruped")
    onnx = tmp_path / "q.onnx"
    shutil.copy(exported["quadruped", "onnx"], onnx)
    contract = read_contract(sidecar_path(exported["quadruped", "onnx"]))
    sidecar_path(onnx).write_text(replace(contract, source="a note").dumps())  # says the same: accepted
    assert PPOController(spec, onnx).contract.source == "a note"
    sidecar_path(onnx).write_text(replace(contract, action_scale=0.25).dumps())
    with pytest.raises(ValueError, match=r"differs from the one the file records \(action_scale is \[0.25"):
        PPOController(spec, onnx)
    native = tmp_path / "native.pt"
    shutil.copy(shipped_policy(spec), native)
    sidecar_path(native).write_text(replace(contract, control_dt=0.04).dumps())
    with pytest.raises(ValueError, match="control_dt is 0.04 s, the file records 0.02 s"):
        PPOController(spec, native)


def test_odd_inputs_are_clear_errors(exported, tmp_path, capsys):
    import onnx
    from locobench.controllers.policy_files import open_policy

    with pytest.raises(FileNotFoundError, match="a directory"):
        PPOController(load_robot("quadruped"), tmp_path)
    model = onnx.load(str(exported["quadruped", "onnx"]))
    split = tmp_path / "split.onnx"
    onnx.save_model(model, str(split), save_as_external_data=True, location="weights.bin", size_threshold=0)
    with pytest.raises(ValueError, match="external data"):
        open_policy(split)
    assert "a policy records its robot; --robot is for --checkpoint" in _one_line_error(
        capsys, "export", "--policy", "quadruped", "--robot", "go2", "--format", "onnx", "--out", str(tmp_path / "x"))


@pytest.mark.parametrize("robot", ["quadruped", "biped", "go2"])
def test_the_shipped_policies_pass_policy_check(robot, capsys):
    assert main(["policy", "check", str(shipped_policy(load_robot(robot))), "--robot", robot]) == 0
    out = capsys.readouterr().out
    assert ": PASS" in out and "stayed up" in out and "% of the commanded distance" in out


def _one_line_error(capsys, *argv: str) -> str:
    assert main(list(argv)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_a_file_of_each_wrong_kind_gets_a_one_line_error_naming_it(exported, tmp_path, capsys):
    onnx = exported["quadruped", "onnx"]
    with pytest.raises(ValueError, match="is an ONNX model, not a locobench-policy-v1 policy: score it with ppo"):
        load_policy(onnx)
    text = tmp_path / "notes.pt"
    text.write_text("hello\n")
    assert "is a text file, not a locobench-policy-v1 policy" in _one_line_error(
        capsys, "eval", "--robot", "quadruped", "--controller", f"ppo:policy={text}", "--out", str(tmp_path / "o"))
    state = tmp_path / "state.pt"
    torch.save(load_policy(shipped_policy(load_robot("quadruped")))[0].state_dict(), state)
    assert "is a bare state_dict" in _one_line_error(
        capsys, "eval", "--robot", "quadruped", "--controller", f"ppo:policy={state}", "--out", str(tmp_path / "o"))
    small = tmp_path / "small.ts"
    torch.jit.save(torch.jit.trace(PolicyNetwork(40, 12, [16]).eval(), torch.zeros(1, 40)), str(small))
    assert "is TorchScript, a program that runs when it loads: pass ppo:trust_code=true" in _one_line_error(
        capsys, "eval", "--robot", "quadruped", "--controller", f"ppo:policy={small}", "--out", str(tmp_path / "o"))
    err = _one_line_error(capsys, "eval", "--robot", "quadruped", "--controller",
                          f"ppo:policy={small},contract={sidecar_path(onnx)},trust_code=true", "--out",
                          str(tmp_path / "o"))
    assert "does not take the 47 inputs its contract's observation has" in err
    contract = _one_line_error(capsys, "eval", "--robot", "quadruped", "--controller",
                               f"ppo:policy={sidecar_path(onnx)}", "--out", str(tmp_path / "o"))
    assert "is a policy contract, not a policy: pass it as contract=" in contract
    bare = tmp_path / "bare.ts"
    torch.jit.save(torch.jit.trace(PolicyNetwork(47, 12, [16]).eval(), torch.zeros(1, 47)), str(bare))
    assert "carries no contract" in _one_line_error(capsys, "eval", "--robot", "quadruped", "--controller",
                                                    f"ppo:policy={bare},trust_code=true", "--out", str(tmp_path / "o"))
    misspelt = tmp_path / "misspelt.contract.json"
    misspelt.write_text(sidecar_path(onnx).read_text().replace('"kp"', '"kpp"'))
    assert "unknown key 'kpp'" in _one_line_error(capsys, "eval", "--robot", "quadruped", "--controller",
                                                  f"ppo:policy={onnx},contract={misspelt}", "--out",
                                                  str(tmp_path / "o"))


def _moved(env: LocomotionEnv, steps: int = 30) -> None:
    rng = np.random.default_rng(0)
    for _ in range(steps):
        env.step(rng.uniform(-0.3, 0.3, env.robot.n_joints))


@pytest.mark.parametrize("name,robot,legs", [("unitree_rl_gym_go2", "go2", ("FL", "FR", "RL", "RR")),
                                             ("playground_go1_joystick", "quadruped", ("FR", "FL", "RR", "RL"))])
def test_the_shipped_conventions_build_their_sources_observation_and_action(name, robot, legs):
    """Their formulas, written out here from the sources' code: legged_gym's compute_observations
    (scaled, clipped at 100, command before the joints) and Playground Go1 Joystick's _get_obs (unscaled,
    command last), each in its own joint order."""
    from locobench.controllers.policy_contract import ActionMap, ObservationBuilder

    spec = load_robot(robot)
    contract = read_contract(name)
    assert name in shipped_contracts() and contract.robot == robot
    env = LocomotionEnv(robot=robot, action_mode="position", command={"vx": 0.5, "vy": -0.2, "yaw": 0.3})
    env.reset(seed=1)
    _moved(env)
    state, command = env.robot_state(), Command(0.5, -0.2, 0.3)
    theirs = [spec.joint_names.index(f"{leg}_{j}") for leg in legs for j in ("hip_abd", "hip_pitch", "knee")]
    default = np.asarray(contract.default_joint_pos)
    last = np.linspace(-1, 1, 12)
    gravity = state.base_rot.T @ np.array([0.0, 0.0, -1.0])
    q, dq = state.q[theirs] - default, state.dq[theirs]
    if name == "unitree_rl_gym_go2":
        expected = np.concatenate([state.base_lin_vel_body * 2.0, state.base_ang_vel_body * 0.25, gravity,
                                   command.as_array() * [2.0, 2.0, 0.25], q, dq * 0.05, last]).clip(-100, 100)
    else:
        expected = np.concatenate([state.base_lin_vel_body, state.base_ang_vel_body, gravity, q, dq, last,
                                   command.as_array()])
    np.testing.assert_allclose(ObservationBuilder(contract, spec)(state, command, last), expected, atol=1e-6)
    action = np.linspace(-0.5, 0.5, 12)
    cmd = ActionMap(contract, spec)(action)
    scale = 0.25 if name == "unitree_rl_gym_go2" else 0.5
    np.testing.assert_allclose(cmd.q_des[theirs], default + scale * action)
    assert np.all(cmd.kp == (20.0 if name == "unitree_rl_gym_go2" else 35.0))


def test_a_policy_trained_by_plain_sb3_is_scored_through_onnx_as_the_readme_says(tmp_path):
    """The README's commands: SB3 PPO on a gym.make id, exported to ONNX with its contract, checked, and
    scored. A 4-update run of 64 steps reports itself so (not the recipe's rollout)."""
    import gymnasium as gym
    from stable_baselines3 import PPO

    model = PPO("MlpPolicy", gym.make("locobench/QuadrupedFlat-v0"), n_steps=64, batch_size=64, n_epochs=1, seed=0)
    model.learn(total_timesteps=256)
    model.save(tmp_path / "sb3_policy.zip")
    onnx = tmp_path / "policy.onnx"
    assert main(["export", "--checkpoint", str(tmp_path / "sb3_policy.zip"), "--robot", "quadruped",
                 "--format", "onnx", "--out", str(onnx)]) == 0
    contract = read_contract(sidecar_path(onnx))
    assert contract.robot == "quadruped" and contract.gait_clock is None
    main(["policy", "check", str(onnx), "--robot", "quadruped"])  # an untrained policy: the verdict may be FAIL
    out = tmp_path / "scored"
    assert main(["eval", "--robot", "quadruped", "--controller", f"ppo:policy={onnx}", "--scenario",
                 "flat:vx=0,duration=1", "--episodes", "1", "--out", str(out), "--no-progress"]) == 0
    assert (out / "results.jsonl").read_text().count("\n") == 1
    meta_policy = tmp_path / "native.pt"
    assert main(["export", "--checkpoint", str(tmp_path / "sb3_policy.zip"), "--robot", "quadruped",
                 "--out", str(meta_policy)]) == 0
    meta = load_policy(meta_policy)[1]
    assert (meta["iterations"], meta["env_steps"]) == (4, 256)


def test_an_onnx_file_is_known_by_its_content_whatever_its_name_and_header(exported, tmp_path):
    """Protobuf's field tags are control bytes: a long ASCII doc string up front is still ONNX, and a
    suffix says nothing."""
    import onnx
    from locobench.controllers.policy_files import file_kind, open_policy

    model = onnx.load(str(exported["quadruped", "onnx"]))
    model.doc_string = "a policy " * 1000
    renamed = tmp_path / "policy.pt"
    onnx.save(model, str(renamed))
    assert file_kind(renamed) == "onnx"
    runner, contract, meta = open_policy(renamed)
    assert contract is not None and meta is None and runner.n_inputs == 47
