"""Islands, migration and the archive on a tiny problem, in process."""

from __future__ import annotations

import pickle
from dataclasses import replace

import numpy as np
import pytest

from assistive_arm_gym import ArmSpec, FFNNArch, ObjectiveConfig
from assistive_arm_gym.moea.archive import Archive
from assistive_arm_gym.moea.islands import IslandSearch
from assistive_arm_gym.moea.operators import make_island
from assistive_arm_gym.moea.problem import ControllerProblem
from assistive_arm_gym.moea.search_settings import SearchSettings
from assistive_arm_gym.sim.tasks import make_run_tasks

TINY = SearchSettings(islands=(12, 12, 8), generations=6, migration_interval=2, migration_count=3)


def tiny_problem(workers: int = 1) -> ControllerProblem:
    train, _ = make_run_tasks(0, 2, 1)
    return ControllerProblem(train, FFNNArch(), ArmSpec(), ObjectiveConfig(), 4.0, max_steps=60, workers=workers)


def run(settings: SearchSettings, seed: int = 0, generations: int | None = None, engine: str = "arrays") -> IslandSearch:
    search = IslandSearch(tiny_problem(), settings, seed=seed, engine=engine)
    for _ in range(generations or settings.generations):
        search.step()
    return search


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(islands=(10, 10)), "--strategies names 3"),
        (dict(islands=(2, 10, 10)), "at least 4 individuals"),
        (dict(strategies=("sbx_pm", "nope", "gauss")), "unknown strategies"),
        (dict(topology="star"), "--topology"),
        (dict(generations=0), "--generations must be a whole number in 1..100,000, got 0"),
        (dict(generations=10**12), "--generations must be a whole number in 1..100,000"),
        (dict(islands=(60_000, 60_000, 60_000)), "the population over all islands"),
        (dict(migration_count=-3), "--migration-count must be a whole number in 0..100,000"),
        (dict(init_scale=float("inf")), "--init-scale must be a positive finite number"),
        (dict(islands=(50,), strategies=("nsga3",)), "an NSGA-III island needs at least 91 individuals"),
        (dict(ranks_on=("td", "ds")), "--ranks-on names 2"),
        (dict(ranks_on=("td", "dx", "tds")), "distinct letters"),
        (dict(ranks_on=("tt", "ds", "tds")), "distinct letters"),
        (dict(ranks_on=("td", "", "tds")), "distinct letters"),
        (dict(strategies=("smsemoa", "sbx_pm", "nsga3"), ranks_on=("td", "ds", "tds")), "a smsemoa island ranks on all three"),
        (dict(strategies=("sbx_pm", "sbx_pm", "nsga3"), ranks_on=("td", "ds", "ts")), "a nsga3 island ranks on all three"),
        (dict(push_ends=(0, 5)), "--push-ends needs three generation counts"),
        (dict(push_ends=(0, -1, 0)), "--push-ends needs three generation counts"),
        (dict(push_popsize=1), "--push-popsize must be a whole number in 2..100,000"),
        (dict(push_sigma=0.0), "--push-sigma must be a positive finite number"),
    ],
)
def test_settings_are_validated_once_with_a_reason(kwargs, message):
    with pytest.raises(ValueError, match=message):
        replace(SearchSettings(), **kwargs)


def test_same_seed_same_search_and_migration_at_its_interval():
    a, b, c = run(TINY), run(TINY), run(TINY, seed=1)
    assert [r["hypervolume"] for r in a.history] == [r["hypervolume"] for r in b.history]
    assert np.array_equal(a.archive.X, b.archive.X)
    assert not np.array_equal(a.islands[0].members.X, c.islands[0].members.X)
    assert [r["migrated"] for r in a.history] == [0, 1, 0, 1, 0, 1] and a.migrations == 3
    assert a.evaluations == 6 * TINY.population == a.history[-1]["evaluations"]
    hv = [r["hypervolume"] for r in a.history]
    assert hv == sorted(hv)  # the archive never loses ground
    none = run(replace(TINY, topology="none"))
    assert none.migrations == 0


def test_a_pickled_search_continues_identically():
    first = run(TINY, generations=3)
    resumed = pickle.loads(pickle.dumps(first))
    for _ in range(3):
        first.step()
        resumed.step()
    assert np.array_equal(first.archive.X, resumed.archive.X)
    assert [r["hypervolume"] for r in first.history] == [r["hypervolume"] for r in resumed.history]


