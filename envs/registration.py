"""The six registered ids (entry_point + vector_entry_point)."""

import gymnasium as gym

ENV_IDS = {
    "locobench/QuadrupedFlat-v0": {"robot": "quadruped", "task": "flat"},
    "locobench/QuadrupedPush-v0": {"robot": "quadruped", "task": "push"},
    "locobench/QuadrupedTerrain-v0": {"robot": "quadruped", "task": "terrain"},
    "locobench/BipedFlat-v0": {"robot": "biped", "task": "flat"},
    "locobench/BipedPush-v0": {"robot": "biped", "task": "push"},
    "locobench/BipedTerrain-v0": {"robot": "biped", "task": "terrain"},
}


def register_envs() -> None:
    """Register every id once (importing locobench.envs does this)."""
    for env_id, kwargs in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(
            id=env_id,
            entry_point="locobench.envs.locomotion_env:LocomotionEnv",
            vector_entry_point="locobench.envs.vector_env:LocomotionVectorEnv",
            kwargs=dict(kwargs),
        )
