"""deploy/real_arm.py against board emulators on real pseudo-terminals, through pyserial.

No mock of the port anywhere: every run opens a /dev/pts/N that an emulator answers on, and
the bytes it received are decoded with decoders written from the protocols
(tests/hardware/helpers.py), not with the package's own code."""

from __future__ import annotations

import ast
import os
import re
import signal
import subprocess
import sys
import threading

import numpy as np
import pytest

import assistive_arm_gym
from tests.hardware.helpers import (
    CHANNELS,
    EMULATOR_CLI,
    FAST,
    JOINTS,
    REAL_ARM,
    RESOLUTION,
    SPEC,
    SUBPROCESS_TIMEOUT,
    decode_maestro,
    decoded_poses,
    decoded_pulses,
    expected_played,
    known_motion,
    maestro_moves,
    make_emulator,
    pulse_to_angle,
    run_cli,
    write_calibration,
    write_csv,
)


# --- playing: bytes decode back to the planned angles ---------------------------------------------------
@pytest.mark.parametrize("board", ["ssc32", "maestro"])
def test_bytes_sent_decode_back_to_the_planned_angles(tmp_path, board):
    cal = write_calibration(tmp_path / "cal.toml", board)
    t, q = known_motion()
    csv = write_csv(tmp_path / "motion.csv", t, q)
    with make_emulator(board) as emu:
        rc = run_cli(["--calibration", cal, "--trajectory", csv, "--port", emu.port, *FAST])
        raw, _events = emu.snapshot()
        final = [emu.position(ch) for ch in CHANNELS]
    assert rc == 0
    poses = decoded_poses(board, raw)
    joints = list(JOINTS.values())
    tol = max(RESOLUTION[board] / 2 / j[1] for j in joints) + 1e-9

    # Start-up goes through the same (inverted) mapping as everything else: the first command is home.
    np.testing.assert_allclose(poses[0], SPEC.home, atol=tol)
    # The trajectory is the tail of what was sent, resampled at rate_hz; the approach ends on its first pose.
    want = expected_played(t, q)
    assert len(poses) > len(want)
    np.testing.assert_allclose(poses[-len(want) :], want, atol=tol)
    # Nothing in between moves faster than the joint speed limit, or leaves the pulse range.
    steps = np.abs(np.diff(poses[1:], axis=0))
    assert steps.max() <= SPEC.max_joint_speed / 50.0 + 2 * tol
    pulses = decoded_pulses(board, raw)
    assert pulses.min() >= 600 and pulses.max() <= 2400
    assert np.all(pulses % RESOLUTION[board] == 0)
    # Where the emulated board ended up is the last planned pose.
    np.testing.assert_allclose([pulse_to_angle(final[i], joints[i]) for i in range(3)], want[-1], atol=tol)

    if board == "maestro":
        # Each speed limit lets the servo arrive within its 20 ms period (unit: 0.25 µs per 10 ms).
        speed, last = {}, {}
        for cmd, d in decode_maestro(raw):
            if cmd == 0x87:
                speed[d[0]] = d[1] | d[2] << 7
            elif cmd == 0x84:
                value = d[1] | d[2] << 7
                if d[0] in last and value != last[d[0]]:
                    assert speed[d[0]] >= abs(value - last[d[0]]) / 2.0
                last[d[0]] = value

    logs = list(tmp_path.glob("motion.real_arm-*.log"))
    assert len(logs) == 1, "the command log sits beside the trajectory"
    sent = [line for line in logs[0].read_text().splitlines() if " > " in line]
    assert len(sent) >= len(poses)
    assert re.match(r"^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{6}\+00:00 \+\d+\.\d{6} > ", sent[0])


def test_dry_run_prints_the_bytes_and_sends_nothing(tmp_path, capsys):
    cal = write_calibration(tmp_path / "cal.toml", "ssc32")
    t, q = known_motion()
    csv = write_csv(tmp_path / "motion.csv", t, q)
    with make_emulator("ssc32") as emu:
        rc = run_cli(["--calibration", cal, "--trajectory", csv, "--port", emu.port, "--dry-run", *FAST])
        raw, _ = emu.snapshot()
    out = capsys.readouterr().out
    assert rc == 0 and raw == b""
    printed = re.findall(r"  (b'#.*')$", out, flags=re.M)
    assert printed, out
    poses = decoded_poses("ssc32", b"".join(ast.literal_eval(p) for p in printed))
    np.testing.assert_allclose(poses[-len(expected_played(t, q)) :], expected_played(t, q), atol=0.5 / 600 + 1e-9)
    assert not list(tmp_path.glob("*.log"))


