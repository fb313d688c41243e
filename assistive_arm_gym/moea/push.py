"""The end push (``push_ends``): after the islands' generations, CMA-ES (pycma) pushes each
objective's end of the archive's front further, one objective after the other; every feasible
controller it tries enters the archive, the islands stand still."""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np

from ..indicators import HV_SCALE

if TYPE_CHECKING:
    from .islands import IslandSearch
    from .settings import SearchSettings

__all__ = ["push_fitness", "pushed_objective", "push_generation", "new_pusher"]


def push_fitness(F: np.ndarray, G: np.ndarray, k: int) -> np.ndarray:
    """What the ``push_ends`` CMA-ES minimises on objective ``k``: ``f_k / HV_SCALE_k + 10 G``, a
    soft penalty on the reach constraint ``G`` (m): a controller that misses a goal can still
    outrank a feasible one with a much worse objective; only feasible ones enter the archive."""
    return F[:, k] / HV_SCALE[k] + 10.0 * G


class _Normal:
    """CMA-ES's normal draws from a generator of its own, pickled with it (pycma's default draws
    from numpy's global state, which a resumed checkpoint would not restore)."""

    def __init__(self, seed: int):
        self.rng = np.random.default_rng(seed)

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


def pushed_objective(settings: SearchSettings, generation: int) -> int | None:
    """The objective (0 time, 1 distance, 2 stability) whose end generation ``generation`` (1-based)
    pushes, or None for an island generation."""
    k = generation - settings.generations - 1
    if k < 0:
        return None
    for objective, n in enumerate(settings.push_ends):
        if k < n:
            return objective
        k -= n
    return None


def push_generation(search: IslandSearch, spent: dict[str, float]) -> int:
    """One CMA-ES generation of ``search`` on one objective (:func:`push_fitness`; only feasible
    controllers enter the archive); adds its times to ``spent`` and returns how many were feasible.
    A new objective, or a CMA-ES that converged, starts again (:func:`new_pusher`)."""
    assert search.archive is not None
    s = search.settings
    k = search.pushing(search.generation + 1)
    if k is None:
        raise RuntimeError(f"the search has run all its {s.total_generations} generations")
    clock = time.perf_counter
    t = clock()
    if search.pusher is None or search.pusher.objective != k or search.pusher.stop():
        search.pusher = new_pusher(search, k)
    P = np.asarray(search.pusher.ask())
    spent["mating"] += clock() - t
    t = clock()
    pending = search.problem.submit(P)
    ev = pending.result()
    spent["evaluation_wait"] += clock() - t
    spent["evaluation_work"] += pending.work_s
    t = clock()
    search.pusher.tell(P, push_fitness(ev.objectives, ev.constraint, k).tolist())
    spent["survival"] += clock() - t
    t = clock()
    feasible = ev.constraint <= 0
    search.archive.update(P, ev.objectives, feasible, np.full(len(P), len(search.islands)), search.generation)
    spent["archive"] += clock() - t
    search.generation += 1
    search.evaluations += len(P)
    return int(feasible.sum())


def new_pusher(search: IslandSearch, k: int):
    """A CMA-ES (``cma.CMAEvolutionStrategy``, its ``objective`` set to ``k``) started from the
    archive's best controller on objective ``k`` (while the archive is empty, from the islands'
    best by :func:`push_fitness`), seeded from the search's seed, ``k`` and the generation."""
    assert search.archive is not None
    s = search.settings
    if len(search.archive.F):
        x0 = search.archive.X[np.argmin(search.archive.F[:, k])]
    else:
        search.backend.sync()  # the islands as they are now (Ray's actors hold them)
        pops = [alg.pop for alg in search.islands]
        X = np.vstack([p.get("X") for p in pops])
        F = np.vstack([p.get("objectives") for p in pops])
        G = np.concatenate([p.get("G")[:, 0] for p in pops])
        x0 = X[np.argmin(push_fitness(F, G, k))]
    seed = int(np.random.SeedSequence([search.seed, 7, k, search.generation]).generate_state(1)[0])
    import cma  # type: ignore[import-untyped]  # here, not at the top: it imports scipy.stats (slow), which a run without a push never needs

    es = cma.CMAEvolutionStrategy(
        np.asarray(x0, dtype=float),
        s.push_sigma,
        {
            "popsize": s.push_popsize,
            "bounds": [float(search.problem.xl[0]), float(search.problem.xu[0])],  # one bound for every weight
            "seed": seed,  # unused while randn is given; kept so that nothing in pycma falls back to the clock
            "randn": _Normal(seed),
            "verbose": -9,
        },
    )
    es.objective = k
    return es
