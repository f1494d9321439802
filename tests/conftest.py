import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import locobench.envs  # noqa: E402,F401  (registers the env ids)

ROBOTS = ("quadruped", "biped")


import pytest  # noqa: E402


@pytest.fixture(autouse=True, scope="session")
def _casadi_cache(tmp_path_factory):
    """Compiled CasADi code goes to a cache of this test session, not the user's ~/.cache (the
    first nmpc controller of each robot compiles it, about 10 s; worker processes inherit it)."""
    os.environ["LOCOBENCH_CACHE"] = str(tmp_path_factory.mktemp("locobench_cache"))
    yield


@pytest.fixture
def plugin_package(tmp_path, monkeypatch):
    """write(package, module=source, ...): a package of plug-in controllers in tmp_path, importable here,
    in worker processes and in each plug-in's own process (sys.path and PYTHONPATH)."""
    import textwrap

    root = tmp_path / "src"

    def write(package: str, **modules: str):
        pkg = root / package
        pkg.mkdir(parents=True, exist_ok=True)
        (pkg / "__init__.py").write_text("")
        for name, text in modules.items():
            (pkg / f"{name}.py").write_text(textwrap.dedent(text))
        monkeypatch.syspath_prepend(str(root))
        monkeypatch.setenv("PYTHONPATH", str(root))
        return root

    return write
