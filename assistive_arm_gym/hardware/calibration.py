"""The real arm's calibration file (TOML): which board, which channels, and angle <-> pulse.

Format (every key is checked; a typo names the key and the allowed ones)::

    board = "ssc32"          # or "maestro"
    baud = 115200            # ssc32: 9600, 38400 or 115200; maestro: 300..250000
    rate_hz = 50             # how often targets are sent, 1..200
    [joints.shoulder]        # θ1; likewise [joints.upper_arm] (θ2) and [joints.lower_arm] (θ3)
    channel = 0
    zero_us = 1500           # pulse width at θ = 0
    us_per_rad = 636.62      # ≈ 1000 µs per 90°
    invert = false           # true: pulse = zero_us − us_per_rad·θ
    min_us = 600
    max_us = 2400
    [gripper]                # optional
    channel = 3
    open_us = 1200
    closed_us = 1900

The mapping is exactly ``pulse = zero_us + s·us_per_rad·θ`` with ``s = −1`` if ``invert``
else ``+1``, for every command (start-up included), then rounded to the board's resolution.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from assistive_arm_gym.hardware.pwm import BOARDS, SSC32, Maestro
from assistive_arm_gym.util.strict import parse_toml

__all__ = [
    "JOINT_NAMES",
    "JointCalibration",
    "GripperCalibration",
    "Calibration",
    "CalibrationError",
    "load_calibration",
    "parse_calibration",
]

JOINT_NAMES = ("shoulder", "upper_arm", "lower_arm")
"""Joint tables in the file, in the order of q = (θ1, θ2, θ3); the same names as the ArmSpec rows."""

_TOP_KEYS = ("board", "baud", "rate_hz", "joints", "gripper")
_JOINT_KEYS = ("channel", "zero_us", "us_per_rad", "invert", "min_us", "max_us")
_GRIPPER_KEYS = ("channel", "open_us", "closed_us")
DEFAULT_BAUD = 115200
DEFAULT_RATE_HZ = 50.0
RATE_RANGE_HZ = (1.0, 200.0)


class CalibrationError(ValueError):
    """The calibration file is missing, not TOML, or has a wrong, missing or unknown key."""


@dataclass(frozen=True)
class JointCalibration:
    """One joint's servo: ``pulse = zero_us ± us_per_rad·θ`` (µs), allowed in ``[min_us, max_us]``."""

    channel: int
    zero_us: float
    us_per_rad: float
    min_us: float
    max_us: float
    invert: bool = False

    @property
    def sign(self) -> float:
        return -1.0 if self.invert else 1.0

    def pulse(self, q):
        """Pulse width (µs, not rounded) for joint angle(s) ``q`` (rad)."""
        return self.zero_us + self.sign * self.us_per_rad * np.asarray(q, dtype=np.float64)

    def angle(self, pulse_us):
        """Joint angle(s) (rad) for pulse width(s) (µs): the exact inverse of :meth:`pulse`."""
        return (np.asarray(pulse_us, dtype=np.float64) - self.zero_us) / (self.sign * self.us_per_rad)


@dataclass(frozen=True)
class GripperCalibration:
    channel: int
    open_us: float
    closed_us: float


@dataclass(frozen=True)
class Calibration:
    """A validated calibration file. ``joints`` are in the order of :data:`JOINT_NAMES`."""

    board: str
    baud: int
    rate_hz: float
    joints: tuple[JointCalibration, ...]
    gripper: GripperCalibration | None = None
    source: str = "<calibration>"

    @property
    def period(self) -> float:
        """Time between two commands, s."""
        return 1.0 / self.rate_hz

    @property
    def channels(self) -> tuple[int, ...]:
        return tuple(j.channel for j in self.joints)

    @property
    def limits(self) -> dict[int, tuple[float, float]]:
        """Allowed pulse range per channel, µs (gripper: between its open and closed pulses)."""
        out = {j.channel: (j.min_us, j.max_us) for j in self.joints}
        if self.gripper is not None:
            g = self.gripper
            out[g.channel] = (min(g.open_us, g.closed_us), max(g.open_us, g.closed_us))
        return out

    def pulses(self, q: np.ndarray) -> np.ndarray:
        """Pulse widths ``[..., 3]`` (µs, not rounded) for joint angles ``q[..., 3]`` (rad)."""
        q = np.asarray(q, dtype=np.float64)
        return np.stack([j.pulse(q[..., i]) for i, j in enumerate(self.joints)], axis=-1)

    def angles(self, pulses_us: np.ndarray) -> np.ndarray:
        """Joint angles ``[..., 3]`` (rad) for pulse widths ``[..., 3]`` (µs)."""
        p = np.asarray(pulses_us, dtype=np.float64)
        return np.stack([j.angle(p[..., i]) for i, j in enumerate(self.joints)], axis=-1)


