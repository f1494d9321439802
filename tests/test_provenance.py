"""Records traced to code: each names the commit and the hashes of the source its episode ran, the
robot model and the policy; editing any of them reruns those episodes and only those; `report
--strict` refuses a directory that mixes code; one eval owns an output directory at a time."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import mujoco
import pytest
from locobench.controllers.registry import factory_module
from locobench.eval import provenance, sweep
from locobench.eval.audit import audit
from locobench.eval.cli import main
from locobench.eval.episode import EpisodeSpec
from locobench.eval.provenance import code_identity, episode_modules
from locobench.eval.sweep import identified, run_sweep

LOADED = """
import sys
from locobench.eval.runner import run_episode
record = run_episode("quadruped", sys.argv[1], "flat:vx=0.3,duration=0.3", seed=0)
assert record["error"] is None, record["error"]
print("\\n".join(sorted(m for m in sys.modules if m == "locobench" or m.startswith("locobench."))))
"""


@pytest.mark.parametrize("controller", ["stand", "convex_mpc", "ppo", "lip_dcm"])
def test_every_module_an_episode_loads_is_in_the_hashed_closure(controller):
    loaded = subprocess.run([sys.executable, "-c", LOADED, controller], capture_output=True, text=True, timeout=600,
                            check=True).stdout.split()
    hashed = set(provenance._sources("quadruped", controller)[0])  # what the record's source hash reads
    files = {name: provenance._module_file(name) for name in loaded}
    missing = sorted(name for name, path in files.items() if path is not None and path not in hashed)
    assert not missing, missing
    assert provenance._module_file("locobench.robots.quadruped") in hashed  # the robot's own module
    assert "locobench.controllers.stepping" not in loaded or controller != "ppo"


def test_a_controllers_closure_holds_its_own_code_and_not_the_others():
    ppo = {name for name, _ in episode_modules(factory_module("ppo"))}
    mpc = {name for name, _ in episode_modules(factory_module("convex_mpc"))}
    assert "locobench.controllers.stepping" in mpc and "locobench.controllers.stepping" not in ppo
    assert "locobench.controllers.ppo" in ppo and "locobench.controllers.ppo" not in mpc
    assert "locobench.eval.runner" in ppo & mpc and "locobench.eval.report" not in ppo | mpc


def test_training_code_and_type_checking_imports_are_not_episode_code(tmp_path):
    """A robot module's training() imports the training recipe, and its `if TYPE_CHECKING:` block
    names the profile and benchmark types: an episode runs neither, so editing a recipe must not
    rerun the full preset's evaluations."""
    training = provenance._module_file("locobench.training.recipe").parent
    for controller in ("stand", "convex_mpc", "ppo"):
        hashed = provenance._sources("quadruped", controller)[0]
        assert provenance._module_file("locobench.robots.quadruped") in hashed
        assert not [p for p in hashed if p.is_relative_to(training)], controller
    module = tmp_path / "typed.py"
    module.write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import locobench.eval.report\n"
                      "else:\n    import locobench.eval.stats\n\ndef f():\n    import locobench.eval.seeds\n")
    assert provenance._imports(module, "typed", False) == {"locobench.eval.stats", "locobench.eval.seeds"}


def _edit(monkeypatch, tmp_path: Path, module: str) -> None:
    """The checkout as if `module`'s source had been edited (a comment appended): the closure reads
    the copy, and this process counts as one that loaded it (workers=1 runs episodes here)."""
    real = provenance._module_file
    path = real(module)
    copy = tmp_path / path.name
    copy.write_text(path.read_text() + "\n_EDITED = True\n")
    monkeypatch.setattr(provenance, "_module_file", lambda name: copy if name == module else real(name))
    provenance.module_closure.cache_clear()
    monkeypatch.setattr(sweep, "_seen_source", {})


def test_a_reworded_comment_or_docstring_is_the_same_code_and_a_changed_line_is_not(tmp_path):
    path = provenance._module_file("locobench.controllers.stand")
    text = path.read_text()
    variants = {"comment": text + "\n# a note\n", "docstring": text.replace('"""', '"""Reworded. ', 1),
                "code": text.replace("kp_scale: float = 1.0", "kp_scale: float = 1.5")}
    hashes = {}
    for name, variant in {"original": text, **variants}.items():
        copy = tmp_path / name / path.name
        copy.parent.mkdir()
        copy.write_text(variant)
        hashes[name] = provenance._digest([copy], None)
    assert variants["code"] != text and variants["docstring"] != text
    assert hashes["original"] == hashes["comment"] == hashes["docstring"] != hashes["code"]


def test_an_edit_during_a_run_stops_it_instead_of_recording_new_code_under_the_old_key(tmp_path, monkeypatch):
    out = tmp_path / "out"
    run_sweep([_spec("stand")], out, progress=False)  # this process has loaded stand's code
    real = provenance._module_file
    path = real("locobench.controllers.stand")
    copy = tmp_path / path.name
    copy.write_text(path.read_text() + "\n_EDITED_AFTER_LOADING = True\n")
    spec = identified([_spec("stand", 1)])[0]  # planned before the edit
    monkeypatch.setattr(provenance, "_module_file",
                        lambda name: copy if name == "locobench.controllers.stand" else real(name))
    provenance.module_closure.cache_clear()
    monkeypatch.setattr(sweep, "_seen_source", {})  # a process that loads the code only now: the edited files
    try:
        with pytest.raises(RuntimeError, match="CodeChanged: the checkout's code for stand changed"):
            run_sweep([spec], out, progress=False)
        lost = json.loads((out / "results.jsonl").read_text().splitlines()[-1])
        assert lost["lost"] and lost["seed"] == 1  # not scored, and run again next time
    finally:
        provenance.module_closure.cache_clear()