def test_controller_is_rolled_out_then_played(tmp_path, capsys, moea_run):
    from assistive_arm_gym.evaluation.evaluator import rollout
    from assistive_arm_gym.sim.tasks import Task, paper_task

    pytest.importorskip("torch")
    path = moea_run / "controllers" / "c0000.safetensors"  # a front member: it reaches P1, a training task
    wide = {"shoulder": (1500, 300.0, False), "upper_arm": (1500, 300.0, True), "lower_arm": (1500, 300.0, False)}
    cal = write_calibration(tmp_path / "cal.toml", "maestro", joints=wide, min_max=(500, 2500))
    goal = paper_task("P1", SPEC).goal
    rc = run_cli(["--calibration", cal, "--controller", path, "--goal", *goal, "--dry-run", *FAST])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "reached the goal" in out
    # the default start is Table 3's start pose (the player approaches it slowly from home)
    ev, q, _ = rollout(assistive_arm_gym.load_controller(path), Task(paper_task("P1", SPEC).start_q, goal), SPEC)
    assert ev.success[0, 0]
    data = b"".join(bytes.fromhex(h) for h in re.findall(r"^ +[\d.]+ s \w+ +([0-9a-f ]+?)  b'", out, flags=re.M))
    commands = decode_maestro(data)
    last = maestro_moves(commands)[-1]
    want = [zero + (-1 if inv else 1) * upr * qi for (zero, upr, inv), qi in zip(wide.values(), q[-1])]
    np.testing.assert_allclose([last[ch] for ch in CHANNELS], want, atol=0.125 + 1e-9)

    assert run_cli(["--calibration", cal, "--controller", path, "--goal", 2.0, 0, 0, "--dry-run"]) == 2
    assert "not reachable" in capsys.readouterr().err


def test_controller_that_misses_its_goal_or_claims_another_arm_is_refused(tmp_path, capsys):
    torch = pytest.importorskip("torch")
    from assistive_arm_gym.sim.arm import ArmSpec

    cal = write_calibration(tmp_path / "cal.toml", "ssc32")
    goal = (0.15, 0.38, -0.36)
    torch.manual_seed(3)
    lost = assistive_arm_gym.save_controller(tmp_path / "lost.safetensors", assistive_arm_gym.FFNN())  # random weights
    with make_emulator("ssc32") as emu:
        rc = run_cli(["--calibration", cal, "--controller", lost, "--goal", *goal, "--port", emu.port, *FAST])
        raw, _ = emu.snapshot()
    err = capsys.readouterr().err
    assert rc == 2 and "does not reach the goal" in err and "nothing is sent" in err and raw == b""
    # A file claiming a 100 rad/s arm would pass its own checks: deploy uses this arm's ArmSpec and refuses it.
    fast = assistive_arm_gym.FFNN(spec=ArmSpec(max_joint_speed=100.0))
    claimed = assistive_arm_gym.save_controller(tmp_path / "fast.safetensors", fast)
    assert run_cli(["--calibration", cal, "--controller", claimed, "--goal", *goal, "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert "trained for another arm" in err and "max_joint_speed" in err


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("dt", float("nan"), "ArmSpec.dt is the control period, 0.001..1 s"),
        ("dt", -0.05, "ArmSpec.dt is the control period, 0.001..1 s"),
        ("dt", 1e-12, "ArmSpec.dt is the control period, 0.001..1 s"),  # a rollout of it would need terabytes
        ("max_joint_speed", float("inf"), "ArmSpec.max_joint_speed must be a positive finite number"),
        ("max_joint_speed", 1e308, "ArmSpec.max_joint_speed is at most 100 rad/s"),
    ],
)
def test_arm_spec_rejects_values_outside_their_physical_range(field, value, message):
    from assistive_arm_gym.sim.arm import ArmSpec

    with pytest.raises(ValueError, match=message):
        ArmSpec(**{field: value})


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda s: s.replace("a = 0.12", "a = 1e308", 1), "a link here is at most 10 m"),
        (lambda s: s.replace("qlim = [-1.5707963267948966, 1.5707963267948966]", "qlim = [-1e300, 1e300]", 1), "within ±2π"),
        (lambda s: s.replace("dt = 0.05", "dt = 1e-12"), "dt is the control period"),
    ],
)
def test_an_arm_file_outside_the_physical_ranges_is_one_line(tmp_path, edit, message):
    from assistive_arm_gym.sim.arm import ArmSpec
    from tests.helpers import ROOT

    path = tmp_path / "arm.toml"
    path.write_text(edit((ROOT / "examples" / "arms" / "desktop.toml").read_text()))
    with pytest.raises(ValueError, match=message) as info:
        ArmSpec.from_file(path)
    assert "\n" not in str(info.value)


