"""The FFNN's architecture and weight layout, without torch (the evaluator needs no torch)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import core

__all__ = ["FFNNArch"]


@dataclass(frozen=True)
class FFNNArch:
    """Architecture: observation mode (its size is the input), hidden width, and the action mode
    its 3 outputs in [-1, 1] command (joint increments, the paper's; or the hand's velocity or
    acceleration, see :mod:`assistive_arm_gym.core`)."""

    obs_mode: str = "paper"
    hidden: int = 8
    action_mode: str = "joint"

    def __post_init__(self) -> None:
        core.obs_dim(self.obs_mode)
        core.check_action_mode(self.action_mode)
        if not isinstance(self.hidden, int) or self.hidden < 1:
            raise ValueError(f"hidden width must be a positive int, got {self.hidden!r}")

    @property
    def n_inputs(self) -> int:
        return core.obs_dim(self.obs_mode)

    @property
    def n_params(self) -> int:
        """Length of the flat weight vector: W1 (H, in), b1 (H), W2 (3, H), b2 (3)."""
        return self.hidden * self.n_inputs + self.hidden + 3 * self.hidden + 3

    def unflatten(self, flat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Split weights ``flat[..., n_params]`` into ``W1[..., H, in], b1[..., H], W2[..., 3, H], b2[..., 3]``.

        Same order as ``torch.nn.utils.parameters_to_vector(FFNN(...).parameters())``.
        """
        flat = np.asarray(flat)
        if flat.shape[-1] != self.n_params:
            raise ValueError(f"{self} needs {self.n_params} weights, got {flat.shape[-1]}")
        H, n = self.hidden, self.n_inputs
        lead = flat.shape[:-1]
        cuts = np.cumsum([H * n, H, 3 * H])
        w1, b1, w2, b2 = np.split(flat, cuts, axis=-1)
        return w1.reshape(lead + (H, n)), b1, w2.reshape(lead + (3, H)), b2
