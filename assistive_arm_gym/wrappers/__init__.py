"""Scalarisation for single-objective learners (SB3), on top of MO-Gymnasium's wrappers."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from mo_gymnasium.wrappers import LinearReward, MORecordEpisodeStatistics

__all__ = ["OBJECTIVE_SCALES", "scalarize", "scalar_weights", "LinearReward", "MORecordEpisodeStatistics"]

OBJECTIVE_SCALES = np.array([100.0, 0.1, 1.0])
"""Typical size of (f_time, f_distance, f_stability) for one reach: 100 steps, 10 cm of
detour, 1 m/s of accumulated acceleration. Dividing by these makes a unit weight on each
objective mean roughly the same, so profile weights say what they mean."""


def scalar_weights(weights, scales=OBJECTIVE_SCALES) -> np.ndarray:
    """Per-component reward weights ``w_i / scale_i`` for preference ``weights`` (3,)."""
    w = np.asarray(weights, dtype=np.float64)
    s = np.asarray(scales, dtype=np.float64)
    if w.shape != (3,) or s.shape != (3,):
        raise ValueError(f"weights and scales must have shape (3,), got {w.shape} and {s.shape}")
    if np.any(w < 0) or not np.any(w > 0) or np.any(s <= 0):
        raise ValueError("weights must be >= 0 with at least one > 0, and scales > 0")
    return w / s


def scalarize(env: gym.Env, weights=(1.0, 1.0, 1.0), scales=OBJECTIVE_SCALES) -> gym.Env:
    """Scalar reward ``Σ_i w_i r_i / scale_i`` via MO-Gymnasium's ``LinearReward``.

    The vector reward stays available as ``info["vector_reward"]``. The reward is a Python
    ``float`` (``LinearReward`` alone returns ``np.float32``, which SB3's checker rejects).
    """
    linear = LinearReward(env, weight=scalar_weights(weights, scales).astype(np.float32))
    return gym.wrappers.TransformReward(linear, float)