# --- refusing: nothing is sent, exit 2 ----------------------------------------------------------------------
def test_trajectory_outside_the_joint_limits_sends_nothing_and_exits_2(tmp_path):
    cal = write_calibration(tmp_path / "cal.toml", "ssc32")
    t, q = known_motion()
    q = q.copy()
    q[3, 1] = SPEC.qlim[1, 0] - 0.05  # q2 below its lower limit
    csv = write_csv(tmp_path / "bad.csv", t, q)
    with make_emulator("ssc32") as emu:
        proc = subprocess.run(
            [sys.executable, REAL_ARM, "--calibration", cal, "--trajectory", csv, "--port", emu.port, *FAST],
            capture_output=True,
            text=True,
            timeout=SUBPROCESS_TIMEOUT,
        )
        raw, _ = emu.snapshot()
    assert proc.returncode == 2, proc.stderr
    assert raw == b""
    assert "nothing was sent" in proc.stderr and "outside the joint limits" in proc.stderr and "input sample 3" in proc.stderr
    assert not list(tmp_path.glob("*.log"))


@pytest.mark.parametrize("what", ["too-fast", "pulse-range", "slow-baud"])
def test_other_unsafe_plans_send_nothing_and_exit_2(tmp_path, capsys, what):
    t, q = known_motion()
    kwargs, extra = {}, []
    if what == "too-fast":
        extra = ["--speed-scale", "4"]  # same path in a quarter of the time: above the joint speed limit
        q = np.stack([np.linspace(0.1, 0.6, len(t)), q[:, 1], q[:, 2]], axis=-1)
        message = "above the joint speed limit"
    elif what == "pulse-range":
        kwargs = {"min_max": (900, 2100)}  # home fits; the shoulder beyond 1 rad (2100 µs) does not
        t = np.linspace(0.0, 2.0, 11)
        q = np.stack([np.linspace(0.1, 1.1, len(t)), np.full_like(t, -1.45), np.full_like(t, 0.15)], axis=-1)
        message = "needs 2160 µs on channel 4, outside the calibration's 900..2100 µs"
    else:
        kwargs = {"baud": 9600}
        message = "at 9600 baud"
    cal = write_calibration(tmp_path / "cal.toml", "ssc32", **kwargs)
    csv = write_csv(tmp_path / "m.csv", t, q)
    with make_emulator("ssc32") as emu:
        rc = run_cli(["--calibration", cal, "--trajectory", csv, "--port", emu.port, *FAST, *extra])
        raw, _ = emu.snapshot()
    err = capsys.readouterr().err
    assert rc == 2 and raw == b""
    assert message in err and "nothing was sent" in err


# --- board failures: stop, exit 3 --------------------------------------------------------------------------
def _assert_ssc32_stopped_last(raw: bytes):
    stop = b"\x1b" + b"".join(f"STOP{ch}\r".encode() for ch in sorted(CHANNELS))
    assert raw.endswith(stop), raw[-60:]


def _assert_maestro_held_last_targets(raw: bytes):
    """A board that cannot say where its outputs are gets the last targets sent, as the last bytes."""
    commands = decode_maestro(raw)
    assert [c for c, _ in commands[-3:]] == [0x84] * 3
    moves = maestro_moves(commands)
    assert moves[-1] == moves[-2]


