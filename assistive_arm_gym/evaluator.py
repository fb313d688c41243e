"""Population evaluator: P controllers x K tasks in one batched rollout of the simulation core."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import core
from .arm import ArmSpec
from .network import FFNNArch
from .tasks import Task

__all__ = ["Evaluation", "Trajectories", "evaluate_population", "rollout", "MAX_EPISODE_STEPS"]

MAX_EPISODE_STEPS = 200
"""Steps before truncation; the env's ``register(max_episode_steps=...)`` uses the same value."""


@dataclass
class Trajectories:
    """Recorded rollouts: ``q`` and ``hand`` of shape (P, K, T+1, 3) (frozen after the end), ``steps`` (P, K)."""

    q: np.ndarray
    hand: np.ndarray
    steps: np.ndarray
    dt: float


@dataclass
class Evaluation:
    """What :func:`evaluate_population` measured.

    ``objectives`` (P, 3) are (f_time, f_distance, f_stability) averaged over the K tasks,
    ``per_task`` (P, K, 3) the same per task, ``success`` (P, K) whether the hand reached the
    goal, ``final_distance`` (P, K) in metres, and ``constraint`` (P,) the graded reach
    violation for the optimiser: mean over tasks of ``max(0, final_distance - tolerance)``,
    in metres (≤ 0 means every task reached). ``steps`` counts arm-steps actually simulated.
    """

    objectives: np.ndarray
    per_task: np.ndarray
    success: np.ndarray
    final_distance: np.ndarray
    constraint: np.ndarray
    steps: int
    trajectories: Trajectories | None = None

    @property
    def success_rate(self) -> np.ndarray:
        return self.success.mean(axis=1)

    @classmethod
    def from_lanes(cls, lanes: core.Lanes, P: int, K: int, cfg: core.ObjectiveConfig, steps: int,
                   task_major: bool = True, trajectories: Trajectories | None = None) -> "Evaluation":
        """Summarise finished lanes of P policies x K tasks.

        ``task_major``: lane ``k * P + p`` (the population evaluator's layout); otherwise
        lane ``p * K + k``.
        """
        shape, order = ((K, P), (1, 0)) if task_major else ((P, K), (0, 1))
        grid = lambda a: np.asarray(a).reshape(shape).transpose(order).copy()  # noqa: E731
        per_task = np.stack([grid(lanes.objectives[i]) for i in range(3)], axis=-1)
        success = grid(lanes.done)
        final = grid(lanes.dist.astype(np.float64))
        violation = np.where(success, 0.0, np.maximum(final - cfg.goal_tolerance, 0.0))
        return cls(objectives=per_task.mean(axis=1), per_task=per_task, success=success, final_distance=final,
                   constraint=violation.mean(axis=1), steps=int(steps), trajectories=trajectories)


def _lane_forward(w: tuple, obs: np.ndarray) -> np.ndarray:
    """Batched FFNN for per-lane weights; ``obs`` (in, N) -> action (3, N)."""
    w1, b1, w2, b2 = w  # (H, in, N), (H, N), (3, H, N), (3, N)
    h = b1.copy()
    for i in range(obs.shape[0]):
        h += w1[:, i] * obs[i]
    np.tanh(h, out=h)
    out = b2.copy()
    for j in range(h.shape[0]):
        out += w2[:, j] * h[j]
    return np.tanh(out, out=out)


def _run_shard(lanes: core.Lanes, weights: tuple, arch: FFNNArch, spec: ArmSpec, cfg: core.ObjectiveConfig,
               max_steps: int, record: bool):
    """Roll out one shard of lanes in place; compacts finished lanes away unless recording."""
    n = len(lanes)
    ids = np.arange(n)
    work, w = lanes, weights
    qs = hands = None
    if record:
        qs = np.empty((max_steps + 1, 3, n))
        hands = np.empty((max_steps + 1, 3, n))
        qs[0], hands[0] = lanes.q, lanes.hand
    simulated = 0
    for t in range(max_steps):
        if len(work) == 0:
            break
        action = _lane_forward(w, core.observe(work, arch.obs_mode, cfg).T)
        core.step_components(work, action, spec, cfg)
        simulated += len(work)
        if record:
            qs[t + 1], hands[t + 1] = work.q, work.hand
            continue
        n_done = int(np.count_nonzero(work.done))
        # Compact when enough lanes finished that masking them costs more than a copy.
        if n_done and (n_done * 4 >= len(work) or n_done == len(work)):
            keep = ~work.done
            lanes.put(ids[~keep], work.take(~keep))
            ids = ids[keep]
            work = work.take(keep)
            w = tuple(a[..., keep] for a in w)
    if not record and len(work):
        lanes.put(ids, work)
    return simulated, qs, hands


