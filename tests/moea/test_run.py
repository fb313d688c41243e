"""The main job, `training/moea_ffnn.py`, run as a user runs it (subprocess, --quick)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import assistive_arm_gym as aag
from assistive_arm_gym.moea.islands import IslandSearch
from assistive_arm_gym.rundir.columns import MOEA_FRONT_COLUMNS as FRONT_COLUMNS
from assistive_arm_gym.rundir.contents import read_tasks
from tests.helpers import ROOT, read_csv, run_script

SCRIPT = ROOT / "training" / "moea_ffnn.py"


def run(*args, check=True):
    if args and args[0] != "select":
        args = (*args, "--no-figures")  # figures are tested in tests/report
    return run_script("training/moea_ffnn.py", *args, check=check)


@pytest.fixture(scope="module")
def quick_run(quick_moea_run):
    return quick_moea_run  # seed 3, see conftest.py


def test_outputs_exist_and_parse(quick_run):
    out = quick_run
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["status"] == "finished"
    assert cfg["config"]["seed"] == 3 and cfg["spec"]["dt"] == aag.ArmSpec().dt
    assert aag.ArmSpec.from_dict(cfg["spec"]) == aag.ArmSpec()
    tasks = json.loads((out / "tasks.json").read_text())
    assert len(tasks["train"]) == cfg["config"]["train_tasks"] and len(tasks["heldout"]) == cfg["config"]["heldout_tasks"]
    for t in tasks["train"] + tasks["heldout"]:
        assert len(t["start_q"]) == 3 and len(t["goal"]) == 3
    rows = read_csv(out / "front.csv")
    assert list(rows[0].keys())[: len(FRONT_COLUMNS)] == FRONT_COLUMNS
    assert len(rows) >= 3, "the quick run should find a front of a few controllers"
    ids = {r["id"] for r in rows}
    assert ids == {p.stem for p in (out / "controllers").glob("*.safetensors")}
    selected = json.loads((out / "selected.json").read_text())
    assert set(selected) == {"glass_of_water", "empty_bottle", "shortest_path", "balanced"}
    assert all(sel["id"] in ids for sel in selected.values())
    # validation: its own tasks, every member's share with its interval, picks that respect the floor
    assert len(tasks["validation"]) == cfg["config"]["validation_tasks"]
    assert not {tuple(t["goal"]) for t in tasks["validation"]} & {tuple(t["goal"]) for t in tasks["train"] + tasks["heldout"]}
    val = {r["id"]: float(r["validation_success"]) for r in rows}
    for r in rows:
        assert float(r["validation_low"]) <= float(r["validation_success"]) <= float(r["validation_high"])
    floor = cfg["config"]["min_validation_success"]
    for sel in selected.values():
        assert sel["validation_success"] == val[sel["id"]]
        assert (sel["validation_success"] >= floor) if sel["validated"] else (sel["validation_success"] == max(val.values()))
        assert set(sel["paper_tasks"]) == {"P1", "P2"} and sel["paper_tasks"]["P1"]["reached"]  # P1 is a training task
    summary = (out / "summary.md").read_text()
    assert f"at least {floor:.0%} of the {cfg['config']['validation_tasks']} validation tasks" in summary
    assert ("No front member reaches" in summary) == (not all(s["validated"] for s in selected.values()))
    assert "P1" in summary and "P2" in summary and "held-out" in summary.lower()
    workers = cfg["evaluation_workers"]  # the local backend's worker processes (one per core by default)
    assert ("workers were idle" in summary) == (workers > 1)
    assert (out / "checkpoint.pkl").is_file()


def test_front_objectives_are_what_the_env_measures(quick_run):
    """A front member replayed through gymnasium.make gives the objectives front.csv reports."""
    import gymnasium as gym

    rows = read_csv(quick_run / "front.csv")
    tasks = read_tasks(quick_run)[0]
    row = rows[0]
    net = aag.load_controller(quick_run / "controllers" / f"{row['id']}.safetensors")
    env = gym.make("AssistiveArmReach-v0", obs_mode=net.obs_mode)
    per_task = []
    for task in tasks:
        obs, info = env.reset(options={"task": task})
        done = False
        while not done:
            obs, _, term, trunc, info = env.step(net.act(obs))
            done = term or trunc
        assert info["is_success"]
        per_task.append(info["objectives"])
    np.testing.assert_allclose(np.mean(per_task, axis=0), [float(row[k]) for k in aag.OBJECTIVE_NAMES], rtol=1e-9)
    assert float(row["train_success"]) == 1.0


def test_history_hypervolume_monotone_and_migration(quick_run):
    hist = read_csv(quick_run / "history.csv")
    cfg = json.loads((quick_run / "config.json").read_text())["config"]["search"]
    assert [int(r["generation"]) for r in hist] == list(range(1, len(hist) + 1))
    assert len(hist) == cfg["generations"]
    hv = np.array([float(r["hypervolume"]) for r in hist])
    assert np.all(np.diff(hv) >= -1e-12), hv
    assert hv[-1] > 0
    assert sum(int(r["migrated"]) for r in hist) == len(hist) // cfg["migration_interval"] > 0
    for col in ("evaluations", "front_size", "hv_island0", "hv_island1", "hv_island2"):
        assert col in hist[0]
    assert int(hist[-1]["evaluations"]) == len(hist) * sum(cfg["islands"])


def test_same_seed_same_front_and_resume_equals_uninterrupted(quick_run, tmp_path):
    again = tmp_path / "again"
    run("--quick", "--out", again, "--seed", "3", "--no-progress")
    assert (again / "front.csv").read_bytes() == (quick_run / "front.csv").read_bytes()

    resumed = tmp_path / "resumed"
    first = run("--quick", "--out", resumed, "--seed", "3", "--no-progress", "--stop-after", "5", check=False)
    assert first.returncode == 130, first.stderr
    assert "--resume" in first.stderr and not (resumed / "front.csv").exists()
    assert len(read_csv(resumed / "history.csv")) == 5
    # A fresh run into the interrupted run's directory would replace its checkpoint: refused.
    checkpoint = (resumed / "checkpoint.pkl").read_bytes()
    fresh = run("--quick", "--out", resumed, "--seed", "4", "--no-progress", check=False)
    assert fresh.returncode == 2 and "interrupted run" in fresh.stderr and f"--resume {resumed}" in fresh.stderr
    assert (resumed / "checkpoint.pkl").read_bytes() == checkpoint
    run("--resume", resumed)
    assert (resumed / "front.csv").read_bytes() == (quick_run / "front.csv").read_bytes()
    for name in ("c0000", "c0001"):
        a = aag.load_controller(resumed / "controllers" / f"{name}.safetensors").get_flat()
        b = aag.load_controller(quick_run / "controllers" / f"{name}.safetensors").get_flat()
        assert np.array_equal(a, b)


def test_a_run_stopped_while_cma_es_pushes_the_ends_resumes_to_the_same_front(tmp_path):
    push = ("--quick", "--seed", "3", "--no-progress", "--no-figures", "--generations", "8")
    push += ("--push-ends", "1", "3", "1", "--push-popsize", "6")
    whole, stopped = tmp_path / "whole", tmp_path / "stopped"
    run(*push, "--out", whole)
    hist = read_csv(whole / "history.csv")
    assert len(hist) == 8 + 5 and int(hist[-1]["evaluations"]) == 8 * 160 + 5 * 6
    assert json.loads((whole / "config.json").read_text())["config"]["search"]["push_ends"] == [1, 3, 1]
    assert "then CMA-ES pushing the front's ends for 5 generations of 6" in (whole / "summary.md").read_text()
    assert len(read_csv(whole / "front.csv")) > 5  # a front to push the ends of
    first = run(*push, "--out", stopped, "--stop-after", "10", check=False)  # after the first of three distance generations
    assert first.returncode == 130, first.stderr
    run("--resume", stopped, "--no-progress", "--no-figures")
    assert (stopped / "front.csv").read_bytes() == (whole / "front.csv").read_bytes()


def test_refuses_to_overwrite_a_finished_run(quick_run):
    proc = run("--quick", "--out", quick_run, "--no-progress", check=False)
    assert proc.returncode == 2 and "--overwrite" in proc.stderr


@pytest.mark.parametrize(
    "args, message",
    [
        (["--islands", "5", "5"], "--strategies names 3"),
        (["--strategies", "sbx_pm", "nope", "gauss"], "unknown strategies"),
        (["--obs-mode", "pixels"], "observation mode"),
        (["--generations", "0"], "--generations must be a whole number in 1..100,000"),
        (["--budget-minutes", "nan"], "--budget-minutes must be a finite number"),
        (["--migration-count", "-3"], "--migration-count must be a whole number in 0..100,000"),
        (["--stop-after", "-1"], "--stop-after must be >= 0"),
        (["--init-scale", "inf"], "--init-scale must be a positive finite number"),
    ],
)
def test_bad_settings_exit_2_with_a_reason(tmp_path, args, message):
    proc = run("--out", tmp_path / "bad", "--no-progress", *args, check=False)
    assert proc.returncode == 2 and message in proc.stderr
    assert not (tmp_path / "bad").exists()


def test_ctrl_c_stops_cleanly_with_a_checkpoint(tmp_path):
    import os
    import signal
    import time

    out = tmp_path / "interrupted"
    args = [
        sys.executable,
        str(SCRIPT),
        "--out",
        str(out),
        "--islands",
        "60",
        "60",
        "40",
        "--generations",
        "400",
        "--train-tasks",
        "2",
        "--heldout-tasks",
        "5",
        "--checkpoint-interval",
        "5",
        "--no-progress",
    ]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    ckpt = out / "checkpoint.pkl"
    deadline = time.time() + 120
    while not ckpt.exists() and time.time() < deadline:  # some generations in (the first periodic checkpoint)
        time.sleep(0.05)
    first = IslandSearch.load(ckpt).generation  # written atomically: never read half-written
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "--resume" in err
    done = IslandSearch.load(ckpt).generation
    assert done > first, "Ctrl-C writes a checkpoint of its own, after the generation under way"
    assert len(read_csv(out / "history.csv")) == done < 400


def test_wall_clock_budget_finishes_the_run_early(tmp_path):
    out = tmp_path / "budget"
    run(
        "--out",
        out,
        "--islands",
        "20",
        "20",
        "12",
        "--generations",
        "100000",
        "--budget-minutes",
        "0.05",
        "--train-tasks",
        "1",
        "--heldout-tasks",
        "5",
        "--no-progress",
    )
    cfg = json.loads((out / "config.json").read_text())
    hist = read_csv(out / "history.csv")
    assert cfg["status"] == "finished" and 0 < len(hist) < 100000
    assert float(hist[-1]["wall_s"]) >= 3.0  # 0.05 min
    assert (out / "front.csv").is_file()


def test_heldout_and_reference_files_are_what_the_evaluators_give(quick_run):
    from assistive_arm_gym.evaluation.evaluator import evaluate_policies
    from assistive_arm_gym.evaluation.indicators import wilson_interval
    from assistive_arm_gym.evaluation.reference import MinimumJerkPlanner
    from assistive_arm_gym.rundir.contents import read_heldout, read_reference, read_tasks

    out = quick_run
    _, heldout = read_tasks(out)
    rows, F = read_heldout(out)
    front = {r["id"]: r for r in read_csv(out / "front.csv")}
    assert {r["id"] for r in rows} == set(front) and F.shape == (len(rows), 3)
    row = rows[0]
    net = aag.load_controller(out / "controllers" / f"{row['id']}.safetensors")
    ev = evaluate_policies([net], heldout)
    np.testing.assert_allclose(F[0], ev.objectives[0], rtol=1e-5)
    k, n = round(float(row["success"]) * len(heldout)), len(heldout)
    assert int(row["tasks"]) == n and float(row["success"]) == pytest.approx(ev.success_rate[0], abs=1e-6)
    lo, hi = wilson_interval(k, n)
    assert float(row["success_low"]) == pytest.approx(lo, abs=1e-4) and float(row["success_high"]) == pytest.approx(hi, abs=1e-4)
    ref_rows, R = read_reference(out)
    r = ref_rows[len(ref_rows) // 2]
    planner = MinimumJerkPlanner(r["space"], int(r["steps"]))
    np.testing.assert_allclose(R[len(ref_rows) // 2], evaluate_policies([planner], heldout).objectives[0], rtol=1e-5)
    assert any(x["non_dominated"] in ("1", "True", "true") for x in ref_rows)


def test_a_second_run_on_the_same_directory_fails_at_once_naming_the_holder(tmp_path):
    import os

    from assistive_arm_gym.rundir.lock import lock_run_dir

    busy = tmp_path / "busy"
    with lock_run_dir(busy):
        proc = run("--quick", "--out", busy, "--no-progress", check=False)
        assert proc.returncode == 2 and f"in use by another run (pid {os.getpid()})" in proc.stderr
        assert not (busy / "config.json").exists()
    run("--quick", "--out", busy, "--no-progress", "--generations", "2")  # the lock went with its holder
    assert (busy / "front.csv").is_file()


def test_workers_die_with_a_killed_parent(tmp_path):
    """Forked evaluation workers exit when the training process is killed with SIGKILL."""
    import os
    import signal
    import time

    out = tmp_path / "killed"
    args = [
        sys.executable,
        str(SCRIPT),
        "--quick",
        "--out",
        str(out),
        "--generations",
        "100000",
        "--workers",
        "2",
        "--no-progress",
    ]
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def children() -> list[int]:
        try:
            text = Path(f"/proc/{proc.pid}/task/{proc.pid}/children").read_text()
        except OSError:
            return []
        return [int(c) for c in text.split()]

    def alive(pid: int) -> bool:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            return False
        return state not in ("Z", "X")  # a zombie waiting for its reaper is gone

    deadline = time.time() + 60
    while len(children()) < 2 and time.time() < deadline:
        time.sleep(0.05)
    workers = children()
    assert len(workers) >= 2, "the workers never started"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=10)
    deadline = time.time() + 10
    while any(alive(w) for w in workers) and time.time() < deadline:
        time.sleep(0.05)
    assert not any(alive(w) for w in workers), [w for w in workers if alive(w)]


def test_resume_refuses_what_it_cannot_trust(tmp_path):
    """A cut-short or foreign checkpoint, another run's tasks, or flags that --resume would ignore: exit 2, nothing run."""
    import shutil

    stopped = tmp_path / "stopped"
    first = run("--quick", "--out", stopped, "--seed", "5", "--no-progress", "--stop-after", "2", check=False)
    assert first.returncode == 130, first.stderr
    proc = run("--resume", stopped, "--generations", "5", check=False)
    assert proc.returncode == 2 and "--generations would not be applied" in proc.stderr

    other = tmp_path / "other"
    run("--quick", "--out", other, "--seed", "6", "--no-progress", "--stop-after", "2", check=False)
    mixed = tmp_path / "mixed"
    shutil.copytree(stopped, mixed)
    shutil.copy(other / "tasks.json", mixed / "tasks.json")  # another seed's tasks beside this checkpoint
    proc = run("--resume", mixed, check=False)
    assert proc.returncode == 2 and "not written by the run" in proc.stderr and not (mixed / "front.csv").exists()

    cut = tmp_path / "cut"
    shutil.copytree(stopped, cut)
    data = (cut / "checkpoint.pkl").read_bytes()
    (cut / "checkpoint.pkl").write_bytes(data[: len(data) // 2])
    proc = run("--resume", cut, check=False)
    assert proc.returncode == 2 and "checkpoint.pkl cannot be read" in proc.stderr and "Traceback" not in proc.stderr

    run("--resume", stopped)  # the untouched one still resumes
    assert (stopped / "front.csv").is_file()


def test_a_full_disk_keeps_the_last_checkpoint_and_exits_2(tmp_path, monkeypatch, capsys):
    """The second checkpoint write fails with ENOSPC half-way: exit 2 with a message, the first
    checkpoint intact and loadable, no temporary file left."""
    import errno

    from assistive_arm_gym.commands.train import main
    from assistive_arm_gym.moea.islands import IslandSearch
    from assistive_arm_gym.rundir.files import write_atomic

    saves = []
    real_save = IslandSearch.save

    def save(self, path):
        saves.append(path)
        if len(saves) == 1:
            return real_save(self, path)

        def half(f):
            f.write(b"partial")
            raise OSError(errno.ENOSPC, "No space left on device", str(path))

        write_atomic(path, half, binary=True)

    monkeypatch.setattr(IslandSearch, "save", save)
    out = tmp_path / "full"
    rc = main(["--quick", "--out", str(out), "--no-progress", "--no-figures", "--workers", "1"])
    err = capsys.readouterr().err
    assert rc == 2 and "No space left on device" in err and "intact" in err
    assert len(saves) == 2 and IslandSearch.load(out / "checkpoint.pkl").generation == 2
    assert not list(out.glob("*.tmp"))


def test_a_crash_while_finishing_never_leaves_a_front_naming_missing_files(tmp_path, monkeypatch):
    """front.csv is written after the controllers folder is in place: a crash in between leaves no
    front.csv (the run is not finished), never one that names files that are gone."""
    from assistive_arm_gym.commands.train import main
    from assistive_arm_gym.moea import run as run_module
    from assistive_arm_gym.moea.train_config import parse_train_config

    out = tmp_path / "crash"
    assert main(["--quick", "--out", str(out), "--no-progress", "--no-figures", "--workers", "1"]) == 0
    real = run_module.write_csv

    def crash(path, *args, **kwargs):
        if Path(path).name == "front.csv":
            raise KeyboardInterrupt  # as a kill at that instant: nothing after it runs
        return real(path, *args, **kwargs)

    monkeypatch.setattr(run_module, "write_csv", crash)
    with pytest.raises(KeyboardInterrupt):
        run_module.train(
            parse_train_config(
                ["--quick", "--out", str(out), "--seed", "9", "--overwrite", "--no-progress", "--no-figures", "--workers", "1"]
            )
        )
    front = out / "front.csv"
    if front.exists():
        ids = [r["id"] for r in read_csv(front)]
        assert all((out / "controllers" / f"{i}.safetensors").is_file() for i in ids)
    assert not (out / "controllers.new").exists()
    assert json.loads((out / "config.json").read_text())["status"] != "finished"


def test_quick_keeps_an_explicit_generation_count():
    from assistive_arm_gym.moea.train_config import parse_train_config

    assert parse_train_config(["--quick", "--generations", "3"]).search.generations == 3


def test_overwrite_unmarks_the_old_run_before_it_deletes_its_front(tmp_path, quick_run, monkeypatch):
    """--overwrite dying right where it deletes the old front (as a kill -9 would) leaves no run said
    to be finished without its front (the kill test below found this under load)."""
    import shutil

    from assistive_arm_gym.moea.run import train
    from assistive_arm_gym.moea.train_config import parse_train_config

    out = tmp_path / "old"
    shutil.copytree(quick_run, out)
    real_unlink = Path.unlink

    def dies_at_the_front(self, *a, **kw):
        if self.name == "front.csv":
            raise SystemExit("killed")
        return real_unlink(self, *a, **kw)

    monkeypatch.setattr(Path, "unlink", dies_at_the_front)
    with pytest.raises(SystemExit, match="killed"):
        train(parse_train_config(["--quick", "--out", str(out), "--overwrite", "--no-progress"]))
    assert (out / "front.csv").exists()
    assert json.loads((out / "config.json").read_text())["status"] == "overwritten"


@pytest.mark.parametrize("delay", [1.5, 3.0, 4.5, 6.0])
def test_kill_9_at_any_moment_leaves_a_consistent_run_directory(tmp_path, quick_run, delay):
    """A real SIGKILL while a run overwrites a finished one: whatever is left, a front.csv never names a
    controller file that is missing, and a run said to be finished has its front."""
    import os
    import shutil
    import signal
    import time

    out = tmp_path / "killed"
    shutil.copytree(quick_run, out)
    args = [sys.executable, str(SCRIPT), "--quick", "--out", str(out), "--seed", "11", "--overwrite", "--no-progress",
            "--heldout-tasks", "100"]  # fmt: skip
    proc = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(delay)
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    front = out / "front.csv"
    if front.exists():
        ids = [r["id"] for r in read_csv(front)]
        missing = [i for i in ids if not (out / "controllers" / f"{i}.safetensors").is_file()]
        assert not missing, missing
    status = json.loads((out / "config.json").read_text())["status"]
    assert status != "finished" or front.exists()
    # a kill inside write_atomic can leave its temporary file (no finally runs on SIGKILL), at most one,
    # in the run directory itself; the next run to take the directory removes it
    from assistive_arm_gym.rundir.lock import lock_run_dir

    left = [p.relative_to(out) for p in out.rglob("*.tmp") if "controllers.new" not in p.parts]
    assert len(left) <= 1 and all(len(p.parts) == 1 and p.name.startswith(".") for p in left), left
    with lock_run_dir(out):
        assert not list(out.glob("*.tmp"))