@pytest.mark.parametrize(
    "board, mode, message",
    [
        ("ssc32", "garbage", "ssc32: answer to Q must be '.' or '+', got a5"),
        ("maestro", "silent", "maestro: no answer to Get Errors (0xA1) within 5 s"),
        ("maestro", "garbage", "maestro: answer to Get Errors has undefined bits set: a5 5a"),
    ],
)
def test_board_failure_mid_move_stops_and_exits_3(tmp_path, capsys, board, mode, message):
    cal = write_calibration(tmp_path / "cal.toml", board)
    t, q = known_motion()
    csv = write_csv(tmp_path / "m.csv", t, q)
    kw = {"drop_replies_after": 6} if mode == "silent" else {"garbage_after": 6}
    with make_emulator(board, **kw) as emu:
        rc = run_cli(["--calibration", cal, "--trajectory", csv, "--port", emu.port, *FAST])
        raw, events = emu.snapshot()
    err = capsys.readouterr().err
    assert rc == 3, err
    assert message in err and "servos stopped" in err
    n_moves = len(decoded_poses(board, raw))
    assert 5 <= n_moves <= 8, "it stopped right after the first bad answer"
    if board == "ssc32":
        _assert_ssc32_stopped_last(raw)
    else:
        _assert_maestro_held_last_targets(raw)
        assert not any(e.kind == "invalid" for e in events)


@pytest.mark.parametrize("board", ["ssc32", "maestro"])
def test_a_board_that_vanishes_raises_board_errors_only(board):
    """An unplugged board (the pty's other end closed): every call raises BoardError, stop and
    close never raise. pyserial's flush / reset_input_buffer raise termios.error there, which is
    not an OSError; it used to escape and the GUI reported "refused, nothing sent"."""
    import serial

    from assistive_arm_gym.hardware.board import BoardError
    from assistive_arm_gym.hardware.pwm import board_class

    emu = make_emulator(board)
    port = serial.serial_for_url(emu.port, baudrate=115200, timeout=0.1, write_timeout=0.1)
    b = board_class(board)(port)
    b.open()
    b.move({CHANNELS[0]: 1500.0}, 0.02)
    emu.close()
    for call in (b.open, b.check, b.is_moving, lambda: b.move({CHANNELS[0]: 1510.0}, 0.02)):
        with pytest.raises(BoardError):
            call()
    b.stop()
    b.close()


@pytest.mark.parametrize("board", ["ssc32", "maestro"])
def test_a_board_unplugged_mid_motion_stops_and_exits_3(tmp_path, capsys, board):
    """The emulator goes away after a few moves of a 1.8 s motion: exit 3, a board failure, logged."""
    cal = write_calibration(tmp_path / "cal.toml", board)
    t, q = known_motion()
    csv = write_csv(tmp_path / "m.csv", 6.0 * t, q)  # the same path, six times slower: 1.8 s
    emu = make_emulator(board)

    def unplug():
        moved = emu.wait_for(lambda events: sum(e.kind in ("move", "target") for e in events) >= 15, timeout=20)
        emu.close()
        assert moved

    thread = threading.Thread(target=unplug)
    thread.start()
    try:
        rc = run_cli(["--calibration", cal, "--trajectory", csv, "--port", emu.port, *FAST])
    finally:
        thread.join()
    err = capsys.readouterr().err
    assert rc == 3, err
    assert "assistive-arm deploy: board failure:" in err and "port failed" in err and "servos stopped" in err
    assert "stopping: " in next(tmp_path.glob("m.real_arm-*.log")).read_text()


@pytest.fixture(scope="module", autouse=True)
def silent_emulator_cli(request):
    """The emulator CLI as a process, started with the module so that its start-up (importing the
    package takes seconds) overlaps the in-process tests; only if the test that uses it runs."""
    wanted = any(item.name == "test_silent_board_via_emulator_cli_stops_and_exits_3" for item in request.session.items)
    proc = None
    if wanted:
        proc = subprocess.Popen(
            [sys.executable, EMULATOR_CLI, "--board", "ssc32", "--drop-replies", "4"], stdout=subprocess.PIPE, text=True
        )
    yield proc
    if proc is not None and proc.poll() is None:
        proc.kill()
        proc.communicate()


