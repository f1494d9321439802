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
