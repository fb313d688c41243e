"""The run directory: atomic writers, readers with clear errors, run kinds and loaders."""

from __future__ import annotations

import json

import numpy as np
import pytest

from assistive_arm_gym.loading.run import load_run
from assistive_arm_gym.rundir.columns import MOEA_FRONT_COLUMNS
from assistive_arm_gym.rundir.contents import read_front, read_tasks, read_validation_tasks, run_kind, write_tasks
from assistive_arm_gym.rundir.files import RunError, read_csv, read_json, write_atomic, write_csv, write_json, write_text
from assistive_arm_gym.rundir.lock import lock_run_dir
from assistive_arm_gym.sim.tasks import make_run_tasks, make_validation_tasks


def test_writers_write_whole_files_and_leave_no_temporary(tmp_path):
    write_json(tmp_path / "a.json", {"x": np.arange(3), "y": np.float64(0.5)})
    assert read_json(tmp_path / "a.json") == {"x": [0, 1, 2], "y": 0.5}
    write_csv(tmp_path / "f.csv", ["id", "v"], [{"id": "c0", "v": 1, "extra": "dropped"}])
    assert (tmp_path / "f.csv").read_bytes() == b"id,v\r\nc0,1\r\n"  # csv's own line ends, as before
    assert read_csv(tmp_path / "f.csv") == [{"id": "c0", "v": "1"}]
    write_text(tmp_path / "s.md", "# hi\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "f.csv", "s.md"]


def test_a_failed_write_keeps_the_old_file(tmp_path):
    path = write_text(tmp_path / "s.md", "old\n")

    def crash(f):
        f.write("half of the new")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError, match="No space"):
        write_atomic(path, crash)
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["s.md"]  # the temporary file is gone too


def test_readers_say_what_is_wrong(tmp_path):
    with pytest.raises(RunError, match=r"no front\.csv"):
        read_front(tmp_path)
    (tmp_path / "front.csv").write_text("id,f_time\nc0,3\n")
    with pytest.raises(RunError, match="the columns id, f_time, f_distance, f_stability are needed"):
        read_front(tmp_path)
    (tmp_path / "front.csv").write_text(",".join(MOEA_FRONT_COLUMNS) + "\nc0,3,0.1,1.5,1,0.95,0.9,0.98,0.9,0,4\n")
    front = read_front(tmp_path)
    assert front.ids == ["c0"] and front.F.tolist() == [[3.0, 0.1, 1.5]] and len(front) == 1
    (tmp_path / "tasks.json").write_text("[1, 2]")
    with pytest.raises(RunError, match="'train' and 'heldout'"):
        read_tasks(tmp_path)
    (tmp_path / "tasks.json").write_text(json.dumps({"train": [{"start_q": [0, 1], "goal": [0, 0, 0]}], "heldout": []}))
    with pytest.raises(RunError, match="start_q must be 3 finite numbers"):
        read_tasks(tmp_path)
    (tmp_path / "config.json").write_bytes(b"\xff\xfe{")
    with pytest.raises(RunError, match=r"config\.json: not readable JSON"):
        run_kind(tmp_path)
    with pytest.raises(RunError, match="no such file"):
        read_json(tmp_path / "missing.json")


def test_tasks_round_trip(tmp_path):
    train, heldout = make_run_tasks(0, 3, 4)
    write_tasks(tmp_path, train, heldout)
    assert read_tasks(tmp_path) == (train, heldout)
    assert read_validation_tasks(tmp_path) is None  # a run from before validation tasks
    validation = make_validation_tasks(5)
    write_tasks(tmp_path, train, heldout, validation)
    assert read_tasks(tmp_path) == (train, heldout) and read_validation_tasks(tmp_path) == validation
    # the validation stream is its own: no task of it is a training or held-out task
    many_val, (many_train, many_held) = make_validation_tasks(200), make_run_tasks(0, 16, 200)
    goals = {t.goal for t in many_train + many_held}
    assert not goals & {t.goal for t in many_val}
    with pytest.raises(ValueError, match="at least one validation task"):
        make_validation_tasks(0)


