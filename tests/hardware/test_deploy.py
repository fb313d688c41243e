"""deploy/real_arm.py against board emulators on real pseudo-terminals, through pyserial.

No mock of the port anywhere: every run opens a /dev/pts/N that an emulator answers on, and
the bytes it received are decoded here with decoders written from the protocols, not with
the package's own code.
"""

from __future__ import annotations

import ast
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import serial
from hypothesis import given, settings
from hypothesis import strategies as st

import assistive_arm_gym
from assistive_arm_gym import ArmSpec
from assistive_arm_gym.hardware import (
    CalibrationError,
    Maestro,
    MaestroEmulator,
    SSC32Emulator,
    TrajectoryError,
    load_calibration,
    read_trajectory_csv,
)
from assistive_arm_gym.hardware.session import main as real_arm_main
from assistive_arm_gym.hardware.trajectory import Trajectory, write_trajectory_csv

ROOT = Path(__file__).resolve().parents[2]
REAL_ARM = ROOT / "deploy" / "real_arm.py"
EMULATOR_CLI = ROOT / "deploy" / "emulator.py"
EXAMPLE_CAL = ROOT / "deploy" / "calibration.example.toml"

SPEC = ArmSpec()
CHANNELS = (4, 1, 7)  # deliberately not 0, 1, 2
RESOLUTION = {"ssc32": 1.0, "maestro": 0.25}
FAST = ["--settle", "0.02", "--timeout", "0.1"]
SUBPROCESS_TIMEOUT = 60


# --- helpers: files ------------------------------------------------------------------------------
def joint_table(name, channel, zero_us, us_per_rad, invert, min_us=600, max_us=2400):
    return (
        f"[joints.{name}]\nchannel = {channel}\nzero_us = {zero_us}\nus_per_rad = {us_per_rad}\n"
        f"invert = {'true' if invert else 'false'}\nmin_us = {min_us}\nmax_us = {max_us}\n"
    )


# (zero_us, us_per_rad, invert) per joint: home (0, -90°, 0) and the test motions fit in 600..2400 µs.
JOINTS = {"shoulder": (1500, 600.0, False), "upper_arm": (1000, 636.62, True), "lower_arm": (1500, 636.62, True)}


def write_calibration(path: Path, board: str, joints=JOINTS, rate_hz=50, baud=115200, min_max=(600, 2400)) -> Path:
    text = f'board = "{board}"\nbaud = {baud}\nrate_hz = {rate_hz}\n'
    for (name, (zero, upr, inv)), ch in zip(joints.items(), CHANNELS):
        text += joint_table(name, ch, zero, upr, inv, *min_max)
    path.write_text(text)
    return path


def write_csv(path: Path, t, q) -> Path:
    lines = ["t,q1,q2,q3"] + [",".join(repr(float(v)) for v in (ti, *qi)) for ti, qi in zip(t, q)]
    path.write_text("\n".join(lines) + "\n")
    return path


def known_motion(duration=0.3, n=7):
    """A slow, smooth motion near home: at most ~0.7 rad/s, well inside the limits."""
    t = np.linspace(0.0, duration, n)
    q = np.stack([0.10 + 0.5 * t, -1.45 + 0.3 * np.sin(2 * t), 0.15 + 0.7 * t**2], axis=-1)
    return t, q


def expected_played(t, q, rate_hz=50.0, speed_scale=1.0):
    """The resampled trajectory, computed here independently of the package."""
    play = (t[-1] - t[0]) / speed_scale
    tau = np.arange(0.0, play + 1e-9, 1.0 / rate_hz)
    if play - tau[-1] > 1e-9:
        tau = np.append(tau, play)
    src = t[0] + np.minimum(tau * speed_scale, t[-1] - t[0])
    return np.stack([np.interp(src, t, q[:, i]) for i in range(3)], axis=-1)


def pulse_to_angle(pulse, joint):
    zero, upr, inv = joint
    return (np.asarray(pulse, dtype=float) - zero) / (upr * (-1.0 if inv else 1.0))


