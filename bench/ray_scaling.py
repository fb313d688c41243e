"""What the Ray backend costs and buys on this machine: islands x generations per second, local vs Ray.

    python bench/ray_scaling.py              # the paper preset's islands (500/500/400), 20 generations each
    python bench/ray_scaling.py --quick      # tiny, for the tests
    python bench/ray_scaling.py --docs docs/results/ray_scaling.md   # also publish the table as a docs page

Runs the same search (same seed, training tasks and settings, migration every 2 generations)
four times: the local backend (this process, offspring evaluated by one forked worker per
core), and the Ray backend on a local Ray runtime with 1 and with 2 CPUs (one actor per
island, each evaluating its own offspring), and with 2 CPUs and ``--ray-shards 2`` (each
island's evaluation split into 2 Ray tasks). Ray's CPU count is a scheduling label, not a limit,
so for "1 CPU" the actors' processes are also pinned to one core (``sched_setaffinity``).
Prints, per backend, island-generations per second, evaluations per second, the driver's time
per generation outside the islands' own work, and the time per migration (the emigrants' round
trip through the driver), then checks the four searches agree (same archive), and ends with
``local_island_gens_per_s=<x> ray1_island_gens_per_s=<x> ray2_island_gens_per_s=<x> ray_migration_ms=<x>``.
Figures are measured, never asserted. Run it alone: the machine has 2 cores.
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass
from typing import Annotated

import numpy as np
import tyro

from assistive_arm_gym import ArmSpec, FFNNArch, ObjectiveConfig
from assistive_arm_gym.moea.islands import IslandSearch
from assistive_arm_gym.moea.problem import ControllerProblem
from assistive_arm_gym.moea.ray_backend import RayIslands, require_ray, start_ray
from assistive_arm_gym.moea.search_settings import SearchSettings
from assistive_arm_gym.moea.train_config import preset_config
from assistive_arm_gym.rundir.files import write_text
from assistive_arm_gym.sim.tasks import make_run_tasks
from assistive_arm_gym.util.cli_help import optional


@dataclass(frozen=True)
class Config:
    """Local backend vs Ray with 1 and 2 CPUs, the same search."""

    islands: tuple[int, ...] = (500, 500, 400)
    """Island sizes (default: the paper's)."""
    generations: int = 20
    """Generations per backend (after one warm-up generation that is not timed)."""
    train_tasks: int = 16
    """Training tasks (the paper preset's 16)."""
    quick: bool = False
    """Tiny: islands 40/40/40, 4 generations, 2 tasks."""
    docs: Annotated[str | None, optional("PAGE")] = None
    """Also write the table as this docs page, stamped with the date, commit and machine."""


def _search(cfg: Config, workers: int) -> IslandSearch:
    paper = preset_config("paper")
    train, _ = make_run_tasks(0, cfg.train_tasks, 1, spec=ArmSpec())
    problem = ControllerProblem(train, FFNNArch(), ArmSpec(), ObjectiveConfig(), paper.weight_bound, workers=workers)
    strategies = tuple(paper.search.strategies[i % 3] for i in range(len(cfg.islands)))
    settings = SearchSettings(islands=cfg.islands, strategies=strategies, generations=cfg.generations + 1, migration_interval=2)
    return IslandSearch(problem, settings, seed=0)


def _measure(search: IslandSearch, generations: int) -> dict:
    search.step()  # warm-up: first calls, worker start-up
    before = dict(search.timings)
    m0 = search.migrations
    t0 = time.perf_counter()
    for _ in range(generations):
        search.step(ahead=True)  # as the training loop does (the local backend then overlaps generations)
    wall = time.perf_counter() - t0
    spent = {k: search.timings[k] - before[k] for k in search.timings}
    n = len(search.settings.islands)
    # The islands' own work (mating, evaluation, survival) runs in parallel across them on Ray and in
    # parallel across shards locally; what is left of the wall clock is the driver's share.
    own = spent["evaluation_wait"] + (0.0 if isinstance(search.backend, RayIslands) else spent["mating"] + spent["survival"])
    return {
        "island_gens_per_s": n * generations / wall,
        "evals_per_s": sum(search.settings.islands) * generations / wall,
        "driver_ms_per_gen": 1000 * (wall - own) / generations,
        "migration_ms": 1000 * spent["migration"] / max(search.migrations - m0, 1),
        "wall_s": wall,
        "archive": search.archive.F.copy() if search.archive is not None else None,
    }


def main(cfg: Config) -> None:
    if cfg.quick:
        cfg = Config(islands=(40, 40, 40), generations=4, train_tasks=2, docs=cfg.docs, quick=True)
    ray = require_ray()
    results = {}
    search = _search(cfg, workers=os.cpu_count() or 1)
    search.problem.start_workers()
    try:
        results["local"] = _measure(search, cfg.generations)
    finally:
        search.problem.close()
    for cpus, variants in ((1, (0,)), (2, (0, 2))):  # one runtime per CPU count
        start_ray(num_cpus=cpus)
        cores = sorted(os.sched_getaffinity(0))[:cpus]
        try:
            for shards in variants:
                search = _search(cfg, workers=1)
                backend = RayIslands(search, shards)
                search.use_backend(backend)
                for pid in backend.pids:
                    os.sched_setaffinity(pid, cores)
                try:
                    results[f"ray{cpus}" + (f"_shards{shards}" if shards else "")] = _measure(search, cfg.generations)
                finally:
                    search.backend.close()
        finally:
            ray.shutdown()
    print(
        f"islands {list(cfg.islands)}, {cfg.generations} timed generations, {cfg.train_tasks} training tasks, "
        f"{os.cpu_count()} CPUs here"
    )
    print(f"{'backend':<13} {'island-gen/s':>13} {'evals/s':>9} {'driver ms/gen':>14} {'ms/migration':>13} {'wall s':>7}")
    for name, r in results.items():
        print(
            f"{name:<13} {r['island_gens_per_s']:>13.2f} {r['evals_per_s']:>9.0f} {r['driver_ms_per_gen']:>14.1f} "
            f"{r['migration_ms']:>13.1f} {r['wall_s']:>7.1f}"
        )
    same = all(np.array_equal(results["local"]["archive"], r["archive"]) for r in results.values())
    print(f"same search on every backend (identical archives): {'yes' if same else 'NO'}")
    if cfg.docs:
        write_text(cfg.docs, _page(cfg, results, same))
        print(f"{cfg.docs} written")
    print(
        f"local_island_gens_per_s={results['local']['island_gens_per_s']:.3f} "
        f"ray1_island_gens_per_s={results['ray1']['island_gens_per_s']:.3f} "
        f"ray2_island_gens_per_s={results['ray2']['island_gens_per_s']:.3f} "
        f"ray_migration_ms={results['ray2']['migration_ms']:.2f}"
    )


NAMES = {
    "local": "local (one forked evaluation worker per core)",
    "ray1": "Ray, 1 CPU (the actors pinned to one core)",
    "ray2": "Ray, 2 CPUs",
    "ray2_shards2": "Ray, 2 CPUs, `--ray-shards 2`",
}


def _page(cfg: Config, results: dict, same: bool) -> str:
    import datetime
    from pathlib import Path

    import assistive_arm_gym
    from assistive_arm_gym.report.sweep import commit_of, machine_line
    from assistive_arm_gym.util.machine import machine_info

    command = "python bench/ray_scaling.py" + (" --quick" if cfg.quick else "") + f" --docs {cfg.docs}"
    L = [
        "# What Ray buys on one machine",
        "",
        f"{datetime.date.today().isoformat()}, commit `{commit_of(Path(assistive_arm_gym.__file__).parent)}`, "
        f"search seed 0 (one timed run per backend), machine: {machine_line([machine_info()])}. "
        f"Regenerate: `{command}` (alone: it times the machine).",
        "",
        f"The same search (islands {list(cfg.islands)}, {cfg.train_tasks} training tasks, migration every 2 "
        f"generations) for {cfg.generations} timed generations on each backend. Driver time: the wall clock "
        "per generation outside the islands' own work; migration: the emigrants' round trip through the driver.",
        "",
        "| backend | island-generations/s | evaluations/s | driver ms per generation | ms per migration | wall s |",
        "|---|---|---|---|---|---|",
    ]
    for name, r in results.items():
        L.append(
            f"| {NAMES.get(name, name)} | {r['island_gens_per_s']:.2f} | {r['evals_per_s']:,.0f} | "
            f"{r['driver_ms_per_gen']:.1f} | {r['migration_ms']:.1f} | {r['wall_s']:.1f} |"
        )
    L += ["", f"Identical archives on every backend: {'yes' if same else '**no**'}.", ""]
    return "\n".join(L)


if __name__ == "__main__":
    main(tyro.cli(Config))
