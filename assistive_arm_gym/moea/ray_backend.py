"""The islands on Ray: each island is an actor holding its island (population, generator,
operators) and evaluating its own offspring; migration and competition go through the driver at
the same synchronous points as :class:`~.islands.LocalIslands`, with the same island operations,
so a Ray run and a local run of one config make the same search (the same ``front.csv``).

Needs the ``[distributed]`` extra (``pip install -e '.[distributed]'``). Without an address a
local Ray runtime starts with the machine's cores; ``address="auto"`` joins a running cluster
(``ray start --head`` on one machine, ``ray start --address=HEAD:6379`` on the others).
"""

from __future__ import annotations

import logging
import os
import time
from typing import Any

import numpy as np

from assistive_arm_gym.evaluation.results import Evaluation
from assistive_arm_gym.moea.islands import IslandSearch
from assistive_arm_gym.moea.operators import island_stats
from assistive_arm_gym.moea.problem import timed_evaluation

__all__ = ["IslandLost", "require_ray", "start_ray", "RayIslands"]


class IslandLost(RuntimeError):
    """An island's actor (or its worker process or node) died: the run cannot go on as the same search."""


def require_ray():
    """The ``ray`` module, or ``ValueError`` with the install command."""
    try:
        import ray
    except ImportError:
        raise ValueError("--backend ray needs Ray: pip install -e '.[distributed]'") from None
    return ray


def start_ray(address: str | None = None, num_cpus: int | None = None):
    """Connect to (``address``) or start a Ray runtime, quietly: no dashboard, warnings only. A runtime
    started here runs its workers at the caller's priority: Ray's default (nice 15) starves the
    islands behind any other busy process on the machine, where the local backend's workers are not."""
    ray = require_ray()
    if ray.is_initialized():
        return ray
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    os.environ.setdefault("RAY_DEDUP_LOGS", "1")
    kw: dict[str, Any] = dict(logging_level=logging.WARNING, log_to_driver=True, configure_logging=True)
    if address:
        ray.init(address=address, **kw)
    else:
        ray.init(num_cpus=num_cpus, include_dashboard=False, _system_config={"worker_niceness": 0}, **kw)
    return ray


class _Island:
    """One island in an actor: its algorithm and its own copy of the problem. It evaluates its
    offspring in-process, or with ``shards > 1`` as that many Ray tasks (consecutive controller
    shards, concatenated in order: the same numbers as one evaluation)."""

    def __init__(self, alg, shards: int = 0):
        self.alg = alg
        self.problem = alg.problem
        self.problem.workers = 1  # the actor is the unit of parallelism; no fork pool inside it
        self.shards = shards
        self._task: Any = None

    def _evaluate(self, X: np.ndarray):
        p = self.problem
        if self.shards <= 1:
            return timed_evaluation(X, p.tasks, p.arch, p.spec, p.cfg, p.max_steps, p.dtype, p.scene, p.misses)
        import ray

        if self._task is None:
            self._task = ray.remote(num_cpus=1, max_retries=0)(timed_evaluation)
        parts = np.array_split(X, min(self.shards, len(X)))
        args = (p.tasks, p.arch, p.spec, p.cfg, p.max_steps, p.dtype, p.scene, p.misses)
        done = ray.get([self._task.remote(x, *args) for x in parts])
        return Evaluation.concat([d[0] for d in done]), float(sum(d[1] for d in done))

    def pid(self) -> int:
        return os.getpid()

    def generation(self) -> tuple:
        clock = time.perf_counter
        t = clock()
        X = self.alg.ask()
        mating = clock() - t
        ev, work = self._evaluate(X)
        t = clock()
        self.alg.tell(X, ev.objectives, ev.constraint)
        survival = clock() - t
        return (
            X,
            ev.objectives,
            ev.constraint,
            ev.steps,
            {"mating": mating, "evaluation_work": work, "survival": survival},
        )

    def stats(self):
        return island_stats(self.alg)

    def emigrants(self, m: int):
        return self.alg.emigrants(m)

    def immigrate(self, incoming) -> None:
        self.alg.immigrate(incoming)

    def give_up(self, give: int):
        return self.alg.give_up(give)

    def absorb(self, incoming: list) -> None:
        self.alg.absorb(incoming)

    def state(self):
        return self.alg


class RayIslands:
    """The backend of :class:`~.islands.IslandSearch` with one Ray actor per island.

    Actors ask for ``min(1, cluster CPUs / islands)`` CPUs each, so more islands than cores still
    all start (they then share the cores). With ``shards > 1`` each island's evaluation is split
    into that many Ray tasks of one CPU each, which the cluster places wherever it has CPUs; the
    actors then ask for none (they only breed and wait), so the tasks always find room. A dead
    actor or task raises :class:`IslandLost` from the next call that needs it (Ray does not
    restart them: a restarted island would have lost its state).
    """

    def __init__(self, search: IslandSearch, shards: int = 0):
        ray = require_ray()
        self.ray, self.search = ray, search
        cpus = float(ray.cluster_resources().get("CPU", 1.0))
        need = 0.0 if shards > 1 else min(1.0, cpus / len(search.islands))
        remote = ray.remote(num_cpus=need, max_restarts=0)(_Island)
        self.actors = [remote.remote(alg, shards) for alg in search.islands]
        self.pids = self._get([a.pid.remote() for a in self.actors])

    def _get(self, refs):
        try:
            return self.ray.get(refs)
        except (self.ray.exceptions.RayActorError, self.ray.exceptions.WorkerCrashedError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise IslandLost(f"an island's Ray actor died ({type(exc).__name__}: {first[:200]})") from None

    in_flight = False
    """Actors never start a generation early (each works on its own island already)."""

    def generation(self, spent: dict[str, float], ahead: bool = False) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """One generation of every actor's island (``ahead`` is not needed: each actor works on its own)."""
        t = time.perf_counter()
        results = self._get([a.generation.remote() for a in self.actors])
        spent["evaluation_wait"] += time.perf_counter() - t
        out = []
        for X, F, G, steps, timing in results:
            self.search.problem.steps += steps
            for key, seconds in timing.items():
                spent[key] += seconds
            out.append((X, F, G))
        return out

    def stats(self) -> list[tuple[float, int, int]]:
        return self._get([a.stats.remote() for a in self.actors])

    def emigrants(self, m: int) -> list:
        return self._get([a.emigrants.remote(m) for a in self.actors])

    def immigrate(self, incoming: list) -> None:
        self._get([a.immigrate.remote(pop) for a, pop in zip(self.actors, incoming)])

    def give_up(self, i: int, give: int):
        return self._get(self.actors[i].give_up.remote(give))

    def absorb(self, i: int, incoming: list) -> None:
        self._get(self.actors[i].absorb.remote(incoming))

    def sync(self) -> None:
        """Copy the actors' islands into ``search.islands`` (before a checkpoint and at the end)."""
        algs = self._get([a.state.remote() for a in self.actors])
        for alg in algs:
            alg.problem = self.search.problem  # one problem object, as in a local run
        self.search.islands = algs

    def close(self) -> None:
        for a in self.actors:
            self.ray.kill(a)
        self.actors = []