# --- helpers: decoders written from the protocols ------------------------------------------------------
_SSC_MOVE = re.compile(rb"((?:#\d+P\d+)+)T(\d+)")


def decode_ssc32(raw: bytes):
    """Moves as [{channel: µs}], their T values, and the other lines, in order."""
    moves, times, other = [], [], []
    for line in raw.split(b"\r"):
        line = line.lstrip(b"\x1b")
        m = _SSC_MOVE.fullmatch(line)
        if m:
            moves.append({int(c): int(p) for c, p in re.findall(rb"#(\d+)P(\d+)", m.group(1))})
            times.append(int(m.group(2)))
        elif line:
            other.append(line)
    return moves, times, other


_MAESTRO_LEN = {0x84: 3, 0x87: 3, 0x89: 3, 0x90: 1, 0x93: 0, 0xA1: 0, 0xA2: 0}


def decode_maestro(raw: bytes):
    """Commands as (command byte, data bytes), in order; fails on anything malformed."""
    out, i = [], 0
    while i < len(raw):
        cmd = raw[i]
        assert cmd in _MAESTRO_LEN, f"unknown Maestro command byte 0x{cmd:02x} at {i}"
        n = _MAESTRO_LEN[cmd]
        data = raw[i + 1 : i + 1 + n]
        assert len(data) == n and all(b < 0x80 for b in data), f"malformed command at {i}: {raw[i : i + 1 + n].hex()}"
        out.append((cmd, bytes(data)))
        i += 1 + n
    return out


def maestro_moves(commands):
    """Set Target commands grouped per move: three consecutive targets, one per joint channel."""
    targets = [(d[0], (d[1] | d[2] << 7) / 4.0) for c, d in commands if c == 0x84]
    assert len(targets) % 3 == 0
    moves = []
    for k in range(0, len(targets), 3):
        chunk = dict(targets[k : k + 3])
        assert sorted(chunk) == sorted(CHANNELS)
        moves.append(chunk)
    return moves


def decoded_pulses(board: str, raw: bytes) -> np.ndarray:
    """Pulse widths (n_moves, 3) in µs, joints in order, from the raw bytes."""
    if board == "ssc32":
        moves, times, _ = decode_ssc32(raw)
        assert set(times) == {20}, "every move takes one period at 50 Hz"
    else:
        moves = maestro_moves(decode_maestro(raw))
    return np.array([[m[ch] for ch in CHANNELS] for m in moves], dtype=float)


def decoded_poses(board: str, raw: bytes) -> np.ndarray:
    pulses = decoded_pulses(board, raw)
    return np.stack([pulse_to_angle(pulses[:, i], j) for i, j in enumerate(JOINTS.values())], axis=-1)


def make_emulator(board: str, **kw):
    return (SSC32Emulator if board == "ssc32" else MaestroEmulator)(**kw).start()


def run_cli(args) -> int:
    return real_arm_main([str(a) for a in args])


# --- calibration ----------------------------------------------------------------------------------
def test_example_calibration_is_valid_and_home_fits():
    cal = load_calibration(EXAMPLE_CAL)
    assert cal.board == "ssc32" and cal.baud == 115200 and cal.rate_hz == 50
    assert cal.channels == (0, 1, 2) and cal.gripper is not None
    pulses = cal.pulses(SPEC.home)
    assert all(j.min_us <= p <= j.max_us for j, p in zip(cal.joints, pulses))