def test_run_kinds(tmp_path, quick_moea_run):
    assert run_kind(quick_moea_run) == "moea"
    with pytest.raises(RunError, match="this is a MOEA run, expected an RL run"):
        load_run(quick_moea_run, "rl")
    run = load_run(quick_moea_run, "moea")
    assert len(run.policies) == len(run.front) > 0 and run.train_tasks and run.heldout_tasks
    assert np.isnan(run.weights).all()
    legacy = tmp_path / "old_ppo"
    (legacy / "models").mkdir(parents=True)
    (legacy / "config.json").write_text("{}")
    assert run_kind(legacy) == "rl"  # runs written before config.json named their kind
    (legacy / "config.json").write_text('{"kind": "ppo"}')
    assert run_kind(legacy) == "rl"  # the name RL runs had before
    (legacy / "config.json").write_text('{"kind": "dqn"}')
    with pytest.raises(RunError, match="unknown run kind 'dqn'"):
        run_kind(legacy)
    (legacy / "config.json").write_text('{"kind": ["moea"]}')  # a hostile file: a refusal, not a TypeError
    with pytest.raises(RunError, match=r"unknown run kind \['moea'\]"):
        run_kind(legacy)
    with pytest.raises(RunError, match="no such run directory"):
        run_kind(tmp_path / "nowhere")


def test_the_next_holder_removes_temporary_files_a_killed_writer_left_and_nothing_else(tmp_path):
    run_dir = tmp_path / "r"
    run_dir.mkdir()
    write_atomic(run_dir / "front.csv", lambda f: f.write("id\n"))
    (run_dir / ".checkpoint.pkl.tmp").write_text("cut short")  # what a kill -9 inside write_atomic leaves
    kept = [run_dir / "notes.tmp", run_dir / "other_run" / ".front.csv.tmp"]  # a user's file; another run's write
    kept[1].parent.mkdir()
    for k in kept:
        k.write_text("not ours")
    (run_dir / ".odd.tmp").mkdir()  # a directory of that name is left alone, no error
    with lock_run_dir(run_dir):
        assert not (run_dir / ".checkpoint.pkl.tmp").exists()
    assert all(k.read_text() == "not ours" for k in kept) and (run_dir / ".odd.tmp").is_dir()
    assert (run_dir / "front.csv").read_text() == "id\n"


def test_a_killed_holder_frees_the_directory_although_a_process_it_forked_lives_on(tmp_path):
    """A run's forked evaluation workers die a moment after a kill -9 of the run: the directory must
    be free at once (an ``flock`` is shared with forked children, and was not)."""
    import os
    import signal
    import subprocess
    import sys

    code = (
        "import os, sys, time\n"
        "from assistive_arm_gym.rundir.lock import lock_run_dir\n"
        "with lock_run_dir(sys.argv[1]):\n"
        "    child = os.fork()\n"
        "    if child == 0:\n"
        "        time.sleep(60)\n"
        "        os._exit(0)\n"
        "    print(child, flush=True)\n"
        "    time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code, str(tmp_path / "r")], stdout=subprocess.PIPE, text=True)
    child = int(proc.stdout.readline())
    try:
        with pytest.raises(RunError, match=f"in use by another run \\(pid {proc.pid}\\)"):
            with lock_run_dir(tmp_path / "r"):
                pass
        proc.kill()
        proc.wait(timeout=10)
        os.kill(child, 0)  # the forked child still lives
        with lock_run_dir(tmp_path / "r"):
            pass
    finally:
        proc.kill()
        try:
            os.kill(child, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_the_same_process_cannot_take_a_directory_twice_nor_release_it_by_trying(tmp_path):
    import os
    import subprocess
    import sys

    code = "import sys\nfrom assistive_arm_gym.rundir.lock import lock_run_dir\nwith lock_run_dir(sys.argv[1]): pass"
    probe = [sys.executable, "-c", code, str(tmp_path / "r")]
    with lock_run_dir(tmp_path / "r"):
        with pytest.raises(RunError, match=f"pid {os.getpid()}"):
            with lock_run_dir(tmp_path / "x" / ".." / "r"):
                pass
        assert subprocess.run(probe, capture_output=True).returncode != 0  # still held
    assert subprocess.run(probe, capture_output=True).returncode == 0


def test_a_run_records_what_its_front_depends_on_besides_its_settings(quick_moea_run):
    """The same seed gives the same front only on the same SIMD path and library versions: config.json
    says which."""
    import numpy

    machine = json.loads((quick_moea_run / "config.json").read_text())["machine"]
    assert machine["versions"]["numpy"] == numpy.__version__ and "pymoo" in machine["versions"]
    assert isinstance(machine["numpy_simd"], list) and machine["cpu"] and machine["cpus"] >= 1
