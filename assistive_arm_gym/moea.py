"""Multi-population NSGA-II over FFNN weights (the paper's section 4), with pymoo ask/tell.

Islands (subpopulations) run NSGA-II with their own operators and random generators; all
islands' offspring are evaluated in one batched call of the population evaluator; every
``migration_interval`` generations each island sends copies of its best ``migration_count``
individuals to the next island of a ring, which replaces its worst. A global archive keeps
the feasible non-dominated controllers of all islands. Not reaching a training goal is the
inequality constraint ``G = mean_k max(0, final_distance_k - tolerance)`` (metres).
"""

from __future__ import annotations

import copy
import json
import os
import pickle
import signal
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2, RankAndCrowding
from pymoo.core.population import Population
from pymoo.core.problem import Problem
from pymoo.indicators.hv import HV
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.crossover.ux import UniformCrossover
from pymoo.operators.mutation.gauss import GaussianMutation
from pymoo.operators.mutation.pm import PM
from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

from . import core
from .arm import ArmSpec
from .network import FFNNArch
from .evaluator import MAX_EPISODE_STEPS, Evaluation, evaluate_population
from .tasks import Task

__all__ = ["STRATEGIES", "ControllerProblem", "make_island", "Archive", "IslandSearch", "HV_SCALE", "HV_REF", "hypervolume"]

# Each island's evolutionary strategy (the paper's subpopulations apply different ones):
STRATEGIES = {
    # conservative: pymoo's NSGA-II defaults, small steps around good parents
    "sbx_pm": dict(crossover=lambda: SBX(prob=0.9, eta=15), mutation=lambda: PM(eta=20)),
    # explorative: wide SBX children and strong, frequent polynomial mutation
    "explore": dict(crossover=lambda: SBX(prob=0.9, eta=3), mutation=lambda: PM(prob=0.3, eta=5)),
    # a different operator family: uniform crossover with Gaussian mutation
    "gauss": dict(crossover=lambda: UniformCrossover(prob=0.9), mutation=lambda: GaussianMutation(sigma=0.05, prob=0.2)),
}

# Hypervolume normalisation, fixed before any run so that runs compare: objectives are
# divided by these scales and measured against the reference point (all in units of the scale).
HV_SCALE = np.array([float(MAX_EPISODE_STEPS), 1.0, 20.0])
HV_REF = np.array([1.0, 1.0, 1.0])


def _worker_init() -> None:
    # Ctrl-C reaches the whole process group; only the main process decides what to do.
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def merge_evaluations(parts: list[Evaluation]) -> Evaluation:
    """Concatenate evaluations of consecutive controller shards."""
    cat = lambda name: np.concatenate([getattr(e, name) for e in parts])  # noqa: E731
    return Evaluation(objectives=cat("objectives"), per_task=cat("per_task"), success=cat("success"),
                      final_distance=cat("final_distance"), constraint=cat("constraint"),
                      steps=int(sum(e.steps for e in parts)))


class ControllerProblem(Problem):
    """FFNN weights -> (f_time, f_distance, f_stability) averaged over tasks, one reach constraint.

    Vectorised: ``_evaluate`` receives the whole population matrix and runs it through the
    batched evaluator at once. With ``workers > 1`` the controllers are split into that many
    consecutive shards evaluated in forked worker processes (numpy's many short calls do not
    scale over threads); the shard split is fixed, so results stay bit-for-bit reproducible.
    """

    def __init__(self, tasks: list[Task], arch: FFNNArch, spec: ArmSpec, cfg: core.ObjectiveConfig,
                 bound: float, max_steps: int = MAX_EPISODE_STEPS, dtype=np.float32, workers: int = 1):
        super().__init__(n_var=arch.n_params, n_obj=3, n_ieq_constr=1, xl=-bound, xu=bound)
        self.tasks, self.arch, self.spec, self.cfg = tasks, arch, spec, cfg
        self.max_steps, self.dtype = max_steps, dtype
        self.workers = max(1, int(workers))
        self.steps = 0  # arm-steps simulated so far
        self._pool = None

    def __getstate__(self):
        state = self.__dict__.copy()
        state["_pool"] = None  # processes are not part of a checkpoint
        return state

    def start_workers(self) -> None:
        """Fork the worker processes now (before any threads exist, e.g. a progress bar's)."""
        if self.workers > 1 and self._pool is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(self.workers, mp_context=mp.get_context("fork"), initializer=_worker_init)
            list(self._pool.map(int, range(self.workers)))  # start them all

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def evaluation(self, X: np.ndarray) -> Evaluation:
        args = (self.tasks, self.arch, self.spec, self.cfg, self.max_steps)
        if self.workers > 1 and len(X) >= 2 * self.workers:
            self.start_workers()
            shards = np.array_split(np.asarray(X), self.workers)
            futures = [self._pool.submit(evaluate_population, x, *args, dtype=self.dtype) for x in shards]
            ev = merge_evaluations([f.result() for f in futures])
        else:
            ev = evaluate_population(X, *args, dtype=self.dtype)
        self.steps += ev.steps
        return ev

    def _evaluate(self, X, out, *args, **kwargs):
        ev = self.evaluation(X)
        out["F"] = ev.objectives
        out["G"] = ev.constraint[:, None]


