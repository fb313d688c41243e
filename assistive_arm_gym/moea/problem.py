"""The search problem: FFNN weights -> three objectives and one reach constraint, vectorised."""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
import sys
import time
from collections.abc import Sequence
from concurrent.futures import Future, ProcessPoolExecutor

import numpy as np
from pymoo.core.problem import Problem

from assistive_arm_gym.evaluation.evaluator import evaluate_population
from assistive_arm_gym.evaluation.results import Evaluation
from assistive_arm_gym.policies.network import FFNNArch
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.sim.objectives import ObjectiveConfig
from assistive_arm_gym.sim.scene import Scene
from assistive_arm_gym.sim.step import MAX_EPISODE_STEPS
from assistive_arm_gym.sim.tasks import Task

__all__ = ["ControllerProblem", "PendingEvaluation", "MIN_SHARD_LANES", "deal", "timed_evaluation"]

MIN_SHARD_LANES = 512
"""Fewest lanes (controllers x tasks) worth sending to a worker as a shard of their own."""


def _worker_init(parent: int) -> None:
    # Ctrl-C reaches the whole process group; only the main process decides what to do.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


def die_with_parent(parent: int) -> None:
    """Make this (forked) process get SIGTERM when its parent ``parent`` dies, even by ``kill -9``
    (Linux ``PR_SET_PDEATHSIG``); exit now if it is already gone."""
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the call above took effect
        os._exit(1)


def deal(X: np.ndarray, shards: int) -> list[np.ndarray]:
    """The controllers ``X`` dealt into ``shards`` shards, controller ``i`` to shard ``i mod n``:
    [`Evaluation.concat`][assistive_arm_gym.evaluation.results.Evaluation.concat] with ``interleaved`` puts
    their evaluations back in order. Dealt, not cut, so that a shard holds some of every island's offspring."""
    X = np.asarray(X)
    return [X[i::shards] for i in range(shards)]


def timed_evaluation(
    X: np.ndarray,
    tasks: list[Task],
    arch: FFNNArch,
    spec: ArmSpec,
    cfg: ObjectiveConfig,
    max_steps: int,
    dtype,
    scene: Scene | None = None,
    misses: int = 0,
) -> tuple[Evaluation, float]:
    """The population evaluator on one shard of controllers, and the seconds it took (what a worker runs); the
    constraint forgives each controller its ``misses`` worst tasks."""
    t0 = time.perf_counter()
    ev = evaluate_population(X, tasks, arch, spec, cfg, max_steps, dtype=dtype, scene=scene).allowing_misses(misses)
    return ev, time.perf_counter() - t0


class PendingEvaluation:
    """An evaluation under way in the worker processes (or already done in this one).

    `result` waits for it; ``work_s`` is then the compute time it took, summed over
    the shards (the wall clock the main process spent waiting is the caller's to measure).
    """

    def __init__(
        self,
        problem: ControllerProblem,
        futures: list[Future] | None = None,
        done: tuple[Evaluation, float] | None = None,
        count: bool = True,
    ):
        self._problem, self._futures, self._done, self._count = problem, futures, done, count
        self.work_s = 0.0

    def result(self) -> Evaluation:
        if self._done is None:
            assert self._futures is not None
            parts = [f.result() for f in self._futures]
            ev = parts[0][0] if len(parts) == 1 else Evaluation.concat([p[0] for p in parts], interleaved=True)
            self._done = (ev, sum(p[1] for p in parts))
            if self._count:
                self._problem.steps += ev.steps
        ev, self.work_s = self._done
        return ev