def test_archive_keeps_feasible_non_dominated_and_the_oldest_duplicate():
    arc = Archive.empty(2)
    X = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    F = np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0], [0.5, 3.0, 1.0], [0.1, 0.1, 0.1]])
    arc.update(X, F, np.array([True, True, True, False]), np.zeros(4, int), generation=0)
    assert arc.F.tolist() == [[1.0, 1.0, 1.0], [0.5, 3.0, 1.0]]  # dominated and infeasible ones dropped
    arc.update(np.array([[9.0, 9.0]]), np.array([[1.0, 1.0, 1.0]]), np.array([True]), np.array([2]), generation=5)
    assert arc.X[:, 0].tolist() == [0.0, 2.0] and arc.generation.tolist() == [0, 0]  # the first of equal F stays


def test_problem_shards_over_workers_bit_for_bit_and_pickles_without_its_pool():
    # 521 controllers x 2 tasks: two shards of at least MIN_SHARD_LANES lanes, dealt (rows 0, 2, ... and 1, 3, ...)
    X = np.random.default_rng(0).uniform(-1, 1, size=(521, FFNNArch().n_params))
    one = tiny_problem(workers=1).evaluation(X)
    problem = tiny_problem(workers=2)
    pending = problem.submit(X)
    two = pending.result()
    try:
        assert len(pending._futures or []) == 2  # it did shard
        for name in ("objectives", "per_task", "success", "final_distance", "constraint", "violation"):
            assert np.array_equal(getattr(one, name), getattr(two, name)), name
        assert one.steps == two.steps == problem.steps
        clone = pickle.loads(pickle.dumps(problem))  # pymoo's exclude_from_serialization drops the pool
        assert clone._pool is None and problem._pool is not None
        assert np.array_equal(clone.evaluation(X).per_task, one.per_task)
    finally:
        problem.close()


def test_gaussian_mutation_repairs_with_the_islands_generator():
    """pymoo 0.6.2 re-draws a weight mutated out of bounds from an unseeded generator (runs that
    ever do so cannot be reproduced); ours draws from the island's generator."""
    from pymoo.core.population import Population

    from assistive_arm_gym.moea.operators import GaussianMutation

    problem = tiny_problem()
    X = np.full((20, problem.n_var), 3.999)  # at the upper bound: about half of the mutations leave the box
    runs = [
        GaussianMutation(sigma=0.05, prob=1.0).do(problem, Population.new(X=X), random_state=np.random.default_rng(0))
        for _ in range(2)
    ]
    a, b = (r.get("X") for r in runs)
    assert np.array_equal(a, b) and np.all((a >= -4.0) & (a <= 4.0))
    assert not np.all(a == X)


def test_competition_moves_share_to_the_gaining_island_and_keeps_the_budget():
    s = replace(TINY, islands=(20, 20, 20), generations=8, competition_interval=2, competition_loss=0.25, competition_floor=0.5)
    search = run(s)
    sizes = [len(alg) for alg in search.islands]
    assert search.competitions >= 1 and sum(r["competed"] for r in search.history) == search.competitions
    assert sum(sizes) == 60 and max(sizes) > 20 and min(sizes) >= 10  # the floor holds
    assert search.evaluations == 8 * 60  # evaluations per generation stay the same
    again = pickle.loads(pickle.dumps(search))
    search.step(), again.step()
    assert np.array_equal(search.archive.F, again.archive.F)
    with pytest.raises(ValueError, match="--competition-floor"):
        replace(s, competition_floor=0.0)


@pytest.mark.parametrize("strategy, size", [("nsga3", 91), ("smsemoa", 12)])
def test_single_population_baselines_run_through_the_same_islands(strategy, size):
    search = run(SearchSettings(islands=(size,), strategies=(strategy,), generations=2, topology="none"))
    assert search.evaluations == 2 * size == search.history[-1]["evaluations"]
    assert len(search.islands[0]) == size and np.isfinite(search.islands[0].members.objectives).all()


