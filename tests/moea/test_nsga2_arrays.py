"""The array NSGA-II makes pymoo's NSGA-II search bit for bit (the judge is pymoo's own algorithm object)."""

from __future__ import annotations

import pickle
from dataclasses import replace

import numpy as np
import pytest

from assistive_arm_gym.moea.nsga2_arrays import ArrayNSGA2
from assistive_arm_gym.moea.operators import PymooIsland, as_island, make_island
from assistive_arm_gym.moea.search_settings import SearchSettings
from tests.moea.test_islands import TINY, run, tiny_problem


def same_island(a, b) -> bool:
    ma, mb = a.members, b.members
    return (
        np.array_equal(ma.X, mb.X)
        and np.array_equal(ma.objectives, mb.objectives)
        and np.array_equal(ma.G, mb.G)
        and a.pop_size == b.pop_size
    )


@pytest.mark.parametrize(
    "settings",
    [
        replace(TINY, generations=12),  # the paper's three strategies, ring migration
        replace(TINY, islands=(10,) * 3, strategies=("gauss", "explore", "sbx_pm1"), ranks_on=("td", "ds", "ts"), generations=12),
        replace(TINY, islands=(12, 12, 12), generations=12, migration_interval=4, competition_interval=3),
    ],
    ids=["paper-strategies", "gauss-and-ranks-on", "competitions"],
)
def test_the_array_engine_makes_pymoos_search(settings):
    theirs, ours = run(settings, engine="pymoo"), run(settings, engine="arrays")
    assert all(isinstance(i, PymooIsland) for i in theirs.islands) and all(isinstance(i, ArrayNSGA2) for i in ours.islands)
    assert all(same_island(a, b) for a, b in zip(theirs.islands, ours.islands))
    assert np.array_equal(theirs.archive.X, ours.archive.X) and np.array_equal(theirs.archive.F, ours.archive.F)
    assert [r["hypervolume"] for r in theirs.history] == [r["hypervolume"] for r in ours.history]
    if settings.competition_interval:
        assert ours.competitions == theirs.competitions >= 1


def _coarse(rng, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Objectives on a coarse grid and violations with many equal values: ties everywhere (equal
    objectives, equal crowding, equal violations), where pymoo breaks them at random."""
    F = rng.integers(0, 4, size=(n, 3)).astype(np.float32)
    G = np.where(rng.random(n) < 0.4, rng.integers(1, 3, size=n) * 0.25, 0.0).astype(np.float32)
    return F, G


@pytest.mark.parametrize("strategy, ranks_on", [("sbx_pm", "tds"), ("gauss", "td"), ("explore", "s")])
def test_ties_are_broken_as_pymoo_breaks_them(strategy, ranks_on):
    problem = tiny_problem()
    islands = [make_island(strategy, 24, 5, problem, 1.0, ranks_on, engine) for engine in ("pymoo", "arrays")]
    rng = np.random.default_rng(1)
    for generation in range(15):
        Xs = [island.ask() for island in islands]
        assert np.array_equal(Xs[0], Xs[1]), f"offspring differ in generation {generation}"
        F, G = _coarse(rng, len(Xs[0]))
        for island, X in zip(islands, Xs):
            island.tell(X, F, G)
        assert same_island(*islands), f"populations differ after generation {generation}"
        if generation == 7:  # migration and a competition's give-up/absorb on both
            incoming = islands[0].best(5)
            for island in islands:
                island.immigrate(incoming)
                island.absorb([island.give_up(3)])
            assert same_island(*islands)


def test_an_island_of_an_old_checkpoint_goes_on_as_the_same_search():
    """pymoo's NSGA2 object (checkpoints before the array engine) becomes an ArrayNSGA2 that carries
    its generator, operators, population and ranks over: both continue alike."""
    reference = run(TINY, generations=3, engine="pymoo")
    old = pickle.loads(pickle.dumps(reference))
    old.islands = [as_island(island.alg) for island in old.islands]
    assert all(isinstance(i, ArrayNSGA2) for i in old.islands)
    for _ in range(3):
        reference.step(), old.step()
    assert all(same_island(a, b) for a, b in zip(reference.islands, old.islands))
    assert np.array_equal(reference.archive.X, old.archive.X)


def test_the_engine_is_checked():
    with pytest.raises(ValueError, match="unknown island engine 'numba'"):
        make_island("sbx_pm", 8, 0, tiny_problem(), engine="numba")
    single = run(SearchSettings(islands=(12,), strategies=("smsemoa",), generations=2, topology="none"))
    assert isinstance(single.islands[0], PymooIsland)  # the baselines stay pymoo's algorithm objects
