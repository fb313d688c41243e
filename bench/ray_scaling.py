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
It also times what a small run costs on Ray end to end: ``assistive-arm train --quick`` in a process of its
own on each backend (Ray's runtime start, the actors' placement, the search, the shutdown).
Figures are measured, never asserted. Run it alone: the machine has 2 cores.

With ``--ray-address ADDR`` the same search also runs on that cluster (a cluster of several nodes), and a
model of the wall clock against nodes is checked against the 1-CPU runtime and the cluster. The model is
built from costs measured in another run than the ones it predicts, not fitted to them: each island actor's
CPU seconds in each timed generation of the 2-CPU run (what the actors report), shared with the islands on
the same node by that node's CPUs, with the CPU of Ray's own processes (raylet, GCS, agents) in that run;
each generation's most loaded CPU sets its pace; plus the 1-CPU run's driver share per generation and its
migrations. It predicts the 1-CPU runtime and the cluster (from where the islands actually ran), and the
same islands on 1 to 8 nodes of one CPU each
(``model_*`` line, and the figure ``ray_scaling.png`` beside the ``--docs`` page). On one machine, start
each node of a test cluster on its own core (``taskset -c 0 ray start --head ...``, ``taskset -c 1 ray start
--address ...``): Ray's CPU count is a label, and unpinned nodes share every core.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import numpy as np
import tyro

from assistive_arm_gym import ArmSpec, FFNNArch, ObjectiveConfig
from assistive_arm_gym.moea.islands import IslandSearch, LocalIslands
from assistive_arm_gym.moea.problem import ControllerProblem
from assistive_arm_gym.moea.ray_backend import RayIslands, _Island, actor_cpus, node_cpus, require_ray, start_ray
from assistive_arm_gym.moea.run import new_search
from assistive_arm_gym.moea.search_settings import SearchSettings
from assistive_arm_gym.moea.train_config import preset_config
from assistive_arm_gym.rundir.files import write_text
from assistive_arm_gym.sim.scene import Scene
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
    ray_address: Annotated[str | None, optional("ADDR")] = None
    """Also run on this Ray cluster (``ray start`` nodes) and check the model of wall clock against nodes there."""
    presets: tuple[str, ...] = ("paper", "best", "scene")
    """Presets whose whole search the model also predicts against nodes, from their own islands' measured costs."""
    repeats: int = 3
    """Runs of each Ray backend (and of the cluster), taken in turns; the tables and the model take their medians
    (this VM's speed drifts by 20 % and more from one minute to the next)."""


def _search(cfg: Config, workers: int) -> IslandSearch:
    paper = preset_config("paper")
    train, _ = make_run_tasks(0, cfg.train_tasks, 1, spec=ArmSpec())
    problem = ControllerProblem(train, FFNNArch(), ArmSpec(), ObjectiveConfig(), paper.weight_bound, workers=workers)
    strategies = tuple(paper.search.strategies[i % 3] for i in range(len(cfg.islands)))
    settings = SearchSettings(islands=cfg.islands, strategies=strategies, generations=cfg.generations + 1, migration_interval=2)
    return IslandSearch(problem, settings, seed=0)


def _ray_services_cpu(exclude: set[int]) -> float:
    """CPU seconds so far of this machine's Ray processes (raylets, GCS, agents, idle workers) other than ``exclude``."""
    total = 0.0
    for d in Path("/proc").glob("[0-9]*"):
        try:
            if int(d.name) in exclude:
                continue
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ")
            if b"/ray/" in cmd or cmd.startswith(b"ray::"):
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
                total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):  # a process that ended meanwhile
            continue
    return total


def _measure(search: IslandSearch, generations: int) -> dict:
    search.step()  # warm-up: first calls, worker start-up
    before = dict(search.timings)
    m0 = search.migrations
    ray_backend = search.backend if isinstance(search.backend, RayIslands) else None
    exclude = {os.getpid(), *(ray_backend.pids if ray_backend else ())}
    services = _ray_services_cpu(exclude) if ray_backend else 0.0
    t0 = time.perf_counter()
    for _ in range(generations):
        search.step(ahead=True)  # as the training loop does (the local backend then overlaps generations)
    wall = time.perf_counter() - t0
    services = _ray_services_cpu(exclude) - services if ray_backend else 0.0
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
        # on Ray: each island actor's CPU seconds in each timed generation, and Ray's own processes' per generation
        "island_cpu": ray_backend.cpu_seconds[-generations:] if ray_backend else None,
        "services_s": services / generations,
    }


