"""Scalarisation for single-objective learners (SB3), on top of MO-Gymnasium's wrappers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from mo_gymnasium.wrappers import LinearReward, MORecordEpisodeStatistics

from ..profiles import OBJECTIVE_SCALES, scalar_weights

__all__ = ["scalarize", "LinearReward", "MORecordEpisodeStatistics"]


def scalarize(env: gym.Env, weights=(1.0, 1.0, 1.0), scales=OBJECTIVE_SCALES) -> gym.Env:
    """Scalar reward ``Σ_i w_i r_i / scale_i`` via MO-Gymnasium's ``LinearReward``.

    The vector reward stays available as ``info["vector_reward"]``. The reward is a Python
    ``float`` (``LinearReward`` alone returns ``np.float32``, which SB3's checker rejects).
    """
    linear = LinearReward(env, weight=scalar_weights(weights, scales).astype(np.float32))
    return gym.wrappers.TransformReward(linear, float)
