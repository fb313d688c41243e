"""The global archive: the feasible non-dominated controllers found by any island (or the end push)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from assistive_arm_gym.evaluation.indicators import non_dominated

__all__ = ["Archive"]


@dataclass
class Archive:
    """Feasible non-dominated controllers found by any island (duplicates in F dropped)."""

    X: np.ndarray
    F: np.ndarray
    island: np.ndarray
    generation: np.ndarray

    @classmethod
    def empty(cls, n_var: int) -> Archive:
        return cls(np.zeros((0, n_var)), np.zeros((0, 3)), np.zeros(0, int), np.zeros(0, int))

    def update(self, X, F, feasible, island, generation) -> None:
        X, F = X[feasible], F[feasible]
        if len(X) == 0:
            return
        X = np.vstack([self.X, X])
        F = np.vstack([self.F, F])
        isl = np.concatenate([self.island, np.asarray(island)[feasible]])
        gen = np.concatenate([self.generation, np.full(int(feasible.sum()), generation)])
        # Rows are oldest first, so keeping the first of identical objective vectors keeps the
        # oldest: the archive is stable.
        keep = non_dominated(F, keep_duplicates=False)
        self.X, self.F, self.island, self.generation = X[keep], F[keep], isl[keep], gen[keep]