def _median(runs: list[dict]) -> dict:
    """One backend's repeated runs as one: the median of each figure (of each island-generation's CPU seconds
    too), the first run's archive and placement; ``walls``: every run's wall clock."""
    out = dict(runs[0])
    for key, value in runs[0].items():
        if isinstance(value, float) and all(key in r for r in runs):
            out[key] = float(np.median([r[key] for r in runs]))
    if runs[0]["island_cpu"] is not None:
        out["island_cpu"] = np.median([r["island_cpu"] for r in runs], axis=0).tolist()
    out["walls"] = [r["wall_s"] for r in runs]
    out["archives_agree"] = all(np.array_equal(runs[0]["archive"], r["archive"]) for r in runs)
    return out


def node_loads(costs: list[float], nodes: list[str], cpus: dict[str, float], services: float = 0.0) -> float:
    """The most work any CPU does per generation, of the islands' ``costs`` on their ``nodes``: each node's
    islands share its CPUs (an island uses one at most) with the node's Ray processes (``services`` CPU seconds),
    so a node takes ``max(its largest, (its sum + services) / its CPUs)``."""
    on: dict[str, list[float]] = {}
    for size, node in zip(costs, nodes):
        on.setdefault(node, []).append(size)
    return max(max(max(v), (sum(v) + services) / max(cpus.get(k, 1.0), 1e-9)) for k, v in on.items())


def model_wall(load: float, t: float, driver_s: float, migration_s: float, interval: int) -> float:
    """Predicted seconds per generation: the most loaded CPU's work ``load`` (times ``t``), the driver's
    share, and a migration every ``interval`` generations."""
    return load * t + driver_s + migration_s / interval


def main(cfg: Config) -> None:
    if cfg.quick:
        cfg = Config(
            islands=(40, 40, 40),
            generations=4,
            train_tasks=2,
            docs=cfg.docs,
            quick=True,
            ray_address=cfg.ray_address,
            presets=(),
            repeats=1,
        )
    ray = require_ray()
    results = {}
    search = _search(cfg, workers=os.cpu_count() or 1)
    search.problem.start_workers()
    try:
        results["local"] = _measure(search, cfg.generations)
    finally:
        search.problem.close()
    runs, replay = _ray_runs(cfg, ray)
    results |= {name: _median(rs) for name, rs in runs.items()}
    small = _small_line(_small_runs(cfg.repeats), cfg.repeats)
    fixed = _fixed_costs(results, _empty_placement(len(cfg.islands)), len(cfg.islands))
    model = _model(cfg, results, replay)
    model["presets"] = _preset_walls(cfg, model)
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
    same = all(
        np.array_equal(results["local"]["archive"], r["archive"]) and r.get("archives_agree", True) for r in results.values()
    )
    print(f"same search on every backend (identical archives): {'yes' if same else 'NO'}")
    print(fixed)
    print(small)
    for name, (predicted, measured) in model["checks"].items():
        error = predicted / measured - 1
        print(f"model, {name}: {predicted:.3f} s per generation predicted, {measured:.3f} s measured ({error:+.0%})")
    print("model, 1 to 8 nodes of 1 CPU: " + ", ".join(f"{n}: {w:.3f} s" for n, w in model["nodes"].items()))
    if cfg.docs:
        write_text(cfg.docs, _page(cfg, results, same, model, fixed, small))
        _figure(cfg, model, Path(cfg.docs).with_suffix(".png"))
        print(f"{cfg.docs} written")
    checks = " ".join(f"model_{k}_error={p / m - 1:.3f}" for k, (p, m) in model["checks"].items())
    print(checks)
    print(
        f"local_island_gens_per_s={results['local']['island_gens_per_s']:.3f} "
        f"ray1_island_gens_per_s={results['ray1']['island_gens_per_s']:.3f} "
        f"ray2_island_gens_per_s={results['ray2']['island_gens_per_s']:.3f} "
        f"ray_migration_ms={results['ray2']['migration_ms']:.2f}"
    )


