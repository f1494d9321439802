"""Single envs stepped the way a Gymnasium vector env steps its copies: the reference that the
batched and the spawned vector envs are compared against."""

import numpy as np


def step_like_vector_env(singles: list, actions: np.ndarray, done: np.ndarray) -> tuple[list, int]:
    """One step of every single env under gymnasium's next-step autoreset (an env that ended at
    the last step resets now, with reward 0 and no termination). `done` is updated in place.
    Returns each env's (obs, reward, terminated, truncated) and how many envs reset."""
    out, resets = [], 0
    for i, env in enumerate(singles):
        if done[i]:
            obs, rew, term, trunc = env.reset()[0], 0.0, False, False
            resets += 1
        else:
            obs, rew, term, trunc, _ = env.step(actions[i])
        done[i] = term or trunc
        out.append((obs, rew, term, trunc))
    return out, resets