def load_calibration(path: str | Path) -> Calibration:
    """Read and validate a calibration TOML file; raises :class:`CalibrationError` naming the problem."""
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise CalibrationError(f"{path}: cannot read the calibration file ({exc.strerror or exc})") from None
    try:
        data = parse_toml(raw.decode("utf-8-sig"))  # a leading byte-order mark is not TOML, but harmless
    except UnicodeDecodeError as exc:
        raise CalibrationError(f"{path}: not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    except ValueError as exc:
        raise CalibrationError(f"{path}: not valid TOML: {exc}") from None
    return parse_calibration(data, source=str(path))


def _show(v: object, limit: int = 40) -> str:
    """``repr(v)`` cut to ``limit`` characters, so that a 300-digit number does not fill the terminal."""
    text = repr(v)
    return text if len(text) <= limit else f"{text[: limit - 12]}… ({len(text)} characters)"


def _unknown(where: str, key: str, allowed: tuple[str, ...]) -> CalibrationError:
    close = difflib.get_close_matches(key, allowed, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return CalibrationError(f"{where}: unknown key {key!r}{hint}; allowed keys: {', '.join(allowed)}")


def _check_keys(table: dict, where: str, allowed: tuple[str, ...], required: tuple[str, ...]) -> None:
    for key in table:
        if key not in allowed:
            raise _unknown(where, key, allowed)
    missing = [k for k in required if k not in table]
    if missing:
        raise CalibrationError(
            f"{where}: missing key{'s' if len(missing) > 1 else ''} {', '.join(missing)} (required: {', '.join(required)})"
        )


def _number(table: dict, key: str, where: str) -> float:
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise CalibrationError(f"{where}: {key} must be a finite number, got {_show(v)}")
    return float(v)


def _channel(table: dict, where: str, n_channels: int, board: str) -> int:
    v = table["channel"]
    if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < n_channels:
        raise CalibrationError(f"{where}: channel must be an integer 0..{n_channels - 1} on a {board} board, got {_show(v)}")
    return v


def _pulse(table: dict, key: str, where: str, board_range: tuple[float, float], board: str) -> float:
    v = _number(table, key, where)
    lo, hi = board_range
    if not lo <= v <= hi:
        raise CalibrationError(f"{where}: {key} = {v:g} µs is outside what a {board} board outputs ({lo:g}..{hi:g} µs)")
    return v


def parse_calibration(data: dict, source: str = "<calibration>") -> Calibration:
    """Validate the parsed TOML ``data`` (a dict); raises :class:`CalibrationError`."""
    if not isinstance(data, dict):
        raise CalibrationError(f"{source}: expected a TOML table at the top level")
    _check_keys(data, source, _TOP_KEYS, ("board", "joints"))

    board = data["board"]
    if not isinstance(board, str) or board not in BOARDS:
        allowed = ", ".join(repr(b) for b in BOARDS)
        raise CalibrationError(f"{source}: board = {_show(board)} is not a known board; allowed: {allowed}")
    cls = BOARDS[board]

    baud = data.get("baud", DEFAULT_BAUD)
    if isinstance(baud, bool) or not isinstance(baud, int):
        raise CalibrationError(f"{source}: baud must be an integer, got {_show(baud)}")
    if cls is SSC32 and baud not in SSC32.bauds:
        raise CalibrationError(f"{source}: baud = {baud} is not an SSC-32 rate; allowed: {', '.join(map(str, SSC32.bauds))}")
    if cls is Maestro and not Maestro.baud_range[0] <= baud <= Maestro.baud_range[1]:
        raise CalibrationError(
            f"{source}: baud = {baud} is outside the Maestro's {Maestro.baud_range[0]}..{Maestro.baud_range[1]}"
        )

    rate = _number(data, "rate_hz", source) if "rate_hz" in data else DEFAULT_RATE_HZ
    if not RATE_RANGE_HZ[0] <= rate <= RATE_RANGE_HZ[1]:
        raise CalibrationError(f"{source}: rate_hz = {rate:g} must be within {RATE_RANGE_HZ[0]:g}..{RATE_RANGE_HZ[1]:g} Hz")

    joints_table = data["joints"]
    if not isinstance(joints_table, dict):
        raise CalibrationError(f"{source}: joints must be tables [joints.shoulder], [joints.upper_arm], [joints.lower_arm]")
    for name in joints_table:
        if name not in JOINT_NAMES:
            close = difflib.get_close_matches(name, JOINT_NAMES, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise CalibrationError(f"{source}: unknown joint [joints.{name}]{hint}; allowed joints: {', '.join(JOINT_NAMES)}")
    missing = [n for n in JOINT_NAMES if n not in joints_table]
    if missing:
        raise CalibrationError(
            f"{source}: missing joint table{'s' if len(missing) > 1 else ''} {', '.join(f'[joints.{n}]' for n in missing)}"
        )

    joints = []
    for name in JOINT_NAMES:
        t = joints_table[name]
        where = f"{source}: [joints.{name}]"
        if not isinstance(t, dict):
            raise CalibrationError(f"{where} must be a table, got {_show(t)}")
        _check_keys(t, where, _JOINT_KEYS, ("channel", "zero_us", "us_per_rad", "min_us", "max_us"))
        channel = _channel(t, where, cls.n_channels, board)
        min_us = _pulse(t, "min_us", where, cls.pulse_range_us, board)
        max_us = _pulse(t, "max_us", where, cls.pulse_range_us, board)
        if not min_us < max_us:
            raise CalibrationError(f"{where}: min_us = {min_us:g} must be below max_us = {max_us:g}")
        zero_us = _number(t, "zero_us", where)
        if not min_us <= zero_us <= max_us:
            raise CalibrationError(f"{where}: zero_us = {zero_us:g} must lie within min_us..max_us = {min_us:g}..{max_us:g}")
        us_per_rad = _number(t, "us_per_rad", where)
        if us_per_rad <= 0:
            raise CalibrationError(
                f"{where}: us_per_rad must be positive (use invert = true to reverse the direction), got {us_per_rad:g}"
            )
        invert = t.get("invert", False)
        if not isinstance(invert, bool):
            raise CalibrationError(f"{where}: invert must be true or false, got {_show(invert)}")
        joints.append(JointCalibration(channel, zero_us, us_per_rad, min_us, max_us, invert))

    gripper = None
    if "gripper" in data:
        t = data["gripper"]
        where = f"{source}: [gripper]"
        if not isinstance(t, dict):
            raise CalibrationError(f"{where} must be a table with {', '.join(_GRIPPER_KEYS)}")
        _check_keys(t, where, _GRIPPER_KEYS, _GRIPPER_KEYS)
        gripper = GripperCalibration(
            _channel(t, where, cls.n_channels, board),
            _pulse(t, "open_us", where, cls.pulse_range_us, board),
            _pulse(t, "closed_us", where, cls.pulse_range_us, board),
        )

    used: dict[int, str] = {}
    for name, j in zip(JOINT_NAMES, joints):
        if j.channel in used:
            raise CalibrationError(f"{source}: channel {j.channel} is used by both {used[j.channel]} and {name}")
        used[j.channel] = name
    if gripper is not None and gripper.channel in used:
        raise CalibrationError(f"{source}: channel {gripper.channel} is used by both {used[gripper.channel]} and the gripper")

    return Calibration(board, baud, rate, tuple(joints), gripper, source)
