"""Shared pieces of the hardware tests: calibration and trajectory files, and decoders of the
boards' bytes written from the protocols (not with the package's own code)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from assistive_arm_gym import ArmSpec
from assistive_arm_gym.commands.deploy import main as real_arm_main
from assistive_arm_gym.hardware.emulator import MaestroEmulator, SSC32Emulator

ROOT = Path(__file__).resolve().parents[2]
REAL_ARM = ROOT / "deploy" / "real_arm.py"
EMULATOR_CLI = ROOT / "deploy" / "emulator.py"
EXAMPLE_CAL = ROOT / "deploy" / "calibration.example.toml"

SPEC = ArmSpec()
CHANNELS = (4, 1, 7)  # deliberately not 0, 1, 2
RESOLUTION = {"ssc32": 1.0, "maestro": 0.25}
# --timeout bounds the wait for a board's reply (and for a write): 5 s, not 0.1 s, so that an emulator thread not
# scheduled for a while on a loaded machine is not taken for a silent board (at 1 s, a full suite beside other
# work once saw "writing 2 bytes timed out"); a silent board's tests wait it out once per read.
FAST = ["--settle", "0.02", "--timeout", "5.0"]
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
