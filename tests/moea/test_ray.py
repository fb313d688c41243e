"""The Ray backend on real Ray runtimes ([distributed] extra): a local runtime started the default way,
and a 2-node cluster on this machine (``ray start --head`` and ``ray start --address``, each its own
raylet and object store with one CPU). Same seed, same front as the local backend, with more islands
than CPUs and the islands on both nodes; checkpoint and resume; a killed island actor ends the run with
exit 3 and a usable checkpoint; seed sweeps as Ray tasks, spread over the nodes."""

from __future__ import annotations

import json
import os
import pickle
import random
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

pytest.importorskip("ray", reason="the [distributed] extra is not installed")

from assistive_arm_gym.moea.ray_backend import actor_cpus
from tests.helpers import ROOT, run_script

# One test process runs every test that starts a local Ray runtime, one after the other (pytest -n 2 --dist loadgroup).
pytestmark = pytest.mark.xdist_group("ray")

# Islands ranking on different objectives (migrants are re-ranked inside the actors too), then the CMA-ES end push.
QUICK = ("--quick", "--no-progress", "--no-figures", "--ranks-on", "td", "ds", "tds", "--push-ends", "1", "2", "1")


def _ray_cli() -> list[str]:
    here = Path(sys.executable).with_name("ray")  # the venv's (or interpreter's) own ray script
    return [str(here)] if here.is_file() else [shutil.which("ray") or "ray"]


