"""The Ray backend on real Ray runtimes ([distributed] extra): a local runtime started the default way,
and a 2-node cluster on this machine (``ray start --head`` and ``ray start --address``, each its own
raylet and object store with one CPU). Same seed, same front as the local backend, with more islands
than CPUs and the islands on both nodes; checkpoint and resume; a killed island actor ends the run with
exit 3 and a usable checkpoint; seed sweeps as Ray tasks, spread over the nodes."""

from __future__ import annotations

import json
import os
import pickle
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


def _alive_nodes(address: str) -> int:
    code = f"import ray; ray.init(address={address!r}, logging_level=40); print(sum(n['Alive'] for n in ray.nodes()))"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    return int(proc.stdout.split()[-1]) if proc.returncode == 0 and proc.stdout.split() else 0


@pytest.fixture(scope="module")
def cluster():
    """A 2-node Ray cluster for this module's runs to join with ``--ray-address`` (the way a cluster is used):
    a head and a second node, one CPU each, each in its own process group, stopped by signalling those
    groups (``ray stop`` would stop every Ray runtime on the machine). The test of the front with a
    runtime of its own (and of the priority) starts that the default way."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"127.0.0.1:{port}"
    temp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # Ray's socket paths must stay short
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    common = ["--block", "--num-cpus", "1", "--disable-usage-stats"]
    nodes = []

    def start(args, want):
        cmd = [*_ray_cli(), *args, *common]
        nodes.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True, env=env))
        deadline = time.time() + 180
        while _alive_nodes(address) < want:
            assert nodes[-1].poll() is None, f"{' '.join(cmd)} exited with {nodes[-1].returncode}"
            assert time.time() < deadline, f"the Ray cluster at {address} has no {want} nodes after 180 s"
            time.sleep(0.5)

    try:
        start(["start", "--head", "--port", str(port), "--include-dashboard", "false", "--temp-dir", temp], 1)
        start(["start", "--address", address], 2)
        yield ("--ray-address", address)
    finally:
        for p in reversed(nodes):  # a test cluster keeps nothing: no graceful stop (it takes ~30 s)
            os.killpg(p.pid, signal.SIGKILL)
            p.wait(60)
        shutil.rmtree(temp, ignore_errors=True)


@pytest.fixture(scope="module")
def local_quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "local"
    run_script("training/moea_ffnn.py", *QUICK, "--out", out)
    return out


def test_a_runtime_started_here_runs_its_workers_at_the_callers_priority():
    # Ray's default (nice 15) starves the islands behind any other busy process on the machine.
    code = (
        "import os, ray; from assistive_arm_gym.moea.ray_backend import start_ray; start_ray(num_cpus=1); "
        "print(os.nice(0), ray.get(ray.remote(lambda: os.nice(0)).remote()))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode == 0, proc.stderr
    caller, worker = proc.stdout.split()[-2:]
    assert worker == caller


def test_ray_backend_makes_the_local_backends_front(local_quick, tmp_path):
    out = tmp_path / "ray"
    proc = run_script("training/moea_ffnn.py", *QUICK, "--out", out, "--backend", "ray")
    assert (out / "front.csv").read_bytes() == (local_quick / "front.csv").read_bytes()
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


def test_killed_island_actor_exits_3_with_a_usable_checkpoint(cluster, tmp_path):
    long = (*QUICK, "--generations", "20", "--checkpoint-interval", "2")
    out = tmp_path / "killed"
    proc = subprocess.Popen(
        [sys.executable, str(ROOT / "training/moea_ffnn.py"), *long, "--out", str(out), "--backend", "ray", *cluster],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    try:
        deadline = time.time() + 300  # a hang guard: the wait is on the files, however loaded the machine
        while not ((out / "ray_actors.json").is_file() and (out / "history.csv").is_file()):
            assert proc.poll() is None, proc.communicate()
            assert time.time() < deadline, "no island actor and no generation within 300 s"
            time.sleep(0.2)
        pid = json.loads((out / "ray_actors.json").read_text())["pids"][1]
        os.kill(pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=60)  # never a hang
    finally:
        proc.kill()
    assert proc.returncode == 3, err
    assert "Ray actor died" in err and f"--resume {out}" in err
    assert not (out / "front.csv").exists()
    # The checkpoint is usable: resumed (here on the local backend), the run ends with the front of
    # the same run never interrupted.
    run_script("training/moea_ffnn.py", "--resume", out, "--no-progress", "--no-figures")
    whole = tmp_path / "whole"
    run_script("training/moea_ffnn.py", *long, "--out", whole)
    assert (out / "front.csv").read_bytes() == (whole / "front.csv").read_bytes()


def test_sweep_on_ray_tasks_matches_the_local_sweep(cluster, tmp_path):
    local = tmp_path / "local"
    run_script("training/sweep.py", "--seeds", "3", "4", "--quick", "--out", local, "--no-figures", "--no-progress")
    ray_out = tmp_path / "ray"
    proc = run_script(
        "training/sweep.py",
        "--seeds",
        "3",
        "4",
        "--quick",
        "--out",
        ray_out,
        "--no-figures",
        "--backend",
        "ray",
        *cluster,
        "--no-progress",
    )
    assert "backend ray" in proc.stdout
    where = json.loads((ray_out / "ray_runs.json").read_text())
    assert sorted(where) == ["3", "4"] and len({w["node"] for w in where.values()}) == 2  # spread over both nodes
    for s in (3, 4):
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