class _PerIsland(LocalIslands):
    """The local backend with each island's generation done on its own in this process by the island actor's own
    code (`_Island.generation`: mating, evaluating and ranking its offspring, its statistics), timed in CPU seconds:
    what that island's actor spends, outside Ray. A controller's evaluation does not depend on the batch it is
    in, so this is the same search as every backend's."""

    def __init__(self, search: IslandSearch):
        super().__init__(search)
        self.costs: list[list[float]] = []

    def generation(self, spent: dict[str, float], ahead: bool = False) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        out, row = [], []
        for alg in self.algs:
            X, F, G, _, _, cpu, _ = _Island(alg).generation()  # what the island's actor runs, run here
            row.append(cpu)
            out.append((X, F, G))
        self.costs.append(row)
        return out


def _ray_runs(cfg: Config, ray) -> tuple[dict[str, list[dict]], list[list[float]]]:
    """Every Ray backend's runs, ``cfg.repeats`` of each (the 2-CPU runtime's ``--ray-shards 2`` once), with
    what starting the runtime, placing the actors and shutting down took; and in the same turns the islands'
    costs in this process (``_island_costs``), their median over the turns."""
    runs: dict[str, list[dict]] = {}
    replays = []
    for rep in range(cfg.repeats):  # the runs taken in turns, so that the machine's drift reaches each alike
        replays.append(_island_costs(_search(cfg, workers=1), cfg.generations))
        for cpus, variants in ((1, (0,)), (2, (0, 2) if rep == 0 else (0,))):  # one runtime per CPU count
            t = time.perf_counter()
            start_ray(num_cpus=cpus)
            started = time.perf_counter() - t
            cores = sorted(os.sched_getaffinity(0))[:cpus]
            try:
                for shards in variants:
                    search = _search(cfg, workers=1)
                    t = time.perf_counter()
                    backend = RayIslands(search, shards)
                    placed = time.perf_counter() - t
                    search.use_backend(backend)
                    for pid in backend.pids:
                        os.sched_setaffinity(pid, cores)
                    try:
                        name = f"ray{cpus}" + (f"_shards{shards}" if shards else "")
                        r = _measure(search, cfg.generations) | {"nodes": backend.nodes, "cpus": {backend.nodes[0]: cpus}}
                        runs.setdefault(name, []).append(r | {"start_s": started, "place_s": placed})
                    finally:
                        search.backend.close()
            finally:
                t = time.perf_counter()
                ray.shutdown()
                if runs.get(f"ray{cpus}"):  # not after a run that failed
                    runs[f"ray{cpus}"][-1]["shutdown_s"] = time.perf_counter() - t
        if cfg.ray_address:
            start_ray(cfg.ray_address)
            try:
                search = _search(cfg, workers=1)
                backend = RayIslands(search)
                search.use_backend(backend)
                cpus = node_cpus()
                try:
                    runs.setdefault("cluster", []).append(
                        _measure(search, cfg.generations) | {"nodes": backend.nodes, "cpus": cpus}
                    )
                finally:
                    search.backend.close()
            finally:
                ray.shutdown()
    return runs, np.median(replays, axis=0).tolist()


def _small_runs(repeats: int) -> dict[str, dict]:
    """``assistive-arm train --quick`` end to end on each backend, ``repeats`` times in turns (medians): the
    process's wall clock, the run's search (its ``wall_clock_s``), how long the process took to end after its
    last line, and on Ray when its "Ray:" line (the island actors placed) came."""
    runs: dict[str, list[dict]] = {"local": [], "ray": []}
    with tempfile.TemporaryDirectory() as tmp:
        for _ in range(repeats):
            for backend in runs:
                out = Path(tmp) / backend
                cmd = [sys.executable, "-m", "assistive_arm_gym.commands", "train", "--quick", "--no-progress"]
                cmd += ["--backend", backend, "--out", str(out), "--overwrite"]
                t0 = time.perf_counter()
                proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
                seen: dict[str, float] = {}
                assert proc.stdout is not None
                for line in proc.stdout:
                    for mark in ("Ray: ", "run written"):
                        if line.startswith(mark):
                            seen.setdefault(mark, time.perf_counter() - t0)
                if proc.wait() != 0 or "run written" not in seen:
                    raise RuntimeError(f"{' '.join(cmd)} failed (exit {proc.returncode})")
                wall = time.perf_counter() - t0
                search = float(json.loads((out / "config.json").read_text())["wall_clock_s"])
                r = {"wall_s": wall, "search_s": search, "exit_s": wall - seen["run written"]}  # the interpreter's end
                runs[backend].append(r | ({"placed_at_s": seen["Ray: "]} if "Ray: " in seen else {}))
    return {k: {key: float(np.median([r[key] for r in rs])) for key in rs[0]} for k, rs in runs.items()}