def _spec(controller: str, seed: int = 0) -> EpisodeSpec:
    return EpisodeSpec("quadruped", controller, "flat:vx=0,duration=0.2", seed)


def test_editing_a_controllers_source_or_the_robot_reruns_those_episodes_and_only_those(tmp_path, monkeypatch):
    out = tmp_path / "out"
    specs = [_spec("convex_mpc"), _spec("ppo")]
    first = run_sweep(specs, out, progress=False)
    assert len(first) == 2 and all(r["code"]["source"] and r["code"]["model"] for r in first)
    assert first[1]["code"]["policy"] and not first[0]["code"]["policy"]
    assert len(run_sweep(specs, out, progress=False)) == 2  # nothing changed: nothing reruns
    assert (out / "results.jsonl").read_text().count("\n") == 2
    try:
        _edit(monkeypatch, tmp_path, "locobench.controllers.stepping")  # the stepping stack: convex_mpc's, not ppo's
        run_sweep(specs, out, progress=False)
        lines = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
        assert [r["controller"] for r in lines] == ["convex_mpc", "ppo", "convex_mpc"]
        assert lines[2]["code"]["source"] != lines[0]["code"]["source"]
        # a robot model that compiles differently (an edited MJCF) is another robot: every controller reruns
        monkeypatch.setattr(provenance, "model_hash", lambda robot: "0123456789abcdef")
        run_sweep(specs, out, progress=False)
        lines = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
        assert [r["controller"] for r in lines[3:]] == ["convex_mpc", "ppo"]
    finally:
        provenance.module_closure.cache_clear()


def test_the_model_hash_follows_the_compiled_mjcf():
    from importlib.resources import files

    xml = (files("locobench.assets") / "quadruped.xml").read_text()
    a = mujoco.MjModel.from_xml_string(xml)
    b = mujoco.MjModel.from_xml_string(xml)
    b.body_mass[1] *= 1.1  # as if the MJCF gave the trunk 10 % more mass
    assert provenance.mjb_hash(a) == provenance.mjb_hash(mujoco.MjModel.from_xml_string(xml))
    assert provenance.mjb_hash(a) != provenance.mjb_hash(b)
    assert provenance.model_hash("quadruped") == provenance.mjb_hash(a)


def test_report_strict_refuses_mixed_code_and_passes_one_code(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    args = ["eval", "--robot", "quadruped", "--controller", "stand", "--scenario", "flat:vx=0,duration=0.2",
            "--episodes", "2", "--out", str(out), "--no-progress"]
    assert main(args) == 0
    records = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    clean = audit(records, [], code_identity)
    assert not [p for p in clean if "mixes" in p or "no longer has" in p], clean
    if records[0]["code"]["commit"] != "unknown" and not records[0]["code"]["dirty"]:
        assert main(["report", "--strict", str(out)]) == 0  # one committed code, the checkout's
    with monkeypatch.context() as patch:
        _edit(patch, tmp_path, "locobench.controllers.stand")
        # seed 0 again with the edited code (the directory now mixes two versions of stand)
        run_sweep([EpisodeSpec("quadruped", "stand", "flat:vx=0,duration=0.2", 0, terrain_info="blind")], out,
                  progress=False)
        capsys.readouterr()
        assert main(["report", "--strict", str(out)]) == 1
        err = capsys.readouterr().err
        assert "mixes 2 versions of its code" in err
    provenance.module_closure.cache_clear()
    # back to the original code: the edited episode is now code the checkout does not have
    records = [json.loads(x) for x in (out / "results.jsonl").read_text().splitlines()]
    assert any("mixes" in p for p in audit(records, [], code_identity))
    no_code = [{**r, "code": {}} for r in records[:1]]
    assert any("name no code" in p for p in audit(no_code, [], code_identity))


def test_two_evals_on_one_out_directory_do_not_both_write(tmp_path):
    out = tmp_path / "out"
    exe = Path(sys.executable).with_name("locobench")
    base = [str(exe), "eval", "--robot", "quadruped", "--controller", "stand", "--out", str(out), "--no-progress"]
    first = subprocess.Popen([*base, "--scenario", "flat:vx=0,duration=60"], stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not (out / "run.json").exists() and time.monotonic() < deadline:
        time.sleep(0.1)
    second = subprocess.run([*base, "--scenario", "flat:vx=0,duration=0.2"], capture_output=True, text=True,
                            timeout=300)
    first.kill()
    first.wait()
    assert second.returncode == 2
    err = second.stderr.strip()
    assert len(err.splitlines()) == 1 and "in use by another locobench command" in err and "pid" in err, err
    runs = json.loads((out / "run.json").read_text())
    assert len(runs) == 1 and "duration=60" in runs[0]["command"]  # the second wrote nothing
    assert not (out / "results.jsonl").exists() or "duration=0.2" not in (out / "results.jsonl").read_text()
    # once the first is gone (killed: the kernel dropped its lock), the directory is free again
    third = subprocess.run([*base, "--scenario", "flat:vx=0,duration=0.2"], capture_output=True, text=True,
                           timeout=300)
    assert third.returncode == 0, third.stderr
    assert len(json.loads((out / "run.json").read_text())) == 2