def test_starting_the_next_generation_early_is_the_same_search_and_never_crosses_a_checkpoint():
    """``step(ahead=True)`` asks each island for its next offspring while the workers evaluate;
    migrations, competitions and the last generation wait for every island, and a search whose
    next generation is under way refuses to be pickled (a checkpoint would lose that work)."""
    settings = replace(TINY, competition_interval=3)
    plain = run(settings)
    problem = tiny_problem(workers=2)
    try:
        early = IslandSearch(problem, settings, seed=0)
        in_flight = []
        for _ in range(settings.generations):
            early.step(ahead=True)
            in_flight.append(early.in_flight)
        # generations 2, 4, 6 migrate, 3 and 6 compete, 6 is the last: only 1 and 5 start the next early
        assert in_flight == [True, False, False, False, True, False]
        assert np.array_equal(plain.archive.X, early.archive.X) and np.array_equal(plain.archive.F, early.archive.F)
        assert [r["hypervolume"] for r in plain.history] == [r["hypervolume"] for r in early.history]
        again = IslandSearch(problem, settings, seed=0)
        again.step(ahead=True)
        with pytest.raises(RuntimeError, match="already under way"):
            pickle.dumps(again)
        again.step()
        assert not again.in_flight and pickle.loads(pickle.dumps(again)).generation == 2
    finally:
        problem.close()


def test_an_island_ranks_on_its_objectives_and_migrants_are_re_ranked_where_they_arrive():
    problem = tiny_problem()
    rng = np.random.default_rng(0)
    alg = make_island("sbx_pm1", 10, 0, problem, ranks_on="t")
    seen = []
    for _ in range(2):  # the first population, then offspring: survival keeps 10 of 20
        X = alg.ask()
        seen.append(rng.uniform(size=(len(X), 3)))
        alg.tell(X, seen[-1], np.zeros(len(X)))
    kept, everything = alg.members.objectives, np.vstack(seen)
    assert len(alg) == 10 and kept.shape == (10, 3)
    assert np.allclose(np.sort(kept[:, 0]), np.sort(everything[:, 0])[:10])  # the ten fastest, whatever else they cost

    search = run(replace(TINY, ranks_on=("td", "ds", "tds")))
    assert [a.ranked_objectives for a in search.islands] == [[0, 1], [1, 2], [0, 1, 2]]
    for alg in search.islands:  # migrants carry all three objectives and are ranked as the island ranks
        m = alg.members
        ranked = m.objectives[:, alg.ranked_objectives][m.feasible]
        assert np.array_equal(alg.rank[m.feasible], np.sort(alg.rank[m.feasible]))  # sorted by front
        first = ranked[alg.rank[m.feasible] == 0]
        assert not any(((first <= f).all(axis=1) & (first < f).any(axis=1)).any() for f in first)
    assert search.archive.F.shape[1] == 3 and search.migrations == 3
    everyone = run(replace(TINY, ranks_on=("tds",) * 3))
    assert np.array_equal(everyone.archive.X, run(TINY).archive.X)  # the default ranks on all three


def test_a_checkpoint_from_before_ranks_on_resumes(tmp_path):
    """Such a checkpoint holds pymoo's NSGA2 objects; they resume as the same array islands."""
    search = run(TINY, generations=2, engine="pymoo")
    search.islands = [island.alg for island in search.islands]  # as pickled before the array engine
    for alg in search.islands:  # and before the option
        del alg.ranked_objectives
        for ind in alg.pop:
            del ind.data["objectives"]
    search.save(tmp_path / "checkpoint.pkl")
    resumed = IslandSearch.load(tmp_path / "checkpoint.pkl")
    for _ in range(4):
        resumed.step()
    assert np.array_equal(resumed.archive.X, run(TINY).archive.X)


def test_a_v0_2_checkpoint_taken_during_the_push_resumes(tmp_path):
    """v0.2 named its modules at the package root (``assistive_arm_gym.tasks``, ...) and held the
    push's CMA-ES itself: such a checkpoint resumes to the search an uninterrupted run makes."""
    settings = replace(FEASIBLE, generations=4, push_ends=(0, 3, 0), push_popsize=8)
    search = run(settings, generations=5)  # one generation into the push
    assert search.pusher is not None and search.pusher.es is not None
    search.pusher = search.pusher.es  # as v0.2 pickled it
    data = pickle.dumps(search, protocol=0)  # protocol 0 names each class as "module\nname\n"
    for room in ("tasks", "arm"):
        new, old = f"assistive_arm_gym.sim.{room}", f"assistive_arm_gym.{room}"
        assert new.encode() in data
        data = data.replace(new.encode() + b"\n", old.encode() + b"\n")
    (tmp_path / "checkpoint.pkl").write_bytes(data)
    resumed = IslandSearch.load(tmp_path / "checkpoint.pkl")
    for _ in range(2):
        resumed.step()
    assert np.array_equal(resumed.archive.X, run(settings, generations=7).archive.X)


