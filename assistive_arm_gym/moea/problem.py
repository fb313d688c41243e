"""The search problem: FFNN weights -> three objectives and one reach constraint, vectorised."""

from __future__ import annotations

import multiprocessing as mp
import signal
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np
from pymoo.core.problem import Problem

from .. import core
from ..arm import ArmSpec
from ..core import MAX_EPISODE_STEPS
from ..evaluator import Evaluation, evaluate_population
from ..network import FFNNArch
from ..tasks import Task

__all__ = ["ControllerProblem"]


def _worker_init() -> None:
    # Ctrl-C reaches the whole process group; only the main process decides what to do.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


class ControllerProblem(Problem):
    """FFNN weights -> (f_time, f_distance, f_stability) averaged over tasks, one reach constraint.

    Vectorised: ``_evaluate`` receives the whole population matrix and runs it through the
    batched evaluator at once. With ``workers > 1`` the controllers are split into that many
    consecutive shards evaluated in forked worker processes (numpy's many short calls do not
    scale over threads); the shard split is fixed, so results stay bit-for-bit reproducible.
    The reach constraint is ``G = mean_k max(0, final_distance_k - tolerance)`` (metres).
    """

    def __init__(
        self,
        tasks: Sequence[Task],
        arch: FFNNArch,
        spec: ArmSpec,
        cfg: core.ObjectiveConfig,
        bound: float,
        max_steps: int = MAX_EPISODE_STEPS,
        dtype=np.float32,
        workers: int = 1,
    ):
        # The worker pool is not part of a checkpoint (pymoo's own serialisation hook).
        super().__init__(n_var=arch.n_params, n_obj=3, n_ieq_constr=1, xl=-bound, xu=bound, exclude_from_serialization=["_pool"])
        self.tasks, self.arch, self.spec, self.cfg = list(tasks), arch, spec, cfg
        self.max_steps, self.dtype = max_steps, dtype
        self.workers = max(1, int(workers))
        self.steps = 0  # arm-steps simulated so far
        self._pool: ProcessPoolExecutor | None = None

    def start_workers(self) -> None:
        """Fork the worker processes now (before any threads exist, e.g. a progress bar's)."""
        if self.workers > 1 and self._pool is None:
            self._pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("fork"), initializer=_worker_init)
            list(self._pool.map(int, range(self.workers)))  # start them all

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def evaluation(self, X: np.ndarray, tasks: Sequence[Task] | None = None) -> Evaluation:
        """The evaluator's full result for the controllers ``X`` on ``tasks`` (default: the problem's)."""
        args = (list(tasks) if tasks is not None else self.tasks, self.arch, self.spec, self.cfg, self.max_steps)
        if self.workers > 1 and len(X) >= 2 * self.workers:
            self.start_workers()
            assert self._pool is not None
            shards = np.array_split(np.asarray(X), self.workers)
            futures = [self._pool.submit(evaluate_population, x, *args, dtype=self.dtype) for x in shards]
            ev = Evaluation.concat([f.result() for f in futures])
        else:
            ev = evaluate_population(X, *args, dtype=self.dtype)
        self.steps += ev.steps
        return ev

    def _evaluate(self, X, out, *args, **kwargs):
        ev = self.evaluation(X)
        out["F"] = ev.objectives
        out["G"] = ev.constraint[:, None]
