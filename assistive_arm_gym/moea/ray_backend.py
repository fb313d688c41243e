"""The islands on Ray: each island is an actor holding its island (population, generator,
operators) and evaluating its own offspring; migration and competition go through the driver at
the same synchronous points as [`LocalIslands`][assistive_arm_gym.moea.islands.LocalIslands], with the same island operations,
so a Ray run and a local run of one config make the same search (the same ``front.csv``).

Needs the ``[distributed]`` extra (``pip install -e '.[distributed]'``). Without an address a
local Ray runtime starts with the machine's cores; ``address="auto"`` joins a running cluster
(``ray start --head`` on one machine, ``ray start --address=HEAD:6379`` on the others).
"""

from __future__ import annotations

import logging
import os
import sys
import threading
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from assistive_arm_gym.evaluation.results import Evaluation
from assistive_arm_gym.moea.islands import IslandSearch
from assistive_arm_gym.moea.operators import island_stats
from assistive_arm_gym.moea.problem import deal, timed_evaluation

__all__ = [
    "PLACE_RETRY_S",
    "PLACE_WAIT_S",
    "IslandLost",
    "RayIslands",
    "actor_cpus",
    "head_is_up",
    "node_cpus",
    "require_ray",
    "start_ray",
    "stop_ray_in_background",
    "wait_ray_stopped",
]

PLACE_WAIT_S = 20.0
"""After this many seconds with an island actor still not placed, the run says what it waits for (once)."""
PLACE_RETRY_S = 120.0
"""How long island actors that die while being placed (sent to a node that died, which the cluster has
not yet found dead: about 15 s) are placed again, every 2 s, before the run gives up."""


class IslandLost(RuntimeError):
    """An island's actor (or its worker process or node) died: the run cannot go on as the same search
    from where it is. ``lost``: what died; ``generation``: the generation it died in; ``checkpoint``: the
    generation of the last checkpoint to go back to (``None``: none)."""

    lost: str = ""
    generation: int = 0
    checkpoint: int | None = None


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
    wait_ray_stopped()
    if ray.is_initialized():
        return ray
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")
    os.environ.setdefault("RAY_DEDUP_LOGS", "1")
    kw: dict[str, Any] = dict(logging_level=logging.WARNING, log_to_driver=True, configure_logging=True)
    if address:
        ray.init(address=address, **kw)
    else:
        # "local": a runtime of its own, even where a `ray start` cluster runs on this machine (Ray would join it)
        ray.init(address="local", num_cpus=num_cpus, include_dashboard=False, _system_config={"worker_niceness": 0}, **kw)
    return ray


_stopping: threading.Thread | None = None


def stop_ray_in_background() -> None:
    """Disconnect from Ray, and stop the runtime if this process started it, in a thread: Ray's shutdown waits
    1-3 s for its processes to end, which the caller spends on its own work instead (a run's report). The
    interpreter waits for the thread before it exits; [`wait_ray_stopped`][] and [`start_ray`][] wait for it too."""
    global _stopping
    ray = require_ray()

    def stop() -> None:
        try:
            ray.shutdown()
        except Exception as exc:  # the run's results are written either way
            print(f"warning: Ray did not shut down cleanly ({type(exc).__name__}: {exc})", file=sys.stderr, flush=True)

    wait_ray_stopped()
    _stopping = threading.Thread(target=stop, name="ray-shutdown")
    _stopping.start()


def wait_ray_stopped() -> None:
    """Wait for a [`stop_ray_in_background`][] under way to end (at once if none is)."""
    global _stopping
    if _stopping is not None:
        _stopping.join()
        _stopping = None


def node_cpus() -> dict[str, float]:
    """The CPUs of each node the connected Ray cluster counts alive, by node id."""
    import ray

    return {node["NodeID"]: float(node["Resources"].get("CPU", 0.0)) for node in ray.nodes() if node.get("Alive")}


def head_is_up(timeout: float = 2.0) -> bool:
    """Whether the Ray cluster's head (its GCS) still takes connections. Asked before anything that needs it
    after a loss: with the head gone, Ray's next call would wait 60 s and then end the process."""
    import socket

    import ray

    host, _, port = ray.get_runtime_context().gcs_address.rpartition(":")
    try:
        socket.create_connection((host, int(port)), timeout=timeout).close()
    except OSError:
        return False
    return True