@pytest.mark.parametrize(
    "edit, expected",
    [
        (
            lambda s: s.replace("\nzero_us = 1500", "\nzero_usec = 1500", 1),
            ["zero_usec", "did you mean 'zero_us'", "allowed keys: channel, zero_us"],
        ),
        (lambda s: s.replace('\nboard = "ssc32"', '\nboard = "ssc-32"'), ["ssc-32", "'ssc32', 'maestro'"]),
        (lambda s: s.replace("\nbaud = 115200", "\nbaud = 57600"), ["57600", "9600, 38400, 115200"]),
        (lambda s: s.replace("[joints.lower_arm]", "[joints.lowerarm]"), ["lowerarm", "did you mean 'lower_arm'"]),
        (lambda s: s.replace("\ninvert = false", '\ninvert = "no"', 1), ["invert must be true or false"]),
        (lambda s: s.replace("\nchannel = 1", "\nchannel = 0", 1), ["channel 0 is used by both shoulder and upper_arm"]),
        (lambda s: s.replace("\nmin_us = 600", "\nmin_us = 400", 1), ["min_us = 400", "500..2500"]),
        (lambda s: s.replace("\nus_per_rad = 636.62", "\nus_per_rad = -636.62", 1), ["us_per_rad must be positive", "invert"]),
        (lambda s: s + "\nspeed = 3\n", ["[gripper]: unknown key 'speed'"]),
        (lambda s: s.replace("\nrate_hz = 50", "\nrate_hz = 50 50"), ["not valid TOML"]),
    ],
    ids=[
        "key-typo",
        "board",
        "baud",
        "joint-typo",
        "invert-type",
        "channel-twice",
        "min-range",
        "negative-scale",
        "gripper-key",
        "toml",
    ],
)
def test_calibration_errors_name_the_key_and_allowed_values(tmp_path, edit, expected):
    path = tmp_path / "cal.toml"
    path.write_text(edit(EXAMPLE_CAL.read_text()))
    with pytest.raises(CalibrationError) as info:
        load_calibration(path)
    for text in expected:
        assert text in str(info.value)


@settings(max_examples=60, deadline=None)
@given(
    q=st.floats(-2.5, 2.5),
    zero=st.floats(1000, 2000),
    upr=st.floats(100, 1000),
)
def test_mapping_is_exact_and_inversion_mirrors_around_zero(q, zero, upr):
    from assistive_arm_gym.hardware import JointCalibration

    plain = JointCalibration(0, zero, upr, 500, 2500, invert=False)
    mirrored = JointCalibration(0, zero, upr, 500, 2500, invert=True)
    assert plain.pulse(q) == zero + upr * q
    assert mirrored.pulse(q) == zero - upr * q
    assert np.isclose(plain.pulse(q) + mirrored.pulse(q), 2 * zero)
    assert np.isclose(plain.angle(plain.pulse(q)), q, atol=1e-9)
    assert np.isclose(mirrored.angle(mirrored.pulse(q)), q, atol=1e-9)


# --- trajectory files -------------------------------------------------------------------------------
def test_trajectory_csv_round_trip_and_errors(tmp_path):
    t, q = known_motion()
    path = write_trajectory_csv(tmp_path / "a.csv", Trajectory(t, q))
    back = read_trajectory_csv(path)
    np.testing.assert_array_equal(back.t, t)
    np.testing.assert_array_equal(back.q, q)
    np.testing.assert_allclose(back.resample(50.0).q, expected_played(t, q), atol=1e-12)
    slow = back.resample(50.0, speed_scale=0.5)
    assert slow.t[-1] == pytest.approx(2 * t[-1])
    np.testing.assert_allclose(slow.q, expected_played(t, q, speed_scale=0.5), atol=1e-12)

    bad = tmp_path / "bad.csv"
    bad.write_text("time,q1,q2,q3\n0,0,0,0\n")
    with pytest.raises(TrajectoryError, match="line 1: expected the header t,q1,q2,q3"):
        read_trajectory_csv(bad)
    bad.write_text("t,q1,q2,q3\n0,0,0,0\n0.1,0,zero,0\n")
    with pytest.raises(TrajectoryError, match="line 3: 'zero' is not a number"):
        read_trajectory_csv(bad)
    bad.write_text("t,q1,q2,q3\n0,0,0,0\n0,0,0,0\n")
    with pytest.raises(TrajectoryError, match="strictly increasing"):
        read_trajectory_csv(bad)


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


