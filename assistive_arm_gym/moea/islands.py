"""Islands of pymoo NSGA-II (the paper's subpopulations), ring migration and the global archive.

Each island runs NSGA-II (ask/tell) with its own operators, its own seeded generator and, if
asked, only some of the objectives to rank on (every individual keeps all three); all
islands' offspring are evaluated in one batched call of the problem; every
``migration_interval`` generations each island sends copies of its best ``migration_count``
individuals to the next island of a ring, which replaces its worst. The archive keeps the
feasible non-dominated controllers of all islands. After the islands' generations, CMA-ES (pycma)
may push each objective's end of that front further (``push_ends``): every feasible controller
it tries enters the archive.
"""

from __future__ import annotations

import copy
import math
import pickle
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2, RankAndCrowding
from pymoo.core.population import Population
from pymoo.core.termination import NoTermination
from pymoo.core.variable import get
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.crossover.ux import UniformCrossover
from pymoo.operators.mutation.gauss import GaussianMutation as _PymooGaussianMutation
from pymoo.operators.mutation.pm import PM
from pymoo.operators.repair.bounds_repair import repair_random_init

from ..indicators import HV_SCALE, hypervolume, non_dominated
from ..runs import write_atomic
from .problem import ControllerProblem

__all__ = [
    "STRATEGIES",
    "TOPOLOGIES",
    "OBJECTIVE_LETTERS",
    "TIMING_KEYS",
    "make_island",
    "tell",
    "island_stats",
    "emigrants",
    "immigrate",
    "give_up",
    "absorb",
    "LocalIslands",
    "Archive",
    "SearchSettings",
    "IslandSearch",
]


class GaussianMutation(_PymooGaussianMutation):
    """pymoo's Gaussian mutation, with a seeded bounds repair.

    pymoo 0.6.2's ``mut_gauss`` calls ``repair_random_init`` without a random state, so a
    weight mutated out of bounds was re-drawn from an unseeded generator and a run in which
    such a weight survived could not be reproduced. Here the repair draws from a generator
    of its own, seeded with ``repair_seed``: the island's main stream stays exactly pymoo's
    (so runs whose repaired weights never mattered, such as the paper preset's, keep their
    front), and every run is reproducible (the generator is part of the checkpoint).
    """

    def __init__(self, sigma: float = 0.1, repair_seed: int = 0, **kwargs):
        super().__init__(sigma=sigma, **kwargs)
        self.repair_rng = np.random.default_rng(np.random.SeedSequence([repair_seed, 7]))

    def _do(self, problem, X, random_state=None, **kwargs):
        X = X.astype(float)
        sigma = get(self.sigma, size=len(X))
        prob = self.get_prob_var(problem, size=len(X))
        xl, xu = problem.xl, problem.xu
        mut = random_state.random(X.shape) < prob[:, None]
        Xp = X.copy()
        scale = sigma[:, None].repeat(X.shape[1], axis=1)[mut] * np.repeat((xu - xl)[None, :], len(X), axis=0)[mut]
        Xp[mut] = random_state.normal(X[mut], scale)
        return repair_random_init(Xp, X, xl, xu, random_state=self.repair_rng)


