"""Compiled CasADi functions: the same numbers as the virtual machine, built once, and a fallback."""

import casadi as ca
import numpy as np
import pytest
from locobench.controllers import codegen
from locobench.controllers.centroidal import CentroidalModel
from locobench.controllers.srb import RigidBodyParams
from locobench.envs import load_robot


def _tiny() -> ca.Function:
    x = ca.SX.sym("x", 2)
    return ca.Function("tiny_test_fn", [x], [ca.sin(x[0]) * x[1], ca.jacobian(ca.sin(x[0]) * x[1], x)])


def test_compiled_once_into_the_cache_and_loaded_after(tmp_path, monkeypatch):
    monkeypatch.setenv("LOCOBENCH_CACHE", str(tmp_path))
    fn = _tiny()
    fast = codegen.compiled(fn)
    libraries = list((tmp_path / "casadi").glob("tiny_test_fn_*.so"))
    assert len(libraries) == 1 and fast is not fn
    built = libraries[0].stat().st_mtime_ns
    again = codegen.compiled(fn)  # the same source: loaded, not rebuilt
    assert libraries[0].stat().st_mtime_ns == built
    for out_fast, out_vm in zip(again([0.3, 2.0]), fn([0.3, 2.0]), strict=True):
        np.testing.assert_allclose(out_fast.full(), out_vm.full(), rtol=0, atol=1e-15)


def test_without_a_compiler_it_warns_and_runs_in_the_virtual_machine(tmp_path, monkeypatch):
    monkeypatch.setenv("LOCOBENCH_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler-here")
    fn = _tiny()
    with pytest.warns(RuntimeWarning, match="no C compiler"):
        assert codegen.compiled(fn) is fn


def test_a_damaged_cache_file_is_built_again(tmp_path, monkeypatch):
    monkeypatch.setenv("LOCOBENCH_CACHE", str(tmp_path))
    fn = _tiny()
    codegen.compiled(fn)
    library = next((tmp_path / "casadi").glob("tiny_test_fn_*.so"))
    library.write_bytes(b"not a shared library")
    again = codegen.compiled(fn)
    assert again is not fn and library.stat().st_size > 100
    np.testing.assert_allclose(again([0.3, 2.0])[0].full(), fn([0.3, 2.0])[0].full(), atol=1e-15)


@pytest.mark.parametrize("robot", ["quadruped", "biped"])
def test_the_compiled_centroidal_jacobians_equal_the_virtual_machine(robot):  # in the session cache
    spec = load_robot(robot)
    model = CentroidalModel(RigidBodyParams.from_spec(spec), spec.n_legs, wrench_feet=spec.foot_type == "flat")
    vm = model.step_jacobians_fn.map(5)
    fast = codegen.compiled(model.step_jacobians_fn).map(5)
    rng = np.random.default_rng(0)
    args = (rng.normal(scale=0.3, size=(12, 5)), rng.normal(scale=50, size=(model.n_input, 5)),
            rng.normal(scale=0.3, size=3 * spec.n_legs), 0.03)
    for out_fast, out_vm in zip(fast(*args), vm(*args), strict=True):
        np.testing.assert_allclose(out_fast.full(), out_vm.full(), rtol=1e-12, atol=1e-12)


def test_a_buffered_call_gives_exactly_the_dm_results_call_after_call():
    spec = load_robot("quadruped")
    model = CentroidalModel(RigidBodyParams.from_spec(spec), spec.n_legs)
    fn = model.step_jacobians_fn.map(4)  # sparse Jacobian outputs, a scalar step broadcast to every node
    assert not fn.sparsity_out(1).is_dense()
    buffered = codegen.BufferedFunction(fn)
    rng = np.random.default_rng(1)
    for _ in range(2):  # the second call must not see the first's numbers
        args = (rng.normal(scale=0.3, size=(12, 4)), rng.normal(scale=50, size=(model.n_input, 4)),
                rng.normal(scale=0.3, size=(3 * spec.n_legs, 4)), 0.03)
        for out, ref in zip(buffered(*args), fn(*args), strict=True):
            assert out.flags.c_contiguous and np.array_equal(out, ref.full())
    with pytest.raises(TypeError, match="takes 4 inputs, got 3"):
        buffered(*args[:3])
