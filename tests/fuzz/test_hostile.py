"""Hostile inputs (ones that could give a traceback, fill the memory or destroy a file): each is
refused with exit 2 and one short message, under a 1 GiB address-space limit, with nothing sent;
and fuzz tests of the controller metadata and the env configuration."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from assistive_arm_gym import ArmSpec, ObjectiveConfig, Workspace
from assistive_arm_gym.policies.controller import load_controller, save_controller
from assistive_arm_gym.policies.network import FFNNArch, write_controller
from assistive_arm_gym.util.strict import MAX_LINE
from tests.hardware.helpers import known_motion, write_calibration, write_csv
from tests.policies.test_controller import DEEP, RawJSON, _net, _rewrite_metadata

FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
LIMIT_BYTES = 1 << 30

# Runs every case in one interpreter under RLIMIT_AS = 1 GiB (an allocation that scales with an input
# value fails there with MemoryError, a traceback); the SSC-32 emulator on a pty counts what is sent.
DRIVER = r"""
import contextlib, io, json, resource, sys, time, traceback
limit = int(sys.argv[2])
resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
from assistive_arm_gym.commands.deploy import main
from assistive_arm_gym.hardware.emulator import make_emulator

emu = make_emulator("ssc32").start()
results = {}
for name, argv in json.loads(sys.argv[1]).items():
    err, t0 = io.StringIO(), time.perf_counter()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            rc = main([*argv, "--port", emu.port])
    except SystemExit as exc:
        rc = exc.code
    except BaseException:
        rc = "raised"
        err.write(traceback.format_exc())
    results[name] = {"rc": rc, "stderr": err.getvalue(), "seconds": time.perf_counter() - t0, "sent": len(emu.raw)}