class _Island:
    """One island in an actor: its algorithm and its own copy of the problem. It evaluates its
    offspring in-process, or with ``shards > 1`` as that many Ray tasks (controllers dealt into
    shards, [`deal`][assistive_arm_gym.moea.problem.deal], put back in order: the same numbers as one evaluation)."""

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
            # a pure function of its inputs: a task lost with its node is simply run again elsewhere
            self._task = ray.remote(num_cpus=1, max_retries=3)(timed_evaluation)
        parts = deal(X, min(self.shards, len(X)))
        args = (p.tasks, p.arch, p.spec, p.cfg, p.max_steps, p.dtype, p.scene, p.misses)
        done = ray.get([self._task.remote(x, *args) for x in parts])
        return Evaluation.concat([d[0] for d in done], interleaved=True), float(sum(d[1] for d in done))

    def where(self) -> tuple[int, str, str]:
        """This actor's process id, Ray node id and node address."""
        import ray

        return os.getpid(), ray.get_runtime_context().get_node_id(), ray.util.get_node_ip_address()

    def generation(self) -> tuple:
        clock = time.perf_counter
        cpu = time.process_time()
        t = clock()
        X = self.alg.ask()
        mating = clock() - t
        ev, work = self._evaluate(X)
        t = clock()
        self.alg.tell(X, ev.objectives, ev.constraint)
        survival = clock() - t
        stats = island_stats(self.alg)  # what the driver asks next: sent with the generation, not in a round trip
        return (
            X,
            ev.objectives,
            ev.constraint,
            ev.steps,
            {"mating": mating, "evaluation_work": work, "survival": survival},
            time.process_time() - cpu,
            stats,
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


def actor_cpus(node_cpus: Sequence[float], actors: int) -> float:
    """The most CPUs, at most 1, that each of ``actors`` actors can ask for so that all of them fit on nodes
    of ``node_cpus`` CPUs, in Ray's steps of 0.0001 (0 if they cannot: no node has a CPU). An actor lives on
    one node, so the fractions add up per node: 3 islands on 2 nodes of 1 CPU ask for 0.5 each, not 0.667
    (two of 0.667 do not fit on one node, and the third would wait for good)."""
    units = [int(round(c * 1e4)) for c in node_cpus if c > 0]
    best = 0
    for have in units:
        for k in range(1, actors + 1):
            u = min(10_000, have // k)
            if u > best and sum(m // u for m in units) >= actors:
                best = u
    return best / 1e4


class RayIslands:
    """The backend of [`IslandSearch`][] with one Ray actor per island.

    Actors ask for the CPUs that let all of them fit on the cluster's nodes ([`actor_cpus`][]), at most
    one each, so more islands than CPUs still all start (they then share the CPUs), spread over the
    nodes. An actor still not placed after [`PLACE_WAIT_S`][] (the CPUs are held by other work) is said
    in one line, with what the cluster has free. With ``shards > 1`` each island's evaluation is split
    into that many Ray tasks of one CPU each, which the cluster places wherever it has CPUs; the
    actors then ask for none (they only breed and wait), so the tasks always find room; a task lost with
    its node runs again elsewhere (up to 3 times: it is a pure function of its inputs). A dead
    actor raises [`IslandLost`][] from the next call that needs it (Ray does not
    restart them: a restarted island would have lost its state); the run then goes back to its last
    checkpoint with new actors ([`train`][assistive_arm_gym.moea.run.train]). Actors that die while being
    placed are placed again, for up to [`PLACE_RETRY_S`][]. ``pids``, ``nodes`` and ``node_ips``:
    where each island runs.
    """

    def __init__(self, search: IslandSearch, shards: int = 0):
        ray = require_ray()
        self.ray, self.search = ray, search
        self.actors: list[Any] = []
        deadline = time.monotonic() + PLACE_RETRY_S
        while True:  # an actor sent to a node that died, not yet known dead (~15 s): place them all again
            try:
                where = self._place(shards)
                break
            except IslandLost as exc:
                self.close()
                if time.monotonic() > deadline:
                    raise IslandLost(f"the island actors found no place on the cluster in {PLACE_RETRY_S:g} s ({exc})") from None
                time.sleep(2.0)
        self.cpu_seconds: list[list[float]] = []
        """Each island actor's CPU seconds (its process's) in each generation so far: what an island costs on Ray."""
        self.pids = [w[0] for w in where]
        self.nodes = [w[1] for w in where]
        self.node_ips = [w[2] for w in where]

    def _place(self, shards: int) -> list[tuple[int, str, str]]:
        """Start one actor per island on the nodes alive now; each one's `_Island.where`. ``IslandLost`` if
        one dies on the way or a node joins or leaves while some wait (the share of a CPU each is then another)."""
        ray, n = self.ray, len(self.search.islands)
        alive = node_cpus()
        cpus = list(alive.values())
        self.cpus = 0.0 if shards > 1 else actor_cpus(cpus, n)
        if shards <= 1 and self.cpus == 0:
            raise ValueError(f"the Ray cluster has no node with a CPU for the {n} island actors (its nodes' CPUs: {cpus})")
        remote = ray.remote(num_cpus=self.cpus, max_restarts=0, scheduling_strategy="SPREAD")(_Island)
        self.actors = [remote.remote(alg, shards) for alg in self.search.islands]
        refs = [a.where.remote() for a in self.actors]
        said, t0 = False, time.monotonic()
        while True:
            ready, pending = ray.wait(refs, num_returns=len(refs), timeout=1.0)
            self._get(ready)  # one that died on the way raises here
            if not pending:
                return self._get(refs)
            if node_cpus().keys() != alive.keys():
                raise IslandLost("the cluster's nodes changed while the island actors were being placed")
            if not said and time.monotonic() - t0 > PLACE_WAIT_S:
                said = True
                print(
                    f"waiting for Ray to place {len(pending)} of {n} island actors ({self.cpus:g} CPU each): the "
                    f"cluster's {len(alive)} nodes have {sum(alive.values()):g} CPUs, "
                    f"{ray.available_resources().get('CPU', 0.0):g} of them free",
                    file=sys.stderr,
                    flush=True,
                )

    def _get(self, refs):
        lost = (
            self.ray.exceptions.RayActorError,  # its process died, or its node (ActorUnavailableError, ActorDiedError)
            self.ray.exceptions.WorkerCrashedError,
            self.ray.exceptions.NodeDiedError,
            self.ray.exceptions.ObjectLostError,  # a result that lived on a node that died
        )
        try:
            return self.ray.get(refs)
        except lost as exc:
            raise IslandLost(f"an island's Ray actor died ({type(exc).__name__})") from None  # Ray's logs say more
        except self.ray.exceptions.RayTaskError as exc:  # in the actor: one of its --ray-shards tasks was lost
            if not isinstance(exc.cause, lost):
                raise
            raise IslandLost(f"an island's Ray evaluation task died ({type(exc.cause).__name__})") from None

    in_flight = False
    """Actors never start a generation early (each works on its own island already)."""

    def generation(self, spent: dict[str, float], ahead: bool = False) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """One generation of every actor's island (``ahead`` is not needed: each actor works on its own)."""
        t = time.perf_counter()
        results = self._get([a.generation.remote() for a in self.actors])
        spent["evaluation_wait"] += time.perf_counter() - t
        out, cpu, stats = [], [], []
        for X, F, G, steps, timing, island_cpu, island in results:
            self.search.problem.steps += steps
            for key, seconds in timing.items():
                spent[key] += seconds
            out.append((X, F, G))
            cpu.append(island_cpu)
            stats.append(island)
        self.cpu_seconds.append(cpu)
        self._stats = stats
        return out

    _stats: list | None = None
    """The islands' statistics as their generation left them, until a migration or a competition changes them."""

    def stats(self) -> list[tuple[float, int, int]]:
        if self._stats is None:
            self._stats = self._get([a.stats.remote() for a in self.actors])
        return list(self._stats)

    def emigrants(self, m: int) -> list:
        return self._get([a.emigrants.remote(m) for a in self.actors])

    def immigrate(self, incoming: list) -> None:
        self._stats = None
        self._get([a.immigrate.remote(pop) for a, pop in zip(self.actors, incoming)])

    def give_up(self, i: int, give: int):
        self._stats = None
        return self._get(self.actors[i].give_up.remote(give))

    def absorb(self, i: int, incoming: list) -> None:
        self._stats = None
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
        self._stats = None
