"""The Ray backend on a real local Ray runtime ([distributed] extra): same seed, same front as the
local backend; checkpoint and resume; a killed island actor ends the run with exit 3 and a usable
checkpoint; seed sweeps as Ray tasks."""

from __future__ import annotations

import json
import os
import pickle
import signal
import subprocess
import sys
import time

import pytest

pytest.importorskip("ray", reason="the [distributed] extra is not installed")

from tests.helpers import ROOT, run_script

# One test process runs every test that starts a local Ray runtime, one after the other (pytest -n 2 --dist loadgroup).
pytestmark = pytest.mark.xdist_group("ray")

# Islands ranking on different objectives (migrants are re-ranked inside the actors too), then the CMA-ES end push.
QUICK = ("--quick", "--no-progress", "--no-figures", "--ranks-on", "td", "ds", "tds", "--push-ends", "1", "2", "1")


@pytest.fixture(scope="module")
def cluster():
    """One local Ray runtime for this module's runs to join with ``--ray-address`` (the way a cluster is
    used): a runtime start costs ~10 s here, and each test would otherwise start its own. The test of
    the front (and of the priority) still starts its own runtime, the default way."""
    from assistive_arm_gym.moea.ray_backend import start_ray

    ray = start_ray(num_cpus=2)
    yield ("--ray-address", ray.get_runtime_context().gcs_address)
    ray.shutdown()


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
    for s in (3, 4):
        assert (ray_out / f"seed{s}" / "front.csv").read_bytes() == (local / f"seed{s}" / "front.csv").read_bytes()
    rows = [
        [{k: v for k, v in r.items() if k != "wall"} for r in json.loads((d / "sweep.json").read_text())["rows"]]
        for d in (local, ray_out)
    ]
    assert rows[0] == rows[1]
