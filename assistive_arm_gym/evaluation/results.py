"""What an evaluator measured ([`Evaluation`][]) and what it recorded ([`Trajectories`][]): the
results of [`assistive_arm_gym.evaluation.evaluator`][]'s rollouts, summarised from the core's finished lanes."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from assistive_arm_gym.sim.lanes import Lanes
from assistive_arm_gym.sim.objectives import ObjectiveConfig

__all__ = ["COLLISION_VIOLATION", "Evaluation", "Trajectories"]

COLLISION_VIOLATION = 1.0
"""What touching the scene adds to a task's reach violation, m: more than any miss, so among infeasible
controllers the search prefers one that misses to one that collides."""


@dataclass
class Trajectories:
    """Recorded rollouts: ``q`` and ``hand`` of shape (P, K, T+1, 3) (frozen after the end), ``steps`` (P, K)."""

    q: np.ndarray
    hand: np.ndarray
    steps: np.ndarray
    dt: float


@dataclass
class Evaluation:
    """What an evaluator measured.

    ``objectives`` (P, 3) are (f_time, f_distance, f_stability) averaged over the K tasks,
    ``per_task`` (P, K, 3) the same per task, ``success`` (P, K) whether the hand reached the
    goal, ``final_distance`` (P, K) in metres, and ``constraint`` (P,) the graded reach
    violation for the optimiser: mean over tasks of ``max(0, final_distance - tolerance)``,
    in metres (≤ 0 means every task reached). ``steps`` counts the arm-steps simulated
    (= Σ f_time over all lanes). ``collision`` (P, K) whether the arm touched the scene (never
    without one): a collided task failed, and adds [`COLLISION_VIOLATION`][] to its violation,
    so a controller that touches the scene is infeasible however near the goal it ended.
    """

    objectives: np.ndarray
    per_task: np.ndarray
    success: np.ndarray
    final_distance: np.ndarray
    constraint: np.ndarray
    steps: int
    trajectories: Trajectories | None = None
    collision: np.ndarray | None = None
    violation: np.ndarray | None = None
    """(P, K) each task's share of the constraint (``constraint`` is its mean)."""

    @property
    def success_rate(self) -> np.ndarray:
        return self.success.mean(axis=1)

    def allowing_misses(self, misses: int) -> Evaluation:
        """The same evaluation with a constraint that forgives each policy its ``misses`` worst tasks: the mean
        violation of the others (a policy that fails at most ``misses`` tasks is feasible)."""
        if misses <= 0:
            return self
        assert self.violation is not None
        K = self.violation.shape[1]
        if misses >= K:
            raise ValueError(f"cannot forgive {misses} of {K} tasks")
        return replace(self, constraint=np.sort(self.violation, axis=1)[:, : K - misses].mean(axis=1))

    @classmethod
    def from_lanes(
        cls, lanes: Lanes, P: int, K: int, cfg: ObjectiveConfig, trajectories: Trajectories | None = None
    ) -> Evaluation:
        """Summarise finished lanes of P policies x K tasks, laid out task-major."""

        def grid(a: np.ndarray) -> np.ndarray:
            return np.asarray(a).reshape(K, P).T.copy()

        per_task = np.stack([grid(lanes.objectives[i]) for i in range(3)], axis=-1)
        success = grid(lanes.reached)
        collision = grid(lanes.collided)
        final = grid(lanes.dist.astype(np.float64))
        violation = np.where(success, 0.0, np.maximum(final - cfg.goal_tolerance, 0.0)) + COLLISION_VIOLATION * collision
        return cls(
            objectives=per_task.mean(axis=1),
            per_task=per_task,
            success=success,
            final_distance=final,
            constraint=violation.mean(axis=1),
            steps=int(lanes.steps.sum()),
            trajectories=trajectories,
            collision=collision,
            violation=violation,
        )

    @classmethod
    def concat(cls, parts: Sequence[Evaluation], interleaved: bool = False) -> Evaluation:
        """One evaluation of policy shards (without trajectories): consecutive ones, or with ``interleaved``
        the ``n`` shards ``policies[i::n]``."""

        def cat(name: str) -> np.ndarray:
            arrays = [getattr(e, name) for e in parts]
            if not interleaved:
                return np.concatenate(arrays)
            out = np.empty((sum(len(a) for a in arrays), *arrays[0].shape[1:]), arrays[0].dtype)
            for i, a in enumerate(arrays):
                out[i :: len(arrays)] = a
            return out

        return cls(
            objectives=cat("objectives"),
            per_task=cat("per_task"),
            success=cat("success"),
            final_distance=cat("final_distance"),
            constraint=cat("constraint"),
            steps=int(sum(e.steps for e in parts)),
            collision=None if any(e.collision is None for e in parts) else cat("collision"),
            violation=None if any(e.violation is None for e in parts) else cat("violation"),
        )
