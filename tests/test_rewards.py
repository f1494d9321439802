"""Reward terms that read the terrain contact: feet stumbling on a riser."""

import numpy as np
import pytest
from locobench.envs.locomotion_env import LocomotionEnv
from locobench.envs.rewards import OTHER_TERMS, SQUARED_TERMS, RewardConfig

ONLY = {name: 0.0 for name in SQUARED_TERMS + OTHER_TERMS}


def _pushed_into_a_riser(reward: RewardConfig, steps: int = 150) -> tuple[LocomotionEnv, list[np.ndarray]]:
    """The standing quadruped shoved forward into a 5 cm step 0.3 m ahead; every step's stumble flags."""
    env = LocomotionEnv(robot="quadruped", task="terrain", reward=reward,
                        terrain={"type": "stairs_up", "size": 0.05, "patch_start": 0.3})
    env.reset(seed=0)
    flags = []
    for _ in range(steps):
        # N, forward: well above the feet's friction (0.9 x 125 N), so the standing robot slides into it
        # and presses its front feet against the face (at 130 N they bounce off the stiff riser
        # between two control steps, where the flags are read, and ride up the stairs unflagged)
        env.core.slots[0].data.xfrc_applied[env.robot.torso_id, 0] = 150.0
        env.step(np.zeros(12))
        flags.append(env.core.foot_stumble[0].copy())
    return env, flags


def test_front_feet_against_a_riser_stumble_and_are_penalised():
    env, flags = _pushed_into_a_riser(RewardConfig(**{**ONLY, "feet_stumble": -1.0}, only_positive=False))
    first = next(k for k, f in enumerate(flags) if f.any())
    assert flags[first][:2].any() and not flags[first][2:].any()  # FL, FR: the front feet reach it first
    assert first > 10  # not while standing on the flat before it
    terms = dict(zip(SQUARED_TERMS + OTHER_TERMS, env.core.reward_terms[0], strict=True))
    assert terms["feet_stumble"] == pytest.approx(float(flags[-1].sum()))


def test_stumbles_are_not_tracked_when_unweighted():
    _, flags = _pushed_into_a_riser(RewardConfig(**ONLY), steps=120)
    assert not np.any(flags)