# Small islands that find feasible controllers within 40 generations of the tiny problem.
FEASIBLE = SearchSettings(islands=(16, 16), strategies=("sbx_pm1",) * 2, generations=40, init_scale=0.1, ranks_on=("td", "ds"))


def test_push_ends_move_an_end_of_the_front_and_count_their_evaluations():
    before = run(FEASIBLE)
    settings = replace(FEASIBLE, push_ends=(0, 6, 0), push_popsize=8)
    after = run(settings, generations=settings.total_generations)
    assert len(before.archive.F) and after.archive.F[:, 1].min() < before.archive.F[:, 1].min()  # the distance end
    assert after.history[-1]["hypervolume"] > before.history[-1]["hypervolume"]
    assert (after.archive.island == 2).any()  # members CMA-ES found (the islands are 0 and 1)
    assert after.evaluations == settings.evaluations == 40 * 32 + 6 * 8 == after.history[-1]["evaluations"]
    assert len(after.history) == settings.total_generations == 46
    # the islands stop during the push: their populations are the ones the islands' last generation left
    assert all(np.array_equal(a.members.X, b.members.X) for a, b in zip(before.islands, after.islands))
    island_cols = [k for k in after.history[0] if k.startswith(("hv_island", "front_island", "size_island"))]
    assert all(row[k] == before.history[-1][k] for row in after.history[40:] for k in island_cols)
    with pytest.raises(RuntimeError, match="has run all its 46 generations"):
        after.step()


def test_push_ends_take_the_objectives_in_turn():
    search = IslandSearch(tiny_problem(), replace(TINY, push_ends=(1, 2, 1)))
    assert [search.pushing(g) for g in range(6, 12)] == [None, 0, 1, 1, 2, None]


def test_a_search_pickled_during_the_push_continues_identically():
    settings = replace(FEASIBLE, push_ends=(2, 3, 2), push_popsize=8)
    first = run(settings, generations=43)
    resumed = pickle.loads(pickle.dumps(first))
    np.random.seed(123)  # CMA-ES draws from its own generator, not numpy's global state
    for _ in range(4):
        first.step()
    np.random.seed(7)
    for _ in range(4):
        resumed.step()
    assert np.array_equal(first.archive.X, resumed.archive.X)
    assert [r["hypervolume"] for r in first.history] == [r["hypervolume"] for r in resumed.history]


def test_a_push_with_an_empty_archive_starts_from_the_least_infeasible_controller():
    settings = replace(TINY, push_ends=(0, 2, 0), push_popsize=6)  # TINY finds nothing feasible
    search = run(settings, generations=settings.total_generations)
    assert len(search.archive.F) == 0 and search.evaluations == 6 * TINY.population + 12
    X = np.vstack([alg.members.X for alg in search.islands])
    F = np.vstack([alg.members.objectives for alg in search.islands])
    G = np.concatenate([alg.members.G for alg in search.islands])
    start = X[np.argmin(F[:, 1] + 10 * G)]  # distance is in metres, its HV scale 1
    assert np.abs(search.pusher.es.mean - start).max() < 0.5  # CMA-ES's mean has moved a little from there


def test_exact_duplicates_decide_as_pymoos_default_duplicate_elimination():
    from pymoo.core.duplicate import DefaultDuplicateElimination
    from pymoo.core.population import Population

    from assistive_arm_gym.moea.operators import ExactDuplicates

    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, size=(300, 59))
    X[rng.integers(0, 300, 60)] = X[rng.integers(0, 300, 60)]  # copies, some of them of copies
    X[5] = -0.0 * X[5]  # -0.0 and 0.0 are one weight
    X[6] = 0.0 * X[6]
    other = Population.new("X", np.vstack([X[:20], rng.uniform(-1, 1, size=(50, 59))]))
    pop = Population.new("X", X)
    for args in ((), (other,)):
        ours, _, dup_ours = ExactDuplicates().do(pop, *args, return_indices=True)
        theirs, _, dup_theirs = DefaultDuplicateElimination().do(pop, *args, return_indices=True)
        assert dup_ours == dup_theirs and len(dup_ours) > 20
        assert np.array_equal(ours.get("X"), theirs.get("X"))