emu.close()
print(json.dumps(results))
"""


def _deploy_cases(d: Path) -> dict[str, tuple[list[str], str]]:
    """{case: (deploy arguments, what the message says)}: the items of the hostile-input issue."""
    spec = ArmSpec()
    home = np.asarray(spec.home)
    cal = write_calibration(d / "cal.toml", "ssc32", min_max=(500, 2500))
    good = write_csv(d / "good.csv", *known_motion())
    write_csv(d / "long.csv", [0.0, 1e7], [home, home])
    write_csv(d / "big.csv", [0.0, 1.0], [[1e308, 0.0, 0.0], home])
    write_csv(d / "mid.csv", [0.0, 0.5, 1.0], [home, [0.0, 1e300, 0.0], home])
    (d / "underscore.csv").write_text(f"t,q1,q2,q3\n0,0_1,{home[1]},{home[2]}\n1,0,{home[1]},{home[2]}\n")
    text = cal.read_text()
    (d / "x.trajectory.csv").write_text(text)  # a calibration by a name that deploy's --log x.log would write
    (d / "cal_long_value.toml").write_text(text.replace('board = "ssc32"', 'board = "' + "s" * 100_000 + '"'))
    (d / "cal_long_key.toml").write_text(text + "\n" + "k" * 100_000 + " = 1\n")
    (d / "cal_nested.toml").write_text(text + "\nnested = " + "[" * 5000 + "]" * 5000 + "\n")
    arch = FFNNArch()
    valid = save_controller(d / "valid.safetensors", _net(arch)[0])
    _rewrite_metadata(valid, d / "huge.safetensors", lambda m: dict(m, arch={**m["arch"], "hidden": 10**9}))
    _rewrite_metadata(valid, d / "deep.safetensors", lambda m: RawJSON(DEEP))
    write_controller(d / "nan.safetensors", np.full(arch.n_params, np.nan), arch, spec)
    c, traj = ["--calibration", str(cal)], ["--trajectory", str(good)]
    goal = ["--goal", "0.15", "0.38", "-0.36"]
    return {
        "last sample at t = 1e7 s": (c + ["--trajectory", str(d / "long.csv")], "the player plans at most 3600 s"),
        "first sample q1 = 1e308": (c + ["--trajectory", str(d / "big.csv")], "outside the joint limits"),
        "a sample q2 = 1e300": (c + ["--trajectory", str(d / "mid.csv")], "outside the joint limits"),
        "0_1 read as a number": (c + ["--trajectory", str(d / "underscore.csv")], "0_1"),
        "--speed-scale 1e-7": (c + traj + ["--speed-scale", "1e-7"], "the player plans at most 3600 s"),
        "--settle 1e12": (c + traj + ["--settle", "1e12"], "the player plans at most 3600 s"),
        "--approach-speed 1e-9 --home-after": (
            c + traj + ["--approach-speed", "1e-9", "--home-after"],
            "the player plans at most 3600 s",
        ),
        "--reference-steps 1e8": (c + ["--reference", "joint", *goal, "--reference-steps", "100000000"], "--reference-steps"),
        "--timeout 1e12": (c + traj + ["--timeout", "1e12"], "--timeout"),
        "--log is the calibration": (c + traj + ["--log", str(cal)], "being read"),
        "--log is the trajectory": (c + traj + ["--log", str(good)], "being read"),
        "--log's trajectory copy is the calibration": (
            ["--calibration", str(d / "x.trajectory.csv"), "--reference", "joint", *goal, "--log", str(d / "x.log")],
            "being read",
        ),
        "calibration with a 100 KB value": (["--calibration", str(d / "cal_long_value.toml")] + traj, "board"),
        "calibration with a 100 KB key": (["--calibration", str(d / "cal_long_key.toml")] + traj, "characters)"),
        "calibration nesting 5000 arrays": (["--calibration", str(d / "cal_nested.toml")] + traj, "nested too deep"),
        "controller asking for 1e9 hidden units": (c + ["--controller", str(d / "huge.safetensors"), *goal], "1..4,096"),
        "controller metadata nesting 100k arrays": (c + ["--controller", str(d / "deep.safetensors"), *goal], "nested too deep"),
        "controller with NaN weights": (c + ["--controller", str(d / "nan.safetensors"), *goal], "NaN or infinite"),
    }


def test_hostile_deploy_inputs_are_refused_in_bounded_memory_with_nothing_sent(tmp_path):
    cases = _deploy_cases(tmp_path)
    before = {p: p.read_bytes() for p in tmp_path.iterdir() if p.is_file()}
    argv = {name: args for name, (args, _) in cases.items()}
    proc = subprocess.run(
        [sys.executable, "-c", DRIVER, json.dumps(argv), str(LIMIT_BYTES)], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    results = json.loads(proc.stdout)
    for name, (_, says) in cases.items():
        r = results[name]
        assert r["rc"] == 2, f"{name}: exit {r['rc']}\n{r['stderr'][-3000:]}"
        assert "Traceback" not in r["stderr"], name
        assert says in r["stderr"], f"{name}: {r['stderr'][:500]}"
        lines = r["stderr"].splitlines()
        assert 1 <= len(lines) <= 45 and max(map(len, lines)) <= MAX_LINE + 40, f"{name}: {len(r['stderr'])} characters"
        assert r["sent"] == 0, f"{name}: bytes reached the board"
    # inputs are never outputs: no file of the cases was changed
    assert all(p.read_bytes() == data for p, data in before.items())
    print("\n".join(f"{name:45s} {r['seconds']:.3f} s" for name, r in results.items()))


def test_a_full_disk_while_the_controllers_are_written_is_exit_2_and_leaves_nothing(tmp_path, monkeypatch):
    import safetensors.numpy
    from safetensors import SafetensorError

    from assistive_arm_gym.commands.train import main as train_main

    def full(*args, **kwargs):  # what safetensors raises when the disk fills (seen on a full tmpfs)
        raise SafetensorError("Error while serializing: I/O error: No space left on device (os error 28)")

    monkeypatch.setattr(safetensors.numpy, "save_file", full)  # write_controller imports it when it runs
    out = tmp_path / "run"
    rc = train_main(["--quick", "--out", str(out), "--no-progress", "--no-figures"])
    assert rc == 2
    assert not (out / "controllers.new").exists() and not (out / "controllers").exists()
    assert not (out / "front.csv").exists()


def test_a_name_the_file_system_refuses_is_an_os_error(tmp_path):
    arch = FFNNArch()
    with pytest.raises(OSError) as exc:
        write_controller(tmp_path / ("x" * 300 + ".safetensors"), np.zeros(arch.n_params), arch, ArmSpec())
    assert exc.value.errno == 36  # ENAMETOOLONG, as the OS gave it to safetensors


def test_overwrite_removes_the_old_runs_outputs_before_it_starts(tmp_path, quick_moea_run):
    import shutil

    from assistive_arm_gym.commands.train import main as train_main

    out = tmp_path / "old"
    shutil.copytree(quick_moea_run, out)
    assert (out / "controllers").is_dir() and (out / "heldout.csv").is_file() and (out / "reference.csv").is_file()
    (out / "notes.txt").write_text("mine")
    rc = train_main(["--quick", "--out", str(out), "--overwrite", "--stop-after", "1", "--no-progress", "--no-figures"])
    assert rc == 130 and (out / "checkpoint.pkl").is_file()  # stopped after one generation, resumable
    for name in ("controllers", "heldout.csv", "reference.csv", "front.csv", "selected.json", "summary.md"):
        assert not (out / name).exists(), name
    assert json.loads((out / "config.json").read_text())["status"] != "finished"
    assert (out / "notes.txt").read_text() == "mine"  # what the run did not write stays


def test_an_ssc32_session_after_maestro_bytes_answers_its_first_handshake(tmp_path):
    import serial

    from assistive_arm_gym.hardware.emulator import make_emulator
    from assistive_arm_gym.hardware.pwm import SSC32

    emu = make_emulator("ssc32").start()
    try:
        with serial.serial_for_url(emu.port, baudrate=115200, timeout=1.0) as port:
            port.write(bytes([0x84, 0x00, 0x70, 0x2E, 0xA1]))  # a Maestro session's Set Target and Get Errors
            port.flush()
        board = SSC32(serial.serial_for_url(emu.port, baudrate=115200, timeout=1.0))
        try:
            assert "SSC32" in board.open().replace("-", "")  # the version string, at the first try
        finally:
            board.close()
    finally:
        emu.close()


# ---- controller metadata, generated ------------------------------------------------------------
json_values = st.recursive(
    st.one_of(
        st.none(),
        st.booleans(),
        st.integers(-(10**20), 10**20),
        st.floats(allow_nan=False, allow_infinity=False),
        st.text(max_size=6),
    ),
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=4), inner, max_size=3)),
    max_leaves=8,
)
FIELDS = ["format_version", "arch", "spec", "meta"]
ARCH_FIELDS = ["obs_mode", "hidden", "action_mode"]


@pytest.fixture(scope="module")
def valid_controller(tmp_path_factory) -> Path:
    return save_controller(tmp_path_factory.mktemp("ctrl") / "valid.safetensors", _net(FFNNArch())[0])


@FUZZ
@given(
    field=st.sampled_from(FIELDS + [f"arch.{k}" for k in ARCH_FIELDS] + ["spec.dt", "spec.max_joint_speed", "spec.qlim"]),
    value=json_values,
    drop=st.booleans(),
)
def test_controller_metadata_loads_or_is_refused_with_a_value_error(tmp_path_factory, valid_controller, field, value, drop):
    def edit(m: dict) -> dict:
        m = json.loads(json.dumps(m))
        where, key = (m, field) if "." not in field else (m[field.split(".")[0]], field.split(".")[1])
        if drop:
            where.pop(key, None)
        else:
            where[key] = value
        return m

    path = _rewrite_metadata(valid_controller, tmp_path_factory.mktemp("m") / "c.safetensors", edit)
    try:
        ctrl = load_controller(path)
    except ValueError as exc:
        event("refused")
        assert str(exc) and max(map(len, str(exc).splitlines())) <= MAX_LINE + 60
    else:
        event("loaded")
        obs = np.zeros((1, ctrl.arch.n_inputs))
        assert np.all(np.isfinite(ctrl.act(obs)))


# ---- env configuration, generated -------------------------------------------------------------
hostile = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1.0, 0.0, True, "0.1", None])
WS_FIELDS = ("x_range", "y_range", "z_range", "distance_range", "margin")
OBJ_FIELDS = ("goal_tolerance", "w_end", "w_vc", "w_jerk", "w_peak")


@st.composite
def env_config(draw) -> tuple[dict, dict]:
    """Workspace and ObjectiveConfig arguments: the defaults with one or two fields changed, to a
    hostile value or a plausible one (a range shifted, shrunk or turned round)."""
    ws = {f: getattr(Workspace(), f) for f in WS_FIELDS}
    obj: dict = {}
    for field in draw(st.lists(st.sampled_from(WS_FIELDS + OBJ_FIELDS), min_size=1, max_size=2, unique=True)):
        if field in OBJ_FIELDS or field == "margin":
            plausible = st.floats(0.0, 1.2)
        else:  # the default range moved by up to 10 cm at either end (possibly turned round)
            lo, hi = ws[field]
            plausible = st.tuples(st.floats(lo - 0.1, lo + 0.1), st.floats(hi - 0.1, hi + 0.1))
        value = draw(plausible if draw(st.booleans()) else st.one_of(hostile, st.tuples(hostile, st.floats(-1, 1))))
        (obj if field in OBJ_FIELDS else ws)[field] = value
    return ws, obj


@FUZZ
@given(config=env_config())
def test_env_configs_work_or_are_refused_with_a_value_error(config):
    import gymnasium as gym

    ws_args, obj_args = config
    try:
        env = gym.make("AssistiveArmReach-v0", workspace=Workspace(**ws_args), objective=ObjectiveConfig(**obj_args))
        env.reset(seed=0)
    except ValueError as exc:
        event("refused")
        assert str(exc) and len(str(exc)) < 1000
        return
    event("stepped")
    try:
        for _ in range(5):
            obs, reward, *_ = env.step(env.action_space.sample())
            assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
    finally:
        env.close()


@pytest.mark.parametrize("selected", ["[1, 2]", '{"balanced": "c0010"}', '{"balanced": {"id": "../c0010"}}', "{"])
def test_a_malformed_selected_json_is_explained_and_never_half_loaded(tmp_path, quick_moea_run, selected):
    pytest.importorskip("viser", reason="the [gui] extra is not installed")
    import shutil

    from assistive_arm_gym.gui import GuiConfig, serve
    from tests.gui.test_gui import _free_port

    run = tmp_path / "run"
    shutil.copytree(quick_moea_run, run)
    (run / "selected.json").write_text(selected)
    # at start, and by "Load run" in a GUI that is up: all or nothing, explained in the panel, the server up
    for at_start in (True, False):
        server, app, _ = serve(GuiConfig(run_dir=str(run) if at_start else None, port=_free_port()))
        try:
            if not at_start:
                app.load_run(str(run))
            assert app.run is None and app.selected == {} and app.heldout is None
            assert "cannot load" in app.status.content and "selected.json" in app.status.content
            assert "Traceback" not in app.status.content
            assert all(b.disabled for b in app.profile_buttons.values())
        finally:
            app.shutdown()
            server.stop()