def test_silent_board_via_emulator_cli_stops_and_exits_3(tmp_path, silent_emulator_cli):
    """Both scripts as processes: the emulator CLI goes silent after a few answers."""
    cal = write_calibration(tmp_path / "cal.toml", "ssc32")
    t, q = known_motion()
    csv = write_csv(tmp_path / "m.csv", t, q)
    emu = silent_emulator_cli
    try:
        port = emu.stdout.readline().strip()
        assert port.startswith("/dev/"), port
        proc = subprocess.run(
            [sys.executable, REAL_ARM, "--calibration", cal, "--trajectory", csv, "--port", port, *FAST],
            capture_output=True,
            text=True,
            timeout=SUBPROCESS_TIMEOUT,
        )
        assert proc.returncode == 3, proc.stderr
        assert "no answer to Q within 5 s" in proc.stderr  # the emulator handles what is still in the pty when it stops
    finally:
        emu.send_signal(signal.SIGINT)
        out, _ = emu.communicate(timeout=SUBPROCESS_TIMEOUT)
    assert emu.returncode == 0
    lines = out.splitlines()
    assert sum(" reply_dropped" in ln for ln in lines) == 1
    assert [ln.split(" ", 1)[1] for ln in lines[-3:]] == [
        f"stop channel={ch} us={us}" for ch, us in zip(sorted(CHANNELS), _last_pulses(lines))
    ]
    log = next(tmp_path.glob("m.real_arm-*.log")).read_text()
    assert "STOP1" in log and "stopping: ssc32: no answer to Q" in log


def _last_pulses(lines):
    moves = [eval(ln.split("pulses=", 1)[1].split(" time_ms")[0]) for ln in lines if " move " in ln]
    return [float(moves[-1][ch]) for ch in sorted(CHANNELS)]


# --- Ctrl-C / SIGTERM: stop, exit 130 ------------------------------------------------------------------------
def test_ctrl_c_mid_move_sends_the_stop_and_exits_130(tmp_path):
    cal = write_calibration(tmp_path / "cal.toml", "ssc32")
    t = np.linspace(0.0, 3.0, 31)
    q = np.stack([0.1 + 0.2 * t, np.full_like(t, -1.45), np.full_like(t, 0.15)], axis=-1)
    csv = write_csv(tmp_path / "long.csv", t, q)
    with make_emulator("ssc32") as emu:
        proc = subprocess.Popen(
            [sys.executable, REAL_ARM, "--calibration", cal, "--trajectory", csv, "--port", emu.port, *FAST],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            assert emu.wait_for(lambda evs: sum(e.kind == "move" for e in evs) >= 30, timeout=SUBPROCESS_TIMEOUT)
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=SUBPROCESS_TIMEOUT)
        finally:
            if proc.poll() is None:
                proc.kill()
        raw, events = emu.snapshot()
    assert proc.returncode == 130, err
    assert "SIGINT" in err and "servos stopped" in err
    _assert_ssc32_stopped_last(raw)
    kinds = [e.kind for e in events]
    assert "move" not in kinds[kinds.index("stop") :], "no move after the stop"
    assert kinds.count("move") < 150, "it stopped well before the end of the trajectory"


def test_sigterm_on_maestro_holds_where_the_output_is(tmp_path, capsys):
    cal = write_calibration(tmp_path / "cal.toml", "maestro")
    t = np.linspace(0.0, 3.0, 31)
    q = np.stack([0.1 + 0.2 * t, np.full_like(t, -1.45), np.full_like(t, 0.15)], axis=-1)
    csv = write_csv(tmp_path / "long.csv", t, q)
    with make_emulator("maestro") as emu:
        timer = threading.Timer(0.6, os.kill, (os.getpid(), signal.SIGTERM))
        timer.start()
        try:
            rc = run_cli(["--calibration", cal, "--trajectory", csv, "--port", emu.port, *FAST])
        finally:
            timer.cancel()
        raw, events = emu.snapshot()
        after = {ch: emu.position(ch) for ch in CHANNELS}
    assert rc == 130, capsys.readouterr().err
    # The stop asks where each output is, then targets exactly that: the outputs stand still there.
    assert [c for c, _ in decode_maestro(raw)[-6:]] == [0x90] * 3 + [0x84] * 3
    held = [e for e in events if e.kind == "target"][-3:]
    assert sorted(e.detail["channel"] for e in held) == sorted(CHANNELS)
    assert all(after[e.detail["channel"]] == e.detail["us"] for e in held)
    assert sum(e.kind == "target" for e in events) < 3 * 150, "it stopped well before the end"