class ControllerProblem(Problem):
    """FFNN weights -> (f_time, f_distance, f_stability) averaged over tasks, one reach constraint.

    Vectorised: ``_evaluate`` receives the whole population matrix and runs it through the
    batched evaluator at once. With ``workers > 1`` the controllers are dealt into that many
    shards (controller ``i`` to shard ``i mod n``) evaluated in forked worker processes (numpy's many
    short calls do not scale over threads). Dealt, not cut: the population is the islands' offspring one
    after the other, and an island whose controllers take longer would leave the other workers waiting.
    A controller's numbers do not depend on its shard's company, so results stay bit-for-bit reproducible.
    The reach constraint is ``G = mean_k max(0, final_distance_k - tolerance)`` (metres); in a
    ``scene`` a task whose rollout touches a box adds
    [`COLLISION_VIOLATION`][assistive_arm_gym.evaluation.results.COLLISION_VIOLATION], so no colliding controller
    is feasible. With ``misses``, each controller's ``misses`` worst tasks are left out of its constraint
    ([`allowing_misses`][Evaluation.allowing_misses]): one that fails at most that many training tasks is feasible.
    """

    def __init__(
        self,
        tasks: Sequence[Task],
        arch: FFNNArch,
        spec: ArmSpec,
        cfg: ObjectiveConfig,
        bound: float,
        max_steps: int = MAX_EPISODE_STEPS,
        dtype=np.float32,
        workers: int = 1,
        scene: Scene | None = None,
        misses: int = 0,
    ):
        # The worker pool is not part of a checkpoint (pymoo's own serialisation hook).
        super().__init__(n_var=arch.n_params, n_obj=3, n_ieq_constr=1, xl=-bound, xu=bound, exclude_from_serialization=["_pool"])
        self.tasks, self.arch, self.spec, self.cfg = list(tasks), arch, spec, cfg
        self.max_steps, self.dtype, self.scene, self.misses = max_steps, dtype, scene, int(misses)
        self.workers = max(1, int(workers))
        self.steps = 0  # arm-steps simulated so far
        self._pool: ProcessPoolExecutor | None = None

    def __setstate__(self, state: dict) -> None:
        state.setdefault("scene", None)  # checkpoints written before scenes existed
        state.setdefault("misses", 0)
        self.__dict__.update(state)

    def start_workers(self) -> None:
        """Fork the worker processes now (before any threads exist, e.g. a progress bar's)."""
        if self.workers > 1 and self._pool is None:
            self._pool = ProcessPoolExecutor(
                self.workers, mp_context=mp.get_context("fork"), initializer=_worker_init, initargs=(os.getpid(),)
            )
            list(self._pool.map(int, range(self.workers)))  # start them all

    @property
    def pool(self) -> ProcessPoolExecutor | None:
        """The worker processes, if there are any (for other work at the end of a run, such as figures)."""
        return self._pool

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def submit(self, X: np.ndarray, tasks: Sequence[Task] | None = None, dtype=None) -> PendingEvaluation:
        """Start evaluating the controllers ``X`` on ``tasks`` (default: the problem's) and return
        at once when there are workers, so that the caller can work while they evaluate.

        ``dtype`` (default: the search's) may ask for float64, as the run's report does; only the
        search's own evaluations (default tasks and dtype) count into `steps`."""
        search = tasks is None and dtype is None
        dtype = self.dtype if dtype is None else dtype
        args = (list(tasks) if tasks is not None else self.tasks, self.arch, self.spec, self.cfg, self.max_steps)
        # One shard per worker, each of at least MIN_SHARD_LANES lanes (numpy's per-call overhead makes smaller ones slow).
        shards = min(self.workers, len(X) * len(args[0]) // MIN_SHARD_LANES)
        if self.workers > 1:
            self.start_workers()
            assert self._pool is not None
            parts = deal(X, max(shards, 1))
            futures = [self._pool.submit(timed_evaluation, x, *args, dtype, self.scene, self.misses) for x in parts]
            return PendingEvaluation(self, futures=futures, count=search)
        ev, seconds = timed_evaluation(np.asarray(X), *args, dtype, self.scene, self.misses)
        if search:
            self.steps += ev.steps
        return PendingEvaluation(self, done=(ev, seconds))

    def evaluation(self, X: np.ndarray, tasks: Sequence[Task] | None = None, dtype=None) -> Evaluation:
        """The evaluator's full result for the controllers ``X`` on ``tasks`` (default: the problem's)."""
        return self.submit(X, tasks, dtype).result()

    def _evaluate(self, X, out, *args, **kwargs):
        ev = self.evaluation(X)
        out["F"] = ev.objectives
        out["G"] = ev.constraint[:, None]
