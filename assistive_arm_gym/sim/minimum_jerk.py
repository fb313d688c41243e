"""The minimum-jerk profile: the time law of the reference planners, the via motions, deploy's
approach and the ``"minimum_jerk"`` action mode's speed estimate."""

from __future__ import annotations

import numpy as np

__all__ = ["MIN_JERK_PEAK", "minimum_jerk_s"]

MIN_JERK_PEAK = 1.875
"""Peak speed of a minimum-jerk move relative to its average speed (d/dτ of 10τ³−15τ⁴+6τ⁵ at τ = ½)."""


def minimum_jerk_s(tau: np.ndarray) -> np.ndarray:
    """The minimum-jerk profile ``s(τ) = 10τ³ − 15τ⁴ + 6τ⁵``: 0 to 1 over τ in [0, 1], starting and
    ending at rest (every user of the profile calls this one)."""
    return tau**3 * (10 - 15 * tau + 6 * tau**2)