def _alive_nodes(address: str) -> set[str]:
    """The ids of the nodes the cluster at ``address`` counts alive (a node killed moments ago still is, ~15 s)."""
    code = (
        f"import ray; ray.init(address={address!r}, logging_level=40); print(*[n['NodeID'] for n in ray.nodes() if n['Alive']])"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    return set(proc.stdout.split()) if proc.returncode == 0 else set()


class Cluster:
    """A Ray cluster on this machine the way a user starts one: a head (``ray start --head``) and more nodes
    (``ray start --address``), one CPU each, each its own raylet and object store, in its own process group.
    Stopped by killing those groups (``ray stop`` would stop every Ray runtime on the machine)."""

    def __init__(self):
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self.address = f"127.0.0.1:{self.port}"
        self.args = ("--ray-address", self.address)
        self.temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # Ray's socket paths must stay short
        self.nodes: list[subprocess.Popen] = []
        self.killed: set[int] = set()
        self.start(["start", "--head", "--port", str(self.port), "--include-dashboard", "false", "--temp-dir", self.temp])

    def start(self, args: list[str]) -> None:
        """Start a node and wait until the cluster counts it alive."""
        before = _alive_nodes(self.address) if self.nodes else set()
        cmd = [*_ray_cli(), *args, "--block", "--num-cpus", "1", "--disable-usage-stats"]
        env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
        self.nodes.append(subprocess.Popen(cmd, start_new_session=True, env=env, **quiet))
        deadline = time.time() + 180
        while not _alive_nodes(self.address) - before:
            assert self.nodes[-1].poll() is None, f"{' '.join(cmd)} exited with {self.nodes[-1].returncode}"
            assert time.time() < deadline, f"no new node in the Ray cluster at {self.address} after 180 s"
            time.sleep(0.5)

    def add_node(self) -> None:
        self.start(["start", "--address", self.address])

    def workers(self) -> int:
        """How many nodes besides the head run (were started and not killed)."""
        return sum(p.poll() is None and i not in self.killed for i, p in enumerate(self.nodes[1:], 1))

    def kill_raylet(self, node: int = -1) -> None:
        """SIGKILL node ``node``'s raylet (0: the head's; -1: the node started last): the node dies as a machine
        that fails does."""
        node %= len(self.nodes)
        self.killed.add(node)
        pgid = self.nodes[node].pid
        for stat in Path("/proc").glob("[0-9]*/stat"):
            try:
                fields = stat.read_text().rsplit(")", 1)
                name, rest = fields[0].split("(", 1)[1], fields[1].split()
            except (OSError, IndexError):
                continue
            if name == "raylet" and int(rest[2]) == pgid:
                os.kill(int(stat.parent.name), signal.SIGKILL)
                return
        raise AssertionError(f"no raylet in the process group of node {node}")

    def kill_head(self) -> None:
        """SIGKILL everything on the head node (its GCS, raylet and the rest)."""
        os.killpg(self.nodes[0].pid, signal.SIGKILL)

    def stop(self) -> None:
        for p in reversed(self.nodes):  # a test cluster keeps nothing: no graceful stop (it takes ~30 s)
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            p.wait(60)
        shutil.rmtree(self.temp, ignore_errors=True)


@pytest.fixture(scope="module")
def two_nodes():
    """A 2-node cluster (:class:`Cluster`) for this module's runs to join with ``--ray-address``. The test of
    the front with a runtime of its own (and of the priority) starts that the default way."""
    c = Cluster()
    try:
        c.add_node()
        yield c
    finally:
        c.stop()


@pytest.fixture
def cluster(two_nodes):
    """The 2-node cluster's ``--ray-address`` flags, with both nodes alive (a test that killed one gets it back)."""
    if not two_nodes.workers():
        two_nodes.add_node()
    return two_nodes.args


@pytest.fixture(scope="module")
def local_quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "local"
    run_script("training/moea_ffnn.py", *QUICK, "--out", out)
    return out


def test_a_runtime_started_here_runs_its_workers_at_the_callers_priority_and_actors_report_their_cpu(tmp_path):
    """Ray's default (nice 15) starves the islands behind any other busy process on the machine. In the same
    runtime (one start for both): what an island costs on Ray, its actor's CPU seconds each generation
    (`RayIslands.cpu_seconds`, read by bench/ray_scaling.py's model). A run that started its runtime stops it
    before it returns (while it makes its report); a run in a runtime its caller started leaves it up."""
    code = f"""
import os, numpy as np, ray
from assistive_arm_gym import ArmSpec, FFNNArch, ObjectiveConfig
from assistive_arm_gym.moea.islands import IslandSearch
from assistive_arm_gym.moea.problem import ControllerProblem
from assistive_arm_gym.moea.ray_backend import RayIslands, start_ray
from assistive_arm_gym.moea.run import train
from assistive_arm_gym.moea.search_settings import SearchSettings
from assistive_arm_gym.moea.train_config import parse_train_config
from assistive_arm_gym.sim.tasks import make_run_tasks
quick = ["--quick", "--no-progress", "--no-figures", "--backend", "ray", "--generations", "2", "--out"]
train(parse_train_config([*quick, {str(tmp_path / "own")!r}]))
print("own runtime up after the run:", ray.is_initialized())
start_ray(num_cpus=2)
print(os.nice(0), ray.get(ray.remote(lambda: os.nice(0)).remote()))
tasks, _ = make_run_tasks(0, 2, 1, spec=ArmSpec())
problem = ControllerProblem(tasks, FFNNArch(), ArmSpec(), ObjectiveConfig(), 5.0)
search = IslandSearch(problem, SearchSettings(islands=(20, 30, 20), generations=3, migration_interval=2), seed=0)
backend = RayIslands(search)
search.use_backend(backend)
for _ in range(3):
    search.step()
print(np.array(backend.cpu_seconds).shape, min(map(min, backend.cpu_seconds)) > 0)
backend.close()
train(parse_train_config([*quick, {str(tmp_path / "callers")!r}]))
print("caller's runtime up after the run:", ray.is_initialized(), ray.get(ray.remote(lambda: 1).remote()))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().split("\n")
    assert lines[-4] == "own runtime up after the run: False"
    caller, worker = lines[-3].split()
    assert worker == caller
    assert lines[-2] == "(3, 3) True"
    assert lines[-1] == "caller's runtime up after the run: True 1"
    assert (tmp_path / "own" / "front.csv").is_file() and (tmp_path / "callers" / "front.csv").is_file()


def test_ray_backend_makes_the_local_backends_front(local_quick, tmp_path):
    out = tmp_path / "ray"
    proc = run_script("training/moea_ffnn.py", *QUICK, "--out", out, "--backend", "ray")
    assert (out / "front.csv").read_bytes() == (local_quick / "front.csv").read_bytes()

    def islands(run):  # history.csv's search columns (the islands' statistics too), not its times
        rows = (run / "history.csv").read_text().splitlines()
        keep = [i for i, name in enumerate(rows[0].split(",")) if not name.endswith("_s") and name != "wall"]
        return [[r.split(",")[i] for i in keep] for r in rows]

    history = islands(out)
    assert history == islands(local_quick) and "hv_island0" in history[0]
    assert any(r[history[0].index("migrated")] == "1" for r in history[1:])  # statistics after a migration too
    actors = json.loads((out / "ray_actors.json").read_text())
    assert len(actors["pids"]) == 3 and actors["cluster_cpus"] >= 1
    assert json.loads((out / "config.json").read_text())["config"]["backend"] == "ray"
    assert "dashboard" not in proc.stderr.lower()  # Ray's own logs stay out of the way


@pytest.mark.parametrize(
    ("cpus", "actors", "each"),
    [
        ([1, 1], 3, 0.5),  # 0.667 each would fit one actor a node: the third would wait for good
        ([2], 3, 0.6666),
        ([1, 1, 1], 3, 1.0),
        ([4, 1], 5, 1.0),
        ([1, 0.5], 2, 0.5),
        ([0.5], 1, 0.5),
        ([], 3, 0.0),
        ([0, 0], 1, 0.0),
    ],
)
def test_island_actors_ask_for_cpus_that_fit_on_the_nodes(cpus, actors, each):
    assert actor_cpus(cpus, actors) == each
    if each:
        assert sum(int(round(c * 1e4)) // int(round(each * 1e4)) for c in cpus) >= actors


def test_three_islands_on_two_nodes_of_one_cpu_make_the_local_front(local_quick, cluster, tmp_path):
    out = tmp_path / "cluster"
    proc = run_script("training/moea_ffnn.py", *QUICK, "--out", out, "--backend", "ray", *cluster)
    assert (out / "front.csv").read_bytes() == (local_quick / "front.csv").read_bytes()
    actors = json.loads((out / "ray_actors.json").read_text())
    assert actors["cluster_cpus"] == 2 and actors["actor_cpus"] == 0.5
    assert len(actors["nodes"]) == 3 and len(set(actors["nodes"])) == 2  # both nodes work
    line = next(x for x in proc.stderr.splitlines() if x.startswith("Ray: "))
    assert "3 island actors (0.5 CPU each) on 2 nodes" in line
    assert line[len("Ray: ") :] in (out / "summary.md").read_text()


def test_ray_shards_split_each_islands_evaluation_into_tasks_same_front(local_quick, cluster, tmp_path):
    out = tmp_path / "shards"
    run_script("training/moea_ffnn.py", *QUICK, "--out", out, "--backend", "ray", *cluster, "--ray-shards", "3")
    assert (out / "front.csv").read_bytes() == (local_quick / "front.csv").read_bytes()
    bad = run_script("training/moea_ffnn.py", *QUICK, "--out", tmp_path / "bad", "--ray-shards", "2", check=False)
    assert bad.returncode == 2 and "--ray-shards need --backend ray" in bad.stderr


def test_ray_backend_checkpoint_and_resume(local_quick, cluster, tmp_path):
    out = tmp_path / "stopped"
    stopped = run_script(
        "training/moea_ffnn.py", *QUICK, "--out", out, "--backend", "ray", *cluster, "--stop-after", "5", check=False
    )
    assert stopped.returncode == 130, stopped.stderr
    assert not (out / "front.csv").exists()
    with open(out / "checkpoint.pkl", "rb") as f:
        assert pickle.load(f).generation == 5  # the islands came back from the actors into the checkpoint
    run_script("training/moea_ffnn.py", "--resume", out, "--no-progress", "--no-figures", "--backend", "ray", *cluster)
    assert (out / "front.csv").read_bytes() == (local_quick / "front.csv").read_bytes()


def _disturbed(script: str, args, ready, disturb, timeout: float = 600) -> tuple[int, str]:
    """Run ``script`` with ``args`` as a user does; once ``ready()`` holds, call ``disturb()``; the exit code and
    stderr. Never a hang: the waits are bounded."""
    cmd = [sys.executable, str(ROOT / script), *map(str, args)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    try:
        deadline = time.time() + 300  # a hang guard: the wait is on the files, however loaded the machine
        while not ready():
            assert proc.poll() is None, proc.communicate()
            assert time.time() < deadline, "nothing to disturb within 300 s"
            time.sleep(0.1)
        disturb()
        _, err = proc.communicate(timeout=timeout)
    finally:
        proc.kill()
    return proc.returncode, err


LONG = (*QUICK, "--generations", "60", "--checkpoint-interval", "4")


@pytest.fixture(scope="module")
def long_local(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "long"
    run_script("training/moea_ffnn.py", *LONG, "--out", out)
    return out


def _started(out: Path):
    return lambda: (out / "ray_actors.json").is_file() and (out / "history.csv").is_file()


def test_a_killed_island_actor_is_redone_from_the_checkpoint_with_the_same_front(long_local, cluster, tmp_path):
    out = tmp_path / "killed"

    def kill_an_actor():
        os.kill(json.loads((out / "ray_actors.json").read_text())["pids"][1], signal.SIGKILL)

    args = (*LONG, "--out", out, "--backend", "ray", *cluster)
    code, err = _disturbed("training/moea_ffnn.py", args, _started(out), kill_an_actor)
    assert code == 0, err
    redone = [x for x in err.splitlines() if "are redone from the checkpoint of generation" in x]
    assert len(redone) == 1 and redone[0].startswith("an island's Ray actor died (") and "Traceback" not in err
    assert (out / "front.csv").read_bytes() == (long_local / "front.csv").read_bytes()


@pytest.mark.slow
def test_a_worker_node_killed_at_random_moments_costs_a_redo_not_the_front(long_local, two_nodes, cluster, tmp_path):
    rng = random.Random(7)
    for k in range(5):
        if not two_nodes.workers():
            two_nodes.add_node()  # the node comes back, and the next run uses it again
        out = tmp_path / f"node{k}"

        def kill_the_node():
            time.sleep(rng.uniform(0.0, 3.0))
            two_nodes.kill_raylet()

        args = (*LONG, "--out", out, "--backend", "ray", *cluster)
        code, err = _disturbed("training/moea_ffnn.py", args, _started(out), kill_the_node)
        assert code == 0 and "Traceback" not in err, err
        assert any("are redone from the checkpoint of generation" in x for x in err.splitlines()), err
        assert (out / "front.csv").read_bytes() == (long_local / "front.csv").read_bytes()


@pytest.mark.slow
def test_a_lost_head_stops_the_run_in_one_line_and_resume_finishes_it(long_local, tmp_path):
    c = Cluster()
    try:
        c.add_node()
        out = tmp_path / "headless"
        code, err = _disturbed(
            "training/moea_ffnn.py", (*LONG, "--out", out, "--backend", "ray", *c.args), _started(out), c.kill_head
        )
    finally:
        c.stop()
    assert code == 3, err
    lines = [x for x in err.splitlines() if x.strip() and not x.startswith("Ray: ")]
    assert len(lines) == 1 and lines[0].startswith("error: the Ray cluster's head is gone") and f"--resume {out}" in lines[0], err
    run_script("training/moea_ffnn.py", "--resume", out, "--no-progress", "--no-figures")
    assert (out / "front.csv").read_bytes() == (long_local / "front.csv").read_bytes()


def test_a_five_seed_sweep_on_both_nodes_matches_the_local_sweep(cluster, tmp_path):
    seeds = ("--seeds", "3", "4", "5", "6", "7")
    local = tmp_path / "local"
    run_script("training/sweep.py", *seeds, "--quick", "--out", local, "--no-figures", "--no-progress")
    ray_out = tmp_path / "ray"
    flags = ("--quick", "--out", ray_out, "--no-figures", "--backend", "ray", *cluster, "--no-progress")
    proc = run_script("training/sweep.py", *seeds, *flags)
    assert "backend ray" in proc.stdout
    where = json.loads((ray_out / "ray_runs.json").read_text())
    assert sorted(where) == list(seeds[1:]) and len({w["node"] for w in where.values()}) == 2  # split over both nodes
    for s in seeds[1:]:
        assert (ray_out / f"seed{s}" / "front.csv").read_bytes() == (local / f"seed{s}" / "front.csv").read_bytes()
    rows = [
        [{k: v for k, v in r.items() if k != "wall"} for r in json.loads((d / "sweep.json").read_text())["rows"]]
        for d in (local, ray_out)
    ]
    assert rows[0] == rows[1]


@pytest.mark.slow
def test_islands_waiting_for_cpus_held_by_other_work_say_so_then_run(local_quick, cluster, tmp_path):
    import ray

    ray.init(address=cluster[1], logging_level=40)
    try:
        hog = ray.remote(num_cpus=1)(lambda: time.sleep(600))
        held = [hog.remote(), hog.remote()]  # both nodes' CPUs, for as long as this test wants
        out = tmp_path / "waiting"
        cmd = [sys.executable, str(ROOT / "training/moea_ffnn.py"), *QUICK, "--out", str(out), "--backend", "ray", *cluster]
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
        try:
            line = proc.stderr.readline()
            while line and "waiting for Ray to place" not in line:
                line = proc.stderr.readline()
            assert "3 of 3 island actors (0.5 CPU each)" in line and "2 CPUs, 0 of them free" in line, line
            for ref in held:
                ray.cancel(ref, force=True)
            _, err = proc.communicate(timeout=300)
        finally:
            proc.kill()
        assert proc.returncode == 0, err
        assert (out / "front.csv").read_bytes() == (local_quick / "front.csv").read_bytes()
    finally:
        ray.shutdown()


@pytest.mark.slow
def test_a_worker_node_killed_in_a_sweep_costs_a_redo_not_a_front(two_nodes, cluster, tmp_path):
    flags = ("--seeds", "3", "4", "--quick", "--no-figures", "--no-progress", "--generations", "60")
    local = tmp_path / "local"
    run_script("training/sweep.py", *flags, "--out", local)
    rng, lost = random.Random(11), 0
    for k in range(5):
        if not two_nodes.workers():
            two_nodes.add_node()
        out = tmp_path / f"sweep{k}"

        def kill_the_node():
            time.sleep(rng.uniform(0.0, 2.0))
            two_nodes.kill_raylet()

        def running(out=out):
            return any(out.glob("seed*/history.csv"))

        code, err = _disturbed("training/sweep.py", (*flags, "--out", out, "--backend", "ray", *cluster), running, kill_the_node)
        assert code == 0 and "Traceback" not in err, err
        lost += sum("was lost on Ray" in x and "goes on from its last checkpoint" in x for x in err.splitlines())
        for s in (3, 4):
            assert (out / f"seed{s}" / "front.csv").read_bytes() == (local / f"seed{s}" / "front.csv").read_bytes()
    assert lost >= 3  # most kills land on a running seed (one may find its node's seed done already)


def test_the_example_cluster_launcher_file_is_valid_for_ray():
    jsonschema, yaml = pytest.importorskip("jsonschema"), pytest.importorskip("yaml")  # both come with Ray
    import ray.autoscaler

    schema = json.loads((Path(ray.autoscaler.__file__).parent / "ray-schema.json").read_text())
    cfg = yaml.safe_load((ROOT / "examples/clusters/on_premises.yaml").read_text())
    jsonschema.validate(cfg, schema)
    assert cfg["max_workers"] == len(cfg["provider"]["worker_ips"])
    starts = [cfg["head_start_ray_commands"][-1], cfg["worker_start_ray_commands"][-1]]
    assert all(c.startswith("RAY_worker_niceness=0 ray start") for c in starts)  # islands not behind other work