def test_controller_is_rolled_out_then_played(tmp_path, capsys):
    from assistive_arm_gym.evaluator import rollout
    from assistive_arm_gym.tasks import Task

    torch = pytest.importorskip("torch")
    torch.manual_seed(3)
    path = assistive_arm_gym.save_controller(tmp_path / "c.safetensors", assistive_arm_gym.FFNN())
    wide = {"shoulder": (1500, 300.0, False), "upper_arm": (1500, 300.0, True), "lower_arm": (1500, 300.0, False)}
    cal = write_calibration(tmp_path / "cal.toml", "maestro", joints=wide, min_max=(500, 2500))
    goal = (0.15, 0.38, -0.36)
    rc = run_cli(["--calibration", cal, "--controller", path, "--goal", *goal, "--dry-run", *FAST])
    out = capsys.readouterr().out
    assert rc == 0, out
    _, q, _ = rollout(assistive_arm_gym.load_controller(path), Task(tuple(SPEC.home), goal), SPEC)
    data = b"".join(bytes.fromhex(h) for h in re.findall(r"^ +[\d.]+ s \w+ +([0-9a-f ]+?)  b'", out, flags=re.M))
    commands = decode_maestro(data)
    last = maestro_moves(commands)[-1]
    want = [zero + (-1 if inv else 1) * upr * qi for (zero, upr, inv), qi in zip(wide.values(), q[-1])]
    np.testing.assert_allclose([last[ch] for ch in CHANNELS], want, atol=0.125 + 1e-9)

    assert run_cli(["--calibration", cal, "--controller", path, "--goal", 2.0, 0, 0, "--dry-run"]) == 2
    assert "not reachable" in capsys.readouterr().err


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
        ("maestro", "silent", "maestro: no answer to Get Errors (0xA1) within 0.1 s"),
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
        assert "no answer to Q within 0.1 s" in proc.stderr
        time.sleep(0.1)  # let the emulator print the stop it received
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


def test_emulators_answer_like_the_boards():
    """Direct byte exchanges with both emulators through pyserial."""
    with SSC32Emulator() as emu, serial.serial_for_url(emu.port, baudrate=115200, timeout=0.5) as port:
        port.write(b"VER\r")
        assert port.read_until(b"\r") == b"SSC32-V2.50USB\r"
        port.write(b"QP 3\r")
        assert port.read(1) == b"\x00"  # never commanded
        port.write(b"#3P1500\r#3 P2000 T200\r")
        port.write(b"Q\r")
        assert port.read(1) == b"+"
        port.write(b"QP3\r")
        assert 150 <= port.read(1)[0] < 200
        port.write(b"#3P17\x1bSTOP 3\r")  # ESC drops the half command
        time.sleep(0.25)
        port.write(b"Q\rQP3\r")
        state, pos = port.read(2)
        assert state == ord(".") and 150 <= pos < 200, "stopped part way"
    with MaestroEmulator() as emu, serial.serial_for_url(emu.port, baudrate=115200, timeout=0.5) as port:
        port.write(bytes((0x84, 2, 0x70, 0x2E)))  # 6000 quarter-µs = 1500 µs
        port.write(bytes((0x90, 2)))
        assert port.read(2) == bytes((0x70, 0x17))
        port.write(bytes((0x87, 2, 10, 0, 0x84, 2, 0x40, 0x3E, 0x93)))  # slow move to 2000 µs
        assert port.read(1) == b"\x01"
        port.write(b"\x05" + bytes((0xA1,)))  # a data byte without a command: protocol error
        assert port.read(2) == bytes((0x10, 0x00))
        port.write(bytes((0xA1,)))
        assert port.read(2) == b"\x00\x00", "reading the errors clears them"
        assert Maestro.quantize(1500.1) == 1500.0 and Maestro.quantize(1500.13) == 1500.25