def _small_line(small: dict, repeats: int) -> str:
    """The small runs of [`_small_runs`][] in one sentence."""
    lo, ra = small["local"], small["ray"]
    rest = (ra["wall_s"] - ra["search_s"]) - (lo["wall_s"] - lo["search_s"])
    return (
        f"A small run end to end (`assistive-arm train --quick`, the process's wall clock, median of {repeats}): "
        f"local {lo['wall_s']:.1f} s (its search {lo['search_s']:.1f} s), Ray {ra['wall_s']:.1f} s (its search "
        f"{ra['search_s']:.1f} s; the island actors placed {ra['placed_at_s']:.1f} s after the start). After their last "
        f"line the processes ended in {lo['exit_s']:.1f} s (local) and {ra['exit_s']:.1f} s (Ray). Ray's cost outside "
        f"the search: {rest:.1f} s."
    )


def _empty_placement(n: int, cpus: int = 2) -> float:
    """Seconds to place ``n`` actors that hold nothing (as many as the islands, the same share of a CPU each) on a
    fresh runtime of ``cpus`` CPUs: Ray's own part of placing the island actors, without the project's imports."""
    ray = start_ray(num_cpus=cpus)
    try:

        class Empty:
            def where(self) -> int:
                return os.getpid()

        remote = ray.remote(num_cpus=actor_cpus([float(cpus)], n), scheduling_strategy="SPREAD")(Empty)
        t = time.perf_counter()
        actors = [remote.remote() for _ in range(n)]
        ray.get([a.where.remote() for a in actors])
        return time.perf_counter() - t
    finally:
        ray.shutdown()


def _fixed_costs(results: dict, empty_s: float, n: int) -> str:
    """What a Ray run pays before and after its generations, from the 1- and 2-CPU runs' medians."""
    parts = [
        f"{NAMES[name].split(' (')[0]}: runtime start {r['start_s']:.1f} s, island actors placed {r['place_s']:.1f} s, "
        f"shutdown {r['shutdown_s']:.1f} s"
        for name in ("ray1", "ray2")
        if "start_s" in (r := results[name])
    ]
    return (
        "Ray's fixed costs of a run: " + "; ".join(parts) + f". {n} actors that hold nothing, on a fresh 2-CPU runtime, "
        f"are placed in {empty_s:.1f} s: Ray's own part of the placement (each actor a process that imports Ray); the "
        "rest is the project's modules, which each island actor imports."
    )


def _island_costs(search: IslandSearch, generations: int) -> list[list[float]]:
    """Each island's CPU seconds in each of ``generations`` generations after a warm-up one of ``search``
    (``_PerIsland``): with the bench's own search, the very generations every backend times."""
    backend = _PerIsland(search)
    search.use_backend(backend)
    for _ in range(1 + generations):
        search.step()
    return backend.costs[1:]


def _preset_search(name: str) -> IslandSearch:
    """The search of preset ``name`` as ``assistive-arm train --preset NAME`` makes it (seed 0), evaluated here."""
    cfg = preset_config(name)
    spec = ArmSpec()
    scene = Scene.from_file(cfg.scene) if cfg.scene else None
    train, _ = make_run_tasks(
        cfg.seed,
        cfg.train_tasks,
        1,
        cfg.heldout_seed,
        spec,
        cover=cfg.cover_tasks,
        scene=scene,
        line_collides_share=cfg.line_collides_share,
    )
    return new_search(cfg, train, spec, scene)