def make_island(strategy: str, pop_size: int, seed: int, problem: Problem, init_scale: float = 1.0) -> NSGA2:
    """One NSGA-II island; its first population is uniform in [-init_scale, init_scale]."""
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown island strategy {strategy!r}; known: {sorted(STRATEGIES)}")
    ops = STRATEGIES[strategy]
    # Small initial weights give gentle, unsaturated controllers to start from; the search
    # may still use the whole box. The island's own generator draws them.
    X0 = np.random.default_rng(seed).uniform(-init_scale, init_scale, size=(pop_size, problem.n_var))
    X0 = np.clip(X0, problem.xl, problem.xu)
    alg = NSGA2(pop_size=pop_size, sampling=X0, crossover=ops["crossover"](), mutation=ops["mutation"](),
                eliminate_duplicates=True)
    alg.setup(problem, seed=seed, verbose=False)
    return alg


def hypervolume(F: np.ndarray, scale=HV_SCALE, ref_point=HV_REF) -> float:
    """pymoo ``HV`` of the points ``F / scale`` against ``ref_point`` (in units of ``scale``).

    Points that do not dominate the reference point add nothing; an empty set has HV 0.
    """
    F = np.asarray(F, dtype=np.float64).reshape(-1, 3)
    scale, ref = np.asarray(scale, dtype=np.float64), np.asarray(ref_point, dtype=np.float64)
    if scale.shape != (3,) or ref.shape != (3,) or np.any(scale <= 0):
        raise ValueError(f"scale must be 3 positive numbers and ref_point 3 numbers, got {scale} and {ref}")
    if not np.all(np.isfinite(F)):
        raise ValueError("objective values must be finite")
    Fn = F / scale
    Fn = Fn[np.all(Fn < ref, axis=1)]
    return float(HV(ref_point=ref)(Fn)) if len(Fn) else 0.0


def non_dominated(F: np.ndarray) -> np.ndarray:
    if len(F) == 0:
        return np.zeros(0, dtype=int)
    return NonDominatedSorting().do(F, only_non_dominated_front=True)


@dataclass
class Archive:
    """Feasible non-dominated controllers found by any island (duplicates in F dropped)."""

    X: np.ndarray
    F: np.ndarray
    island: np.ndarray
    generation: np.ndarray

    @classmethod
    def empty(cls, n_var: int) -> "Archive":
        return cls(np.zeros((0, n_var)), np.zeros((0, 3)), np.zeros(0, int), np.zeros(0, int))

    def update(self, X, F, feasible, island, generation) -> None:
        X, F = X[feasible], F[feasible]
        if len(X) == 0:
            return
        X = np.vstack([self.X, X])
        F = np.vstack([self.F, F])
        isl = np.concatenate([self.island, np.asarray(island)[feasible]])
        gen = np.concatenate([self.generation, np.full(int(feasible.sum()), generation)])
        keep = non_dominated(F)
        # Keep the oldest of identical objective vectors, so the archive is stable.
        keep = np.sort(keep)
        _, first = np.unique(F[keep], axis=0, return_index=True)
        keep = keep[np.sort(first)]
        self.X, self.F, self.island, self.generation = X[keep], F[keep], isl[keep], gen[keep]


@dataclass
class SearchSettings:
    islands: tuple[int, ...] = (500, 500, 400)
    strategies: tuple[str, ...] = ("sbx_pm", "explore", "gauss")
    generations: int = 80
    migration_interval: int = 10
    migration_count: int = 10
    topology: str = "ring"
    checkpoint_interval: int = 5
    seed: int = 0
    init_scale: float = 1.0


