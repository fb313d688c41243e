"""Islands of pymoo NSGA-II (the paper's subpopulations), ring migration and the global archive.

Each island runs NSGA-II (ask/tell) with its own operators and its own seeded generator; all
islands' offspring are evaluated in one batched call of the problem; every
``migration_interval`` generations each island sends copies of its best ``migration_count``
individuals to the next island of a ring, which replaces its worst. The archive keeps the
feasible non-dominated controllers of all islands.
"""

from __future__ import annotations

import copy
import pickle
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2, RankAndCrowding
from pymoo.core.population import Population
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.crossover.ux import UniformCrossover
from pymoo.operators.mutation.gauss import GaussianMutation
from pymoo.operators.mutation.pm import PM

from ..indicators import hypervolume, non_dominated
from ..runs import write_atomic
from .problem import ControllerProblem

__all__ = ["STRATEGIES", "TOPOLOGIES", "make_island", "Archive", "SearchSettings", "IslandSearch"]

# Each island's evolutionary strategy (the paper's subpopulations apply different ones):
STRATEGIES = {
    # conservative: pymoo's NSGA-II defaults, small steps around good parents
    "sbx_pm": dict(crossover=lambda: SBX(prob=0.9, eta=15), mutation=lambda: PM(eta=20)),
    # explorative: wide SBX children and strong, frequent polynomial mutation
    "explore": dict(crossover=lambda: SBX(prob=0.9, eta=3), mutation=lambda: PM(prob=0.3, eta=5)),
    # a different operator family: uniform crossover with Gaussian mutation
    "gauss": dict(crossover=lambda: UniformCrossover(prob=0.9), mutation=lambda: GaussianMutation(sigma=0.05, prob=0.2)),
}
TOPOLOGIES = ("ring", "none")


def make_island(strategy: str, pop_size: int, seed: int, problem: ControllerProblem, init_scale: float = 1.0) -> NSGA2:
    """One NSGA-II island; its first population is uniform in [-init_scale, init_scale]."""
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown island strategy {strategy!r}; known: {sorted(STRATEGIES)}")
    ops = STRATEGIES[strategy]
    # Small initial weights give gentle, unsaturated controllers to start from; the search
    # may still use the whole box. The island's own generator draws them.
    X0 = np.random.default_rng(seed).uniform(-init_scale, init_scale, size=(pop_size, problem.n_var))
    X0 = np.clip(X0, problem.xl, problem.xu)
    alg = NSGA2(
        pop_size=pop_size, sampling=X0, crossover=ops["crossover"](), mutation=ops["mutation"](), eliminate_duplicates=True
    )
    alg.setup(problem, seed=seed, verbose=False)
    return alg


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
        keep = non_dominated(F)
        # Keep the oldest of identical objective vectors, so the archive is stable.
        keep = np.sort(keep)
        _, first = np.unique(F[keep], axis=0, return_index=True)
        keep = keep[np.sort(first)]
        self.X, self.F, self.island, self.generation = X[keep], F[keep], isl[keep], gen[keep]


@dataclass(frozen=True)
class SearchSettings:
    """How the islands search (defaults: the paper's Table 2)."""

    islands: tuple[int, ...] = (500, 500, 400)
    """Subpopulation sizes (paper: 500, 500, 400)."""
    strategies: tuple[str, ...] = ("sbx_pm", "explore", "gauss")
    """Each island's operators: sbx_pm (conservative), explore (high mutation), gauss (uniform crossover + Gaussian mutation)."""
    generations: int = 80
    """Generations (paper: 80)."""
    migration_interval: int = 10
    """Generations between migrations (0: never)."""
    migration_count: int = 10
    """Individuals each island sends per migration."""
    topology: str = "ring"
    """Migration topology: 'ring' (island i -> i+1) or 'none'."""
    init_scale: float = 1.0
    """First populations are drawn uniformly in [-init_scale, init_scale]."""

    def __post_init__(self) -> None:
        if not self.islands:
            raise ValueError("--islands needs at least one island size")
        if len(self.islands) != len(self.strategies):
            raise ValueError(f"--islands has {len(self.islands)} sizes but --strategies names {len(self.strategies)}")
        if any(n < 4 for n in self.islands):
            raise ValueError(f"every island needs at least 4 individuals, got {list(self.islands)}")
        unknown = sorted(set(self.strategies) - set(STRATEGIES))
        if unknown:
            raise ValueError(f"unknown strategies {unknown}; known: {sorted(STRATEGIES)}")
        if self.topology not in TOPOLOGIES:
            raise ValueError(f"--topology must be one of {TOPOLOGIES}, got {self.topology!r}")
        if self.generations < 1:
            raise ValueError(f"--generations must be >= 1, got {self.generations}")
        if self.migration_interval < 0 or self.migration_count < 0:
            raise ValueError(
                f"--migration-interval and --migration-count must be >= 0, got "
                f"{self.migration_interval} and {self.migration_count}"
            )
        if not (self.init_scale > 0 and np.isfinite(self.init_scale)):
            raise ValueError(f"--init-scale must be a positive finite number, got {self.init_scale}")

    @property
    def population(self) -> int:
        """Individuals per generation over all islands."""
        return int(sum(self.islands))


@dataclass
class IslandSearch:
    """The running search: islands, archive, history. Pickled whole as the checkpoint."""

    problem: ControllerProblem
    settings: SearchSettings
    seed: int = 0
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
        if not self.islands:
            seeds = np.random.SeedSequence(self.seed).generate_state(len(s.islands))
            self.islands = [
                make_island(st, n, int(sd), self.problem, s.init_scale) for st, n, sd in zip(s.strategies, s.islands, seeds)
            ]
        if self.archive is None:
            self.archive = Archive.empty(self.problem.n_var)

    # ---- one generation ------------------------------------------------------------------
    def step(self) -> dict:
        assert self.archive is not None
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
        migrated = (
            s.topology == "ring"
            and len(self.islands) > 1
            and s.migration_interval > 0
            and self.generation % s.migration_interval == 0
        )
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
        write_atomic(path, lambda f: pickle.dump(self, f, protocol=pickle.HIGHEST_PROTOCOL), binary=True)

    @staticmethod
    def load(path: Path) -> IslandSearch:
        with open(path, "rb") as f:
            return pickle.load(f)
