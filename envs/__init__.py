"""locobench.envs: robots, the MuJoCo sim core, tasks, terrain, pushes, Gymnasium registration.

Importing this package registers the six env ids (`locobench/QuadrupedFlat-v0`, ...).
"""

import os
import sys

# Offscreen rendering on a headless Linux machine needs EGL, chosen before mujoco is imported.
if sys.platform.startswith("linux") and not os.environ.get("DISPLAY") and "MUJOCO_GL" not in os.environ:
    os.environ["MUJOCO_GL"] = "egl"

from locobench.envs.core import EnvConfig, LocomotionCore  # noqa: E402
from locobench.envs.locomotion_env import LocomotionEnv  # noqa: E402
from locobench.envs.observations import ObservationConfig  # noqa: E402
from locobench.envs.registration import ENV_IDS, register_envs  # noqa: E402
from locobench.envs.rewards import RewardConfig  # noqa: E402
from locobench.envs.robots import ROBOTS, RobotSpec, load_robot  # noqa: E402
from locobench.envs.tasks import CommandConfig, Push, PushConfig  # noqa: E402
from locobench.envs.terrain import TERRAIN_LADDERS, TERRAIN_TYPES, Terrain, TerrainConfig, generate_terrain  # noqa: E402
from locobench.envs.types import Command, JointCommand, RobotState  # noqa: E402
from locobench.envs.vector_env import LocomotionVectorEnv  # noqa: E402

register_envs()

__all__ = [
    "ENV_IDS", "ROBOTS", "TERRAIN_LADDERS", "TERRAIN_TYPES", "Command", "CommandConfig", "EnvConfig", "JointCommand",
    "LocomotionCore", "LocomotionEnv", "LocomotionVectorEnv", "ObservationConfig", "Push", "PushConfig",
    "RewardConfig", "RobotSpec", "RobotState", "Terrain", "TerrainConfig", "generate_terrain", "load_robot",
]