# Each island's evolutionary strategy (the paper's subpopulations apply different ones):
STRATEGIES: dict[str, dict[str, Any]] = {
    # conservative: pymoo's NSGA-II defaults, small steps around good parents
    "sbx_pm": dict(crossover=lambda seed: SBX(prob=0.9, eta=15), mutation=lambda seed: PM(eta=20)),
    # explorative: wide SBX children and strong, frequent polynomial mutation
    "explore": dict(crossover=lambda seed: SBX(prob=0.9, eta=3), mutation=lambda seed: PM(prob=0.3, eta=5)),
    # sbx_pm with polynomial mutation on every child (pymoo's per-weight rate 1/n_var): the best
    # single strategy measured for the small islands of the best preset
    "sbx_pm1": dict(crossover=lambda seed: SBX(prob=0.9, eta=15), mutation=lambda seed: PM(prob=1.0, eta=20)),
    # a different operator family: uniform crossover with Gaussian mutation
    "gauss": dict(
        crossover=lambda seed: UniformCrossover(prob=0.9),
        mutation=lambda seed: GaussianMutation(sigma=0.05, prob=0.2, repair_seed=seed),
    ),
    # other pymoo algorithms with the conservative operators, for single-population baselines
    "nsga3": dict(algorithm="nsga3", crossover=lambda seed: SBX(prob=0.9, eta=15), mutation=lambda seed: PM(eta=20)),
    "smsemoa": dict(algorithm="smsemoa", crossover=lambda seed: SBX(prob=0.9, eta=15), mutation=lambda seed: PM(eta=20)),
}
"""Strategy name -> factories of its operators, each given the island's seed."""
TOPOLOGIES = ("ring", "none")
NSGA3_PARTITIONS = 12
"""Das-Dennis partitions of an NSGA-III island's reference directions: (12 + 2 choose 2) = 91 of them."""
OBJECTIVE_LETTERS = "tds"
"""How ``--ranks-on`` names the objectives: t (f_time), d (f_distance), s (f_stability)."""
TIMING_KEYS = ("mating", "evaluation_wait", "evaluation_work", "survival", "archive", "migration", "hypervolume", "checkpoint")
"""Where a generation's time goes: pymoo's mating (ask) and survival (tell), the main process
waiting for the workers' evaluation and the evaluation's compute time (summed over shards;
with workers it overlaps the rest), the archive update, migration, the hypervolumes of the
history row, and writing the checkpoint."""


def make_island(
    strategy: str, pop_size: int, seed: int, problem: ControllerProblem, init_scale: float = 1.0, ranks_on: str = "tds"
) -> Any:
    """One island: pymoo NSGA-II (or the strategy's ``algorithm``, NSGA-III or SMS-EMOA, for the
    single-population baselines); its first population is uniform in [-init_scale, init_scale].
    ``ranks_on``: the objectives its survival sees (letters of :data:`OBJECTIVE_LETTERS`)."""
    if strategy not in STRATEGIES:
        raise ValueError(f"unknown island strategy {strategy!r}; known: {sorted(STRATEGIES)}")
    ops = STRATEGIES[strategy]
    # Small initial weights give gentle, unsaturated controllers to start from; the search
    # may still use the whole box. The island's own generator draws them.
    X0 = np.random.default_rng(seed).uniform(-init_scale, init_scale, size=(pop_size, problem.n_var))
    X0 = np.clip(X0, problem.xl, problem.xu)
    kw = dict(sampling=X0, crossover=ops["crossover"](seed), mutation=ops["mutation"](seed), eliminate_duplicates=True)
    algorithm = ops.get("algorithm", "nsga2")
    alg: Any
    if algorithm == "nsga3":
        from pymoo.algorithms.moo.nsga3 import NSGA3
        from pymoo.util.ref_dirs import get_reference_directions

        ref_dirs = get_reference_directions("das-dennis", 3, n_partitions=NSGA3_PARTITIONS)
        alg = NSGA3(ref_dirs=ref_dirs, pop_size=pop_size, **kw)
    elif algorithm == "smsemoa":
        from pymoo.algorithms.moo.sms import SMSEMOA

        alg = SMSEMOA(pop_size=pop_size, **kw)
    else:
        alg = NSGA2(pop_size=pop_size, **kw)
    # The search decides when to stop; pymoo's default termination would measure convergence on
    # every tell (a fifth of an island's pymoo time) for nothing.
    alg.setup(problem, termination=NoTermination(), seed=seed, verbose=False)
    alg.ranked_objectives = [OBJECTIVE_LETTERS.index(c) for c in ranks_on]
    return alg


# ---- one island's operations (the local search and the Ray actors both call these) ---------
def tell(alg, pop, objectives: np.ndarray, constraint: np.ndarray) -> None:
    """Hand an island its evaluated offspring (pymoo's survival on the objectives it ranks on;
    each individual keeps all three as ``"objectives"``, for other islands and the statistics)."""
    pop.set("F", objectives[:, alg.ranked_objectives], "G", constraint[:, None], "objectives", objectives)
    pop.apply(lambda ind: ind.evaluated.update(["F", "G"]))
    alg.tell(infills=pop)


def island_stats(alg) -> tuple[float, int, int]:
    """(hypervolume, front size, population size) of an island: the hypervolume of its feasible
    non-dominated individuals, their number, and its size (``history.csv``, competitions)."""
    F = alg.pop.get("objectives")[alg.pop.get("feas")]
    nd = F[non_dominated(F)]
    return hypervolume(nd), len(nd), len(alg.pop)