def evaluate_population(
    weights: np.ndarray,
    tasks: list[Task],
    arch: FFNNArch | None = None,
    spec: ArmSpec | None = None,
    cfg: core.ObjectiveConfig | None = None,
    max_steps: int = MAX_EPISODE_STEPS,
    dtype=np.float32,
    record: bool = False,
) -> Evaluation:
    """Evaluate flat weight vectors ``weights`` (P, n_params) on every task, all at once.

    Lanes are laid out task-major (lane = k * P + p), one numpy op per stage over all lanes;
    lanes that reached their goal are compacted away. ``dtype=np.float32`` is the fast path
    the search uses: it agrees with float64 to ~1e-5 relative for smooth controllers, but
    closed-loop control amplifies its rounding, and a near bang-bang controller chattering
    on a task it misses can end on a visibly different path (tests/test_core.py measures
    this). ``np.float64`` reproduces ``gymnasium.make`` rollouts to ~1e-13 (1e-7 for such
    controllers) and is what run directories report. ``record=True`` also returns every
    step's joint angles and hand. (Threads over lane shards were measured slower here:
    numpy's many short calls contend for the GIL.)
    """
    arch = arch or FFNNArch()
    spec = spec or ArmSpec()
    cfg = cfg or core.ObjectiveConfig()
    weights = np.asarray(weights, dtype=np.float64)
    if weights.ndim != 2 or weights.shape[1] != arch.n_params:
        raise ValueError(f"weights must have shape (P, {arch.n_params}) for {arch}, got {weights.shape}")
    if not np.all(np.isfinite(weights)):
        raise ValueError("weights must be finite")
    if not tasks:
        raise ValueError("need at least one task")
    P, K = weights.shape[0], len(tasks)
    start_q = np.repeat(np.array([t.start_q for t in tasks], dtype=np.float64), P, axis=0)
    goal = np.repeat(np.array([t.goal for t in tasks], dtype=np.float64), P, axis=0)
    lanes = core.Lanes.start(spec, start_q, goal, dtype=dtype)

    w1, b1, w2, b2 = arch.unflatten(weights.astype(dtype))
    # Per-lane weights, lane-last so every numpy op runs over a long contiguous axis.
    per_lane = tuple(np.ascontiguousarray(np.tile(np.moveaxis(a, 0, -1), K)) for a in (w1, b1, w2, b2))

    simulated, qs, hands = _run_shard(lanes, per_lane, arch, spec, cfg, max_steps, record)

    traj = None
    if record:
        reshape = lambda x: x.reshape(max_steps + 1, 3, K, P).transpose(3, 2, 0, 1).copy()  # noqa: E731
        traj = Trajectories(q=reshape(qs), hand=reshape(hands), steps=lanes.steps.reshape(K, P).T.copy(), dt=spec.dt)
    return Evaluation.from_lanes(lanes, P, K, cfg, simulated, task_major=True, trajectories=traj)


def rollout(controller, task: Task, spec: ArmSpec | None = None, cfg: core.ObjectiveConfig | None = None,
            max_steps: int = MAX_EPISODE_STEPS) -> tuple[Evaluation, np.ndarray, np.ndarray]:
    """One controller (an :class:`~assistive_arm_gym.controller.FFNN`) on one task, float64.

    Returns the evaluation and the trajectory ``q`` and ``hand`` of shape (steps + 1, 3),
    cut at the step where the episode ended.
    """
    ev = evaluate_population(controller.get_flat()[None], [task], controller.arch, spec, cfg, max_steps,
                             dtype=np.float64, record=True)
    n = int(ev.trajectories.steps[0, 0])
    return ev, ev.trajectories.q[0, 0, : n + 1], ev.trajectories.hand[0, 0, : n + 1]
