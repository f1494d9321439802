import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import locobench.envs  # noqa: E402,F401  (registers the env ids)

ROBOTS = ("quadruped", "biped")