def _preset_costs(search: IslandSearch, warm: int = 5, timed: int = 2) -> list[float]:
    """Each island's CPU seconds a generation in its Ray actor (what the actors report), on a fresh 2-CPU runtime
    as the model's own costs are taken: the mean of ``timed`` generations after ``warm``."""
    ray = start_ray(num_cpus=2)
    try:
        backend = RayIslands(search)
        search.use_backend(backend)
        for _ in range(warm + timed):
            search.step()
        return np.mean(backend.cpu_seconds[warm:], axis=0).tolist()
    finally:
        ray.shutdown()  # the actors with it


def _preset_walls(cfg: Config, model: dict) -> dict[str, dict[int, float]]:
    """Each preset's predicted search wall clock (s) on 1 to 8 nodes of one CPU, from its islands' CPU seconds in
    their actors after 5 generations ([`_preset_costs`][]); the same driver, migration and Ray costs."""
    out = {}
    for name in cfg.presets:
        search = _preset_search(name)
        costs = _preset_costs(search)
        s = search.settings
        out[name] = {
            n: s.generations
            * model_wall(
                node_loads(costs, [str(i % n) for i in range(len(costs))], {}, model["services_s"]),
                1.0,
                model["driver_s"],
                model["migration_s"],
                s.migration_interval,
            )
            for n in range(1, 9)
        }
        print(f"model, preset {name}: islands {list(s.islands)} cost {', '.join(f'{c:.3f}' for c in costs)} s a generation")
    return out


def _model(cfg: Config, results: dict, replay: list[list[float]]) -> dict:
    """Wall clock per generation for the 1-CPU runtime, the cluster, and 1 to 8 nodes of one CPU, from costs
    measured elsewhere: each island actor's CPU seconds in each timed generation of the 2-CPU run, Ray's own
    processes' CPU there, and the 1-CPU run's driver share and migrations. A generation's pace is its own most
    loaded CPU's, so the loads are taken generation by generation, then averaged. ``replay``: the same islands'
    costs in this process (``_island_costs``), which give what an island costs more in an actor."""
    interval = 2
    one, two = results["ray1"], results["ray2"]
    driver_s, migration_s = one["driver_ms_per_gen"] / 1000, one["migration_ms"] / 1000
    costs, services = two["island_cpu"], two["services_s"]

    def wall(nodes: list[str], cpus: dict[str, float]) -> float:
        load = float(np.mean([node_loads(row, nodes, cpus, services) for row in costs]))
        return model_wall(load, 1.0, driver_s, migration_s, interval)

    checks = {}
    for name in ("ray1", "cluster"):  # not ray2: its costs are the model's input
        if name in results:
            r = results[name]
            checks[name] = (wall(r["nodes"], r["cpus"]), r["wall_s"] / cfg.generations)
    n_islands = len(costs[0])
    nodes = {n: wall([str(i % n) for i in range(n_islands)], {}) for n in range(1, 9)}  # SPREAD: island i on node i mod n
    return {
        "costs": [float(c) for c in np.mean(costs, axis=0)],
        "overhead": float(np.mean(costs) / np.mean(replay)),
        "services_s": services,
        "driver_s": driver_s,
        "migration_s": migration_s,
        "checks": checks,
        "nodes": nodes,
    }


def _figure(cfg: Config, model: dict, path) -> None:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(10, 3.8), dpi=110)
    FigureCanvasAgg(fig)
    ax, bx = fig.subplots(1, 2)
    ns = list(model["nodes"])
    ax.plot(ns, [model["nodes"][n] * 1000 for n in ns], "o-", label=f"model, islands {list(cfg.islands)}")
    marks = {  # where each measured run sits on the axis of nodes of 1 CPU
        "ray1": (1, "D", "measured: 1 CPU"),
        "ray2": (2, "s", "measured: 1 node of 2 CPUs"),
        "cluster": (2, "^", "measured: the cluster"),
    }
    for name, (_, measured) in model["checks"].items():
        x, mark, label = marks[name]
        ax.plot([x], [measured * 1000], mark, ms=9, label=label)
    ax.set(xlabel="nodes of 1 CPU", ylabel="wall clock per generation (ms)", title="the timed search, checked")
    ax.set_ylim(bottom=0)
    for name, walls in model.get("presets", {}).items():
        bx.plot(list(walls), list(walls.values()), "o-", label=f"--preset {name}")
    bx.set(xlabel="nodes of 1 CPU", ylabel="search wall clock (s)", title="whole searches, predicted", yscale="log")
    for a in (ax, bx):
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)