def emigrants(alg, m: int):
    """Copies of the island's best ``m`` (at most half of it): NSGA-II survival leaves pop sorted best first."""
    return copy.deepcopy(alg.pop[: min(m, len(alg.pop) // 2)])


def _arrive(alg, incoming):
    """Individuals from another island, ranked on this island's objectives."""
    incoming.set("F", incoming.get("objectives")[:, alg.ranked_objectives])
    return incoming


def immigrate(alg, problem, incoming) -> None:
    """``incoming`` replace the island's worst."""
    keep = alg.pop[: len(alg.pop) - len(incoming)]
    merged = Population.merge(keep, _arrive(alg, incoming))
    alg.pop = RankAndCrowding().do(problem, merged, n_survive=len(merged), random_state=alg.random_state)


def give_up(alg, problem, give: int):
    """The island loses its worst ``give`` individuals (by NSGA-II survival) and returns copies of
    its best ``give`` for the winner of a competition; it breeds as many fewer offspring."""
    n = len(alg.pop)
    best = copy.deepcopy(alg.pop[:give])
    alg.pop = RankAndCrowding().do(problem, alg.pop, n_survive=n - give, random_state=alg.random_state)
    alg.pop_size = alg.n_offsprings = n - give
    return best


def absorb(alg, problem, incoming: list) -> None:
    """The winner of a competition takes ``incoming`` in and breeds as many more offspring."""
    merged = Population.merge(alg.pop, *(_arrive(alg, pop) for pop in incoming))
    alg.pop = RankAndCrowding().do(problem, merged, n_survive=len(merged), random_state=alg.random_state)
    alg.pop_size = alg.n_offsprings = len(merged)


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


class LocalIslands:
    """The islands as pymoo algorithms in this process, their offspring evaluated by the problem's
    worker processes. The Ray backend (:mod:`.ray_backend`) offers the same methods with each island
    in an actor; :class:`IslandSearch` drives either the same way, so both make the same search."""

    def __init__(self, search: IslandSearch):
        self.search = search
        self._ahead: list | None = None  # each island's next offspring and their evaluation, started early

    @property
    def algs(self) -> list:
        return self.search.islands

    @property
    def in_flight(self) -> bool:
        """Whether the next generation's offspring are already asked for and being evaluated."""
        return self._ahead is not None

    def _start(self, alg, spent: dict[str, float]) -> tuple:
        """pymoo's mating for one island, its offspring sent to the workers: ``(offspring, pending evaluation)``."""
        clock = time.perf_counter
        t = clock()
        pop = alg.ask()
        spent["mating"] += clock() - t
        t = clock()
        job = self.search.problem.submit(pop.get("X"))
        spent["evaluation_wait"] += clock() - t
        return pop, job

    def generation(self, spent: dict[str, float], ahead: bool = False) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """One generation of every island: ``(X, F, constraint)`` of each island's offspring.

        Each island's offspring go to the workers as soon as it has asked for them, so pymoo's
        mating of the next island and the survival of the previous one run while the workers
        evaluate. With ``ahead``, each island asks for its next generation's offspring right after
        its survival, so the workers never wait for the main process between generations (and a
        third island's evaluation does not leave one of two workers idle). Each island has its own
        generator and asking does not change its population, so this is the same search in a
        different order: the same seed gives the same front either way.
        """
        clock = time.perf_counter
        started = self._ahead or [self._start(alg, spent) for alg in self.algs]
        self._ahead = None
        out, following = [], []
        for alg, (pop, job) in zip(self.algs, started):
            t = clock()
            ev = job.result()
            spent["evaluation_wait"] += clock() - t
            spent["evaluation_work"] += job.work_s
            t = clock()
            tell(alg, pop, ev.objectives, ev.constraint)
            spent["survival"] += clock() - t
            out.append((pop.get("X"), ev.objectives, ev.constraint))
            if ahead:
                following.append(self._start(alg, spent))
        self._ahead = following or None
        return out

    def stats(self) -> list[tuple[float, int, int]]:
        return [island_stats(alg) for alg in self.algs]

    def emigrants(self, m: int) -> list:
        """Every island's best ``m`` (copies)."""
        self._idle()
        return [emigrants(alg, m) for alg in self.algs]

    def immigrate(self, incoming: list) -> None:
        """``incoming[i]`` replace island i's worst."""
        for alg, pop in zip(self.algs, incoming):
            immigrate(alg, self.search.problem, pop)

    def give_up(self, i: int, give: int):
        self._idle()
        return give_up(self.algs[i], self.search.problem, give)

    def absorb(self, i: int, incoming: list) -> None:
        absorb(self.algs[i], self.search.problem, incoming)

    def sync(self) -> None:
        """Bring ``search.islands`` up to date (they are the islands: nothing to fetch, but a
        generation under way would be lost from a checkpoint)."""
        self._idle()

    def _idle(self) -> None:
        if self._ahead is not None:
            raise RuntimeError("the next generation is already under way: finish it with step() first")

    def close(self) -> None:
        self._ahead = None  # a generation under way is dropped (the workers finish it unread)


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


@dataclass(frozen=True)
class SearchSettings:
    """How the islands search (defaults: the paper's Table 2)."""

    islands: tuple[int, ...] = (500, 500, 400)
    """Subpopulation sizes (paper: 500, 500, 400)."""
    strategies: tuple[str, ...] = ("sbx_pm", "explore", "gauss")
    """Each island's operators: sbx_pm (conservative), explore (high mutation), gauss (uniform crossover + Gaussian mutation)."""
    generations: int = 80
    """The islands' generations (paper: 80); a ``push_ends`` phase follows them."""
    migration_interval: int = 10
    """Generations between migrations (0: never)."""
    migration_count: int = 10
    """Individuals each island sends per migration."""
    topology: str = "ring"
    """Migration topology: 'ring' (island i -> i+1) or 'none'."""
    ranks_on: tuple[str, ...] = ()
    """The objectives each island ranks its individuals on, as letters: t (time), d (distance), s (stability), e.g.
    'td ds ts' (each island one pair; migrants are re-ranked by the island they join); empty: every island all three.
    The archive always keeps the three-objective front."""
    init_scale: float = 1.0
    """First populations are drawn uniformly in [-init_scale, init_scale]."""
    competition_interval: int = 0
    """Generations between competitions of the islands (0: none): the island whose population hypervolume gained
    most since the last one takes population share from the others (the multi-population model of the paper's
    refs [24]-[26]); evaluations per generation stay the same."""
    competition_loss: float = 0.1
    """Share of its individuals each losing island gives up per competition."""
    competition_floor: float = 0.2
    """No island shrinks below this share of its initial size."""
    push_ends: tuple[int, int, int] = (0, 0, 0)
    """CMA-ES generations after the islands' generations that push one objective's end of the archive's front
    each (time, distance, stability; 0: none), started from the archive's best controller on that objective;
    every feasible controller CMA-ES tries enters the archive, the islands stop."""
    push_popsize: int = 32
    """Controllers per CMA-ES generation of ``push_ends``."""
    push_sigma: float = 0.02
    """First step size of each ``push_ends`` CMA-ES (in weight units)."""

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
        if self.ranks_on and len(self.ranks_on) != len(self.islands):
            raise ValueError(f"--islands has {len(self.islands)} sizes but --ranks-on names {len(self.ranks_on)}")
        for r in self.ranks_on:
            if not r or set(r) - set(OBJECTIVE_LETTERS) or len(set(r)) != len(r):
                raise ValueError(
                    f"--ranks-on: each island needs distinct letters of {OBJECTIVE_LETTERS!r} (t time, d distance, "
                    f"s stability), got {r!r}"
                )
        directions = math.comb(NSGA3_PARTITIONS + 2, 2)
        for n, st, r in zip(self.islands, self.strategies, self.island_ranks):
            algorithm = STRATEGIES[st].get("algorithm", "nsga2")
            if algorithm == "nsga3" and n < directions:
                raise ValueError(
                    f"an NSGA-III island needs at least {directions} individuals (its reference directions), got {n}"
                )
            if algorithm != "nsga2" and len(r) != len(OBJECTIVE_LETTERS):
                # NSGA-III's reference directions and SMS-EMOA's reference point are 3-D
                raise ValueError(f"--ranks-on: a {st} island ranks on all three objectives, got {r!r}")
        if self.topology not in TOPOLOGIES:
            raise ValueError(f"--topology must be one of {TOPOLOGIES}, got {self.topology!r}")
        if self.generations < 1:
            raise ValueError(f"--generations must be >= 1, got {self.generations}")
        if self.migration_interval < 0 or self.migration_count < 0:
            raise ValueError(
                f"--migration-interval and --migration-count must be >= 0, got "
                f"{self.migration_interval} and {self.migration_count}"
            )
        if self.competition_interval < 0 or not (0 <= self.competition_loss < 1 and 0 < self.competition_floor <= 1):
            raise ValueError("--competition-interval must be >= 0, --competition-loss in [0, 1), --competition-floor in (0, 1]")
        if not (self.init_scale > 0 and np.isfinite(self.init_scale)):
            raise ValueError(f"--init-scale must be a positive finite number, got {self.init_scale}")
        if len(self.push_ends) != len(OBJECTIVE_LETTERS) or any(int(g) != g or g < 0 for g in self.push_ends):
            raise ValueError(f"--push-ends needs three generation counts >= 0 (time, distance, stability), got {self.push_ends}")
        if self.push_popsize < 2 or not (self.push_sigma > 0 and np.isfinite(self.push_sigma)):
            raise ValueError(
                f"--push-popsize must be >= 2 and --push-sigma a positive finite number, "
                f"got {self.push_popsize} and {self.push_sigma}"
            )

    @property
    def island_ranks(self) -> tuple[str, ...]:
        """What each island ranks on (``ranks_on``, or all three objectives for every island)."""
        return self.ranks_on or (OBJECTIVE_LETTERS,) * len(self.islands)

    @property
    def population(self) -> int:
        """Individuals per generation over all islands."""
        return int(sum(self.islands))

    @property
    def total_generations(self) -> int:
        """The islands' generations and the CMA-ES generations of ``push_ends`` after them."""
        return self.generations + int(sum(self.push_ends))

    @property
    def push_evaluations(self) -> int:
        """Controllers evaluated by the CMA-ES generations of ``push_ends``."""
        return self.push_popsize * int(sum(self.push_ends))

    @property
    def evaluations(self) -> int:
        """Controllers evaluated by the whole search."""
        return self.population * self.generations + self.push_evaluations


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
    migrations: int = 0
    competitions: int = 0
    hv_at_competition: list = field(default_factory=list)
    timings: dict = field(default_factory=lambda: dict.fromkeys(TIMING_KEYS, 0.0))
    """Seconds spent so far, by part (see :data:`TIMING_KEYS`)."""
    fingerprint: str | None = None
    """The run's settings and tasks this search belongs to (``moea.run.run_fingerprint``), checked on resume."""
    pusher: Any = None
    """The CMA-ES of ``push_ends`` under way (``cma.CMAEvolutionStrategy``), part of the checkpoint."""

    def __post_init__(self) -> None:
        s = self.settings
        if not self.islands:
            seeds = np.random.SeedSequence(self.seed).generate_state(len(s.islands))
            self.islands = [
                make_island(st, n, int(sd), self.problem, s.init_scale, r)
                for st, n, sd, r in zip(s.strategies, s.islands, seeds, s.island_ranks)
            ]
        if self.archive is None:
            self.archive = Archive.empty(self.problem.n_var)

    # ---- one generation ------------------------------------------------------------------
    @property
    def backend(self):
        """Where the islands live: :class:`LocalIslands` unless :meth:`use_backend` set another (Ray's)."""
        if getattr(self, "_backend", None) is None:
            self._backend = LocalIslands(self)
        return self._backend

    def use_backend(self, backend) -> None:
        self._backend = backend

    def __getstate__(self) -> dict:
        # A checkpoint holds the islands themselves, never a backend's handles (Ray actors).
        self.backend.sync()
        return {k: v for k, v in self.__dict__.items() if k != "_backend"}

    # ---- one generation ------------------------------------------------------------------
    @property
    def in_flight(self) -> bool:
        """Whether :meth:`step` with ``ahead`` started the next generation (then step again before saving)."""
        return self.backend.in_flight

    def _migrates(self, generation: int) -> bool:
        s = self.settings
        return s.topology == "ring" and len(s.islands) > 1 and s.migration_interval > 0 and generation % s.migration_interval == 0

    def _competes(self, generation: int) -> bool:
        s = self.settings
        return s.competition_interval > 0 and len(s.islands) > 1 and generation % s.competition_interval == 0

    def step(self, ahead: bool = False) -> dict:
        """One generation of every island (:meth:`LocalIslands.generation` or the Ray actors'),
        or, once the islands' generations are done, one CMA-ES generation of ``push_ends``;
        returns its ``history.csv`` row.

        ``ahead``: the caller will call ``step`` again before it saves or stops, so the islands may
        start the next generation's offspring now (the local backend then keeps its workers busy
        between generations; never before a migration, a competition or the last generation).
        The same seed gives the same search with or without it.
        """
        assert self.archive is not None
        if self.generation >= self.settings.generations and any(self.settings.push_ends):
            return self._push()
        spent = dict.fromkeys(TIMING_KEYS, 0.0)
        clock = time.perf_counter
        n = self.generation + 1
        migrated, competed = self._migrates(n), self._competes(n)
        ahead = ahead and not (migrated or competed) and n < self.settings.generations
        results = self.backend.generation(spent, ahead=ahead)
        Xs = [r[0] for r in results]
        Fs = [r[1] for r in results]
        feas = [r[2] <= 0 for r in results]
        sizes = [len(x) for x in Xs]
        feasible = np.concatenate(feas)
        t = clock()
        island_of = np.repeat(np.arange(len(sizes)), sizes)
        self.archive.update(np.vstack(Xs), np.vstack(Fs), feasible, island_of, self.generation)
        spent["archive"] += clock() - t
        self.generation += 1
        self.evaluations += int(sum(sizes))
        if migrated:
            t = clock()
            self._migrate()
            spent["migration"] += clock() - t
        if competed:
            t = clock()
            competed = self._compete()
            spent["migration"] += clock() - t
        return self._record(spent, int(feasible.sum()), migrated, competed)

    def _record(
        self, spent: dict[str, float], feasible: int, migrated: bool = False, competed: bool = False, stats: list | None = None
    ) -> dict:
        """Append the generation's ``history.csv`` row (and its times) and return it; ``stats``: the
        islands' (hypervolume, front, size) if known (default: the backend's)."""
        assert self.archive is not None
        t = time.perf_counter()
        row: dict = {
            "generation": self.generation,
            "evaluations": self.evaluations,
            "hypervolume": hypervolume(self.archive.F),
            "front_size": len(self.archive.F),
            "feasible": feasible,
            "migrated": int(migrated),
            "competed": int(competed),
        }
        for i, (hv, front, size) in enumerate(self.backend.stats() if stats is None else stats):
            row[f"hv_island{i}"] = hv
            row[f"front_island{i}"] = front
            row[f"size_island{i}"] = size
        spent["hypervolume"] += time.perf_counter() - t
        self.history.append(row)
        self.add_time(spent)
        return row

    # ---- pushing the front's ends (push_ends) ---------------------------------------------
    def pushing(self, generation: int) -> int | None:
        """The objective (0 time, 1 distance, 2 stability) whose end generation ``generation`` (1-based)
        pushes, or None for an island generation."""
        k = generation - self.settings.generations - 1
        if k < 0:
            return None
        for objective, n in enumerate(self.settings.push_ends):
            if k < n:
                return objective
            k -= n
        return None

    def _push(self) -> dict:
        """One CMA-ES generation on one objective (:func:`push_fitness`; only feasible controllers
        enter the archive). A new objective, or a CMA-ES that converged, starts again from the
        archive's best controller on the objective (while the archive is empty, from the islands'
        best by the same penalised fitness)."""
        assert self.archive is not None
        s = self.settings
        k = self.pushing(self.generation + 1)
        if k is None:
            raise RuntimeError(f"the search has run all its {s.total_generations} generations")
        spent = dict.fromkeys(TIMING_KEYS, 0.0)
        clock = time.perf_counter
        t = clock()
        if self.pusher is None or self.pusher.objective != k or self.pusher.stop():
            self.pusher = self._new_pusher(k)
        P = np.asarray(self.pusher.ask())
        spent["mating"] += clock() - t
        t = clock()
        pending = self.problem.submit(P)
        ev = pending.result()
        spent["evaluation_wait"] += clock() - t
        spent["evaluation_work"] += pending.work_s
        t = clock()
        self.pusher.tell(P, push_fitness(ev.objectives, ev.constraint, k).tolist())
        spent["survival"] += clock() - t
        t = clock()
        feasible = ev.constraint <= 0
        self.archive.update(P, ev.objectives, feasible, np.full(len(P), len(self.islands)), self.generation)
        spent["archive"] += clock() - t
        self.generation += 1
        self.evaluations += len(P)
        last = self.history[-1]  # the islands stand still during the push: their statistics are the last row's
        stats = [(last[f"hv_island{i}"], last[f"front_island{i}"], last[f"size_island{i}"]) for i in range(len(self.islands))]
        return self._record(spent, int(feasible.sum()), stats=stats)

    def _new_pusher(self, k: int):
        assert self.archive is not None
        s = self.settings
        if len(self.archive.F):
            x0 = self.archive.X[np.argmin(self.archive.F[:, k])]
        else:
            self.backend.sync()  # the islands as they are now (Ray's actors hold them)
            pops = [alg.pop for alg in self.islands]
            X = np.vstack([p.get("X") for p in pops])
            F = np.vstack([p.get("objectives") for p in pops])
            G = np.concatenate([p.get("G")[:, 0] for p in pops])
            x0 = X[np.argmin(push_fitness(F, G, k))]
        seed = int(np.random.SeedSequence([self.seed, 7, k, self.generation]).generate_state(1)[0])
        import cma  # type: ignore[import-untyped]  # here, not at the top: it imports scipy.stats (~1 s), which a run without a push never needs

        es = cma.CMAEvolutionStrategy(
            np.asarray(x0, dtype=float),
            s.push_sigma,
            {
                "popsize": s.push_popsize,
                "bounds": [float(self.problem.xl[0]), float(self.problem.xu[0])],  # one bound for every weight
                "seed": seed,  # unused while randn is given; kept so that nothing in pycma falls back to the clock
                "randn": _Normal(seed),
                "verbose": -9,
            },
        )
        es.objective = k
        return es

    def add_time(self, spent: dict[str, float]) -> None:
        """Add ``spent`` (seconds by part) to the totals and, as ``<part>_s`` columns, to the last history row."""
        row = self.history[-1]
        for key, seconds in spent.items():
            self.timings[key] = self.timings.get(key, 0.0) + seconds
            row[f"{key}_s"] = round(row.get(f"{key}_s", 0.0) + seconds, 5)

    def _compete(self) -> bool:
        """Move population share towards the island whose population hypervolume gained most since
        the last competition: every other island gives up ``competition_loss`` of its individuals
        (its worst by NSGA-II survival, never below ``competition_floor`` of its initial size), the
        winner receives copies of their best and breeds as many more offspring per generation.
        Returns whether anything moved (nothing does when no island gained)."""
        s = self.settings
        stats = self.backend.stats()
        now = [hv for hv, _, _ in stats]
        before = self.hv_at_competition or [0.0] * len(now)
        self.hv_at_competition = now
        gain = np.asarray(now) - np.asarray(before)
        winner = int(np.argmax(gain))
        if gain[winner] <= 0:
            return False
        incoming = []
        for i, (_, _, n) in enumerate(stats):
            give = min(int(round(s.competition_loss * n)), n - max(4, int(np.ceil(s.competition_floor * s.islands[i]))))
            if i != winner and give > 0:
                incoming.append(self.backend.give_up(i, give))
        if not incoming:
            return False
        self.backend.absorb(winner, incoming)
        self.competitions += 1
        return True

    def _migrate(self) -> None:
        """Ring migration: island i's best ``migration_count`` replace island i+1's worst (emigrants
        are taken from every island before any receives)."""
        out = self.backend.emigrants(self.settings.migration_count)
        self.backend.immigrate([out[(i - 1) % len(out)] for i in range(len(out))])
        self.migrations += 1

    # ---- checkpoints ---------------------------------------------------------------------
    def save(self, path: Path) -> None:
        """Atomically pickle the whole search (a checkpoint is trusted: only resume your own runs)."""
        write_atomic(path, lambda f: pickle.dump(self, f, protocol=pickle.HIGHEST_PROTOCOL), binary=True)

    @staticmethod
    def load(path: Path) -> IslandSearch:
        with open(path, "rb") as f:
            search = pickle.load(f)
        for alg in search.islands:  # a checkpoint from before ranks_on: its islands ranked on all three
            if not hasattr(alg, "ranked_objectives"):
                alg.ranked_objectives = [0, 1, 2]
                alg.pop.set("objectives", alg.pop.get("F"))
        return search