@pytest.mark.parametrize("space", ["joint", "cartesian"])
def test_the_classical_reference_is_played_like_a_controller(tmp_path, space):
    """--reference plans IK + minimum jerk from the start pose to the goal and plays it through the board."""
    from assistive_arm_gym.evaluation.evaluator import rollout
    from assistive_arm_gym.evaluation.reference import MinimumJerkPlanner
    from assistive_arm_gym.sim.tasks import Task, paper_task

    cal = write_calibration(tmp_path / "cal.toml", "ssc32")
    p1 = paper_task("P1", SPEC)
    log = tmp_path / "ref.log"
    with make_emulator("ssc32") as emu:
        rc = run_cli(["--calibration", cal, "--reference", space, "--goal", *p1.goal, "--port", emu.port, "--log", log, *FAST])
        raw, _ = emu.snapshot()
    assert rc == 0 and raw
    ev, q, _ = rollout(MinimumJerkPlanner(space, 40, SPEC), Task(p1.start_q, p1.goal), SPEC)
    assert ev.success[0, 0]
    played = decoded_poses("ssc32", raw)
    # the last pose sent is the plan's last pose (within the board's 1 us quantisation)
    np.testing.assert_allclose(played[-1], expected_played(np.arange(len(q)) * SPEC.dt, q)[-1], atol=0.5 / 600 + 1e-9)
    assert run_cli(["--calibration", cal, "--reference", space, "--reference-steps", 0, "--goal", *p1.goal, "--dry-run"]) == 2


def test_a_fast_playback_that_would_skip_an_excursion_sends_nothing(tmp_path):
    """--speed-scale 100: the resampled commands alone would look harmless (two poses), but the input
    samples in between hold a 0.4 rad excursion: refused, exit 2, not a byte sent."""
    t = np.linspace(0.0, 4.0, 81)  # 20 Hz input, 4 s
    home = np.array(SPEC.home)
    q = np.tile(home, (len(t), 1))
    bump = (t > 0.5) & (t < 1.5)  # between the commands at input t = 0 and 2 s that --speed-scale 100 gives
    q[bump, 0] += 0.4 * np.sin(np.pi * (t[bump] - 0.5))  # q1 out 0.4 rad and back, at most 1.26 rad/s
    cal = write_calibration(tmp_path / "cal.toml", "ssc32")
    csv = write_csv(tmp_path / "bump.csv", t, q)
    assert run_cli(["--calibration", cal, "--trajectory", csv, "--dry-run", *FAST]) == 0  # fine at its own speed
    with make_emulator("ssc32") as emu:
        proc = subprocess.run(
            [
                sys.executable,
                REAL_ARM,
                "--calibration",
                cal,
                "--trajectory",
                csv,
                "--port",
                emu.port,
                "--speed-scale",
                "100",
                *FAST,
            ],
            capture_output=True,
            text=True,
            timeout=SUBPROCESS_TIMEOUT,
        )
        raw, _ = emu.snapshot()
    assert proc.returncode == 2 and raw == b"", proc.stderr
    assert "at --speed-scale 100" in proc.stderr and "would be skipped" in proc.stderr and "input samples" in proc.stderr


def test_a_command_log_that_cannot_be_written_refuses_the_play(tmp_path):
    t, q = known_motion()
    cal = write_calibration(tmp_path / "cal.toml", "ssc32")
    csv = write_csv(tmp_path / "m.csv", t, q)
    (tmp_path / "a_file").write_text("")
    with make_emulator("ssc32") as emu:
        proc = subprocess.run(
            [sys.executable, REAL_ARM, "--calibration", cal, "--trajectory", csv, "--port", emu.port, "--log",
             tmp_path / "a_file" / "x.log", *FAST],
            capture_output=True, text=True, timeout=SUBPROCESS_TIMEOUT,
        )  # fmt: skip
        raw, _ = emu.snapshot()
    assert proc.returncode == 2 and raw == b"" and "cannot write the command log" in proc.stderr
    assert "Traceback" not in proc.stderr