NAMES = {
    "local": "local (one forked evaluation worker per core)",
    "ray1": "Ray, 1 CPU (the actors pinned to one core)",
    "ray2": "Ray, 2 CPUs",
    "ray2_shards2": "Ray, 2 CPUs, `--ray-shards 2`",
    "cluster": "Ray cluster of `--ray-address` (its nodes' CPUs)",
}


def _page(cfg: Config, results: dict, same: bool, model: dict, fixed: str, small: str) -> str:
    import datetime

    import assistive_arm_gym
    from assistive_arm_gym.report.sweep import commit_of, machine_line
    from assistive_arm_gym.util.machine import machine_info

    command = (
        "python bench/ray_scaling.py"
        + (" --quick" if cfg.quick else "")
        + (" --ray-address ADDR" if cfg.ray_address else "")
        + f" --docs {cfg.docs}"
    )
    L = [
        "# What Ray buys on one machine" + (" and on a cluster" if "cluster" in results else ""),
        "",
        f"{datetime.date.today().isoformat()}, commit `{commit_of(Path(assistive_arm_gym.__file__).parent)}`, "
        f"search seed 0 (each Ray backend run {cfg.repeats} times, in turns, and its median taken), "
        f"machine: {machine_line([machine_info()])}. "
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
    L += ["", f"Identical archives on every backend: {'yes' if same else '**no**'}.", "", fixed, "", small, ""]
    L += [
        "## Wall clock against nodes",
        "",
        *(
            [
                f"The cluster (`ADDR`): {len(results['cluster']['cpus'])} nodes of "
                f"{', '.join(f'{c:g}' for c in results['cluster']['cpus'].values())} CPUs; its islands ran on "
                f"{len(set(results['cluster']['nodes']))} of them.",
                "",
            ]
            if "cluster" in results
            else []
        ),
        "A model from costs measured in other runs than the ones it predicts: each island actor's CPU seconds in "
        "each timed generation of the 2-CPU run (on average "
        f"{', '.join(f'{c:.3f}' for c in model['costs'])} s; {model['overhead'] - 1:+.0%} against the same "
        "islands' work in one plain process), the CPU of this machine's Ray processes during it (raylets, GCS, "
        "agents; a test cluster's included) "
        f"({model['services_s'] * 1e3:.1f} ms per generation), and the 1-CPU run's driver share "
        f"({model['driver_s'] * 1e3:.1f} ms per generation) and migration "
        f"({model['migration_s'] * 1e3:.1f} ms, every 2 generations). A node's islands share its CPUs with its "
        "Ray processes; each generation's most loaded CPU sets its pace.",
        "",
        "| run | predicted s per generation | measured (median) | measured, each run | error |",
        "|---|---|---|---|---|",
    ]
    for name, (p, m) in model["checks"].items():
        each = ", ".join(f"{w / cfg.generations:.3f}" for w in results[name]["walls"])
        L.append(f"| {NAMES.get(name, name)} | {p:.3f} | {m:.3f} | {each} | {p / m - 1:+.0%} |")
    L += [
        "",
        "Predicted for 1 to 8 nodes of one CPU each (island i on node i mod n, as Ray's SPREAD places them): "
        + ", ".join(f"{n}: {w:.3f} s" for n, w in model["nodes"].items())
        + f". Past {len(cfg.islands)} nodes nothing changes: each island already has a CPU.",
        "",
        f"![wall clock per generation against nodes]({Path(cfg.docs).with_suffix('.png').name})",
        "",
    ]
    if model.get("presets"):
        L += [
            "Whole searches, predicted the same way from each preset's own islands (its islands, tasks, scene and "
            "controller), their actors' CPU seconds a generation after 5 generations on a 2-CPU runtime; the same "
            "driver, migration and Ray costs: search wall clock in seconds.",
            "",
            "| preset | " + " | ".join(f"{n} node{'s' * (n > 1)}" for n in range(1, 9)) + " |",
            "|---|" + "---|" * 8,
        ]
        for name, walls in model["presets"].items():
            L.append(f"| {name} | " + " | ".join(f"{w:,.0f}" for w in walls.values()) + " |")
        L.append("")
    return "\n".join(L)


if __name__ == "__main__":
    main(tyro.cli(Config))
