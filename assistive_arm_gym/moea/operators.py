"""One island's pymoo operations: its strategies and algorithm, and what the search does to it
(tell, statistics, migration, competition). The local islands and the Ray actors both call these."""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from pymoo.algorithms.moo.nsga2 import NSGA2, RankAndCrowding
from pymoo.core.duplicate import DuplicateElimination
from pymoo.core.population import Population
from pymoo.core.termination import NoTermination
from pymoo.core.variable import get
from pymoo.operators.crossover.sbx import SBX
from pymoo.operators.crossover.ux import UniformCrossover
from pymoo.operators.mutation.gauss import GaussianMutation as _PymooGaussianMutation
from pymoo.operators.mutation.pm import PM
from pymoo.operators.repair.bounds_repair import repair_random_init

from assistive_arm_gym.evaluation.indicators import hv_scale, hypervolume, non_dominated
from assistive_arm_gym.moea.problem import ControllerProblem

__all__ = [
    "STRATEGIES",
    "NSGA3_PARTITIONS",
    "OBJECTIVE_LETTERS",
    "GaussianMutation",
    "ExactDuplicates",
    "make_island",
    "tell",
    "island_stats",
    "emigrants",
    "immigrate",
    "give_up",
    "absorb",
]


class GaussianMutation(_PymooGaussianMutation):
    """pymoo's Gaussian mutation, with a seeded bounds repair.

    pymoo 0.6.2's ``mut_gauss`` re-draws a weight mutated out of bounds from an unseeded
    generator, so such a run cannot be reproduced. Here the repair draws from a generator of
    its own, seeded with ``repair_seed`` (part of the checkpoint); the island's main stream
    stays exactly pymoo's.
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


class ExactDuplicates(DuplicateElimination):
    """pymoo's duplicate check on weight vectors in O(n): a vector is a duplicate of an equal one before
    it (or in ``other``), found by hashing its bytes.

    pymoo's default (``eliminate_duplicates=True``) computes all pairwise distances, O(n²) per call, and
    calls vectors duplicates within 1e-16 of each other. For weights of the search's magnitude that is
    equality but for vectors a few ulps apart in one weight, which the continuous operators do not
    make: the paper preset's fronts came out byte-identical with either (seeds 0-2, see CHANGELOG), and
    ``tests/moea/test_islands.py`` checks the decisions agree on populations with duplicates.
    """

    def _do(self, pop, other, is_duplicate):
        def keys(p) -> list[bytes]:
            X = np.ascontiguousarray(p.get("X"), dtype=np.float64) + 0.0  # -0.0 is 0.0
            return [row.tobytes() for row in X]

        seen = set() if other is None else set(keys(other))
        for i, k in enumerate(keys(pop)):
            if k in seen:
                is_duplicate[i] = True
            elif other is None:
                seen.add(k)
        return is_duplicate


# Each island's evolutionary strategy (the paper's subpopulations apply different ones):
STRATEGIES: dict[str, dict[str, Any]] = {
    # conservative: pymoo's NSGA-II defaults, small steps around good parents
    "sbx_pm": dict(crossover=lambda seed: SBX(prob=0.9, eta=15), mutation=lambda seed: PM(eta=20)),
    # explorative: wide SBX children and strong, frequent polynomial mutation
    "explore": dict(crossover=lambda seed: SBX(prob=0.9, eta=3), mutation=lambda seed: PM(prob=0.3, eta=5)),
    # sbx_pm with polynomial mutation on every child (pymoo's per-weight rate 1/n_var): the best
    # preset's strategy for small islands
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
NSGA3_PARTITIONS = 12
"""Das-Dennis partitions of an NSGA-III island's reference directions: (12 + 2 choose 2) = 91 of them."""
OBJECTIVE_LETTERS = "tds"
"""How ``--ranks-on`` names the objectives: t (f_time), d (f_distance), s (f_stability)."""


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
    kw = dict(
        sampling=X0, crossover=ops["crossover"](seed), mutation=ops["mutation"](seed), eliminate_duplicates=ExactDuplicates()
    )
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
    # every tell for nothing.
    alg.setup(problem, termination=NoTermination(), seed=seed, verbose=False)
    alg.ranked_objectives = [OBJECTIVE_LETTERS.index(c) for c in ranks_on]
    return alg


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
    return hypervolume(nd, hv_scale(alg.problem.spec)), len(nd), len(alg.pop)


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