@dataclass
class IslandSearch:
    """The running search: islands, archive, history. Pickled whole as the checkpoint."""

    problem: ControllerProblem
    settings: SearchSettings
    islands: list = field(default_factory=list)
    archive: Archive | None = None
    history: list = field(default_factory=list)
    generation: int = 0  # generations completed
    evaluations: int = 0
    eval_seconds: float = 0.0
    algo_seconds: float = 0.0
    migrations: int = 0

    def __post_init__(self) -> None:
        s = self.settings
        if len(s.islands) != len(s.strategies):
            raise ValueError(f"{len(s.islands)} island sizes but {len(s.strategies)} strategies")
        if s.topology not in ("ring", "none"):
            raise ValueError(f"migration topology must be 'ring' or 'none', got {s.topology!r}")
        if any(n < 4 for n in s.islands):
            raise ValueError("every island needs at least 4 individuals")
        if not self.islands:
            seeds = np.random.SeedSequence(s.seed).generate_state(len(s.islands))
            self.islands = [make_island(st, n, int(sd), self.problem, s.init_scale) for st, n, sd in zip(s.strategies, s.islands, seeds)]
        if self.archive is None:
            self.archive = Archive.empty(self.problem.n_var)

    # ---- one generation ------------------------------------------------------------------
    def step(self) -> dict:
        t0 = time.perf_counter()
        offspring = [alg.ask() for alg in self.islands]
        sizes = [len(p) for p in offspring]
        X = np.vstack([p.get("X") for p in offspring])
        t1 = time.perf_counter()
        ev = self.problem.evaluation(X)
        t2 = time.perf_counter()
        F, G = ev.objectives, ev.constraint[:, None]
        bounds = np.cumsum([0] + sizes)
        for i, (alg, pop) in enumerate(zip(self.islands, offspring)):
            a, b = bounds[i], bounds[i + 1]
            pop.set("F", F[a:b], "G", G[a:b])
            pop.apply(lambda ind: ind.evaluated.update(["F", "G"]))
            alg.tell(infills=pop)
        island_of = np.repeat(np.arange(len(sizes)), sizes)
        feasible = ev.constraint <= 0
        self.archive.update(X, F, feasible, island_of, self.generation)
        self.generation += 1
        self.evaluations += len(X)
        s = self.settings
        migrated = (s.topology == "ring" and len(self.islands) > 1 and s.migration_interval > 0
                    and self.generation % s.migration_interval == 0)
        if migrated:
            self._migrate()
        t3 = time.perf_counter()
        self.eval_seconds += t2 - t1
        self.algo_seconds += (t1 - t0) + (t3 - t2)
        row = {
            "generation": self.generation,
            "evaluations": self.evaluations,
            "hypervolume": hypervolume(self.archive.F),
            "front_size": len(self.archive.F),
            "feasible": int(feasible.sum()),
            "migrated": int(migrated),
            "eval_seconds": round(self.eval_seconds, 4),
            "algo_seconds": round(self.algo_seconds, 4),
        }
        for i, alg in enumerate(self.islands):
            Fi = alg.pop.get("F")[alg.pop.get("feas")]
            nd = Fi[non_dominated(Fi)]
            row[f"hv_island{i}"] = hypervolume(nd)
            row[f"front_island{i}"] = len(nd)
            row[f"size_island{i}"] = len(alg.pop)
        self.history.append(row)
        return row

    def _migrate(self) -> None:
        """Ring migration: island i's best ``migration_count`` replace island i+1's worst."""
        m = self.settings.migration_count
        # NSGA-II survival leaves pop sorted best first (rank, then crowding).
        emigrants = [copy.deepcopy(alg.pop[: min(m, len(alg.pop) // 2)]) for alg in self.islands]
        for i, alg in enumerate(self.islands):
            incoming = emigrants[(i - 1) % len(self.islands)]
            keep = alg.pop[: len(alg.pop) - len(incoming)]
            merged = Population.merge(keep, incoming)
            alg.pop = RankAndCrowding().do(self.problem, merged, n_survive=len(merged), random_state=alg.random_state)
        self.migrations += 1

    # ---- checkpoints ---------------------------------------------------------------------
    def save(self, path: Path) -> None:
        """Atomically pickle the whole search (a checkpoint is trusted: only resume your own runs)."""
        tmp = Path(str(path) + ".tmp")
        with open(tmp, "wb") as f:
            pickle.dump(self, f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(tmp, path)

    @staticmethod
    def load(path: Path) -> "IslandSearch":
        with open(path, "rb") as f:
            return pickle.load(f)


class GracefulInterrupt:
    """Turns SIGINT/SIGTERM into a flag checked between generations, so a checkpoint is written."""

    def __init__(self):
        self.requested = False
        self._old = {}

    def __enter__(self):
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._old[sig] = signal.signal(sig, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.requested:  # second Ctrl-C: stop now
            raise KeyboardInterrupt
        self.requested = True

    def __exit__(self, *exc):
        for sig, old in self._old.items():
            signal.signal(sig, old)
        return False


def dump_json(path: Path, obj) -> None:
    tmp = Path(str(path) + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    os.replace(tmp, path)
