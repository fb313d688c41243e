"""``assistive-arm calibrate``: write a bus-servo arm's calibration from the servos themselves, or
from a LeRobot calibration JSON.

    assistive-arm calibrate --board feetech --ids 1 2 3 4 --arm examples/arms/so101.toml --port /dev/ttyACM0 --out my.toml
    assistive-arm calibrate --lerobot ~/.cache/huggingface/lerobot/calibration/robots/so101_follower/my_arm.json \
        --arm examples/arms/so101.toml --out my.toml

With the servos: the torque goes off, you hold the arm at its zero pose, then at its home pose
(each time Enter), then move every joint through its whole travel (Enter when done).
"""

from __future__ import annotations

import sys
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

import serial
import tyro

from assistive_arm_gym.hardware.board import PORT_ERRORS, BoardError
from assistive_arm_gym.hardware.calibrate import calibration_toml, from_lerobot, measure_calibration, range_notes
from assistive_arm_gym.hardware.calibration import CalibrationError, parse_calibration
from assistive_arm_gym.hardware.closed_loop import BUS_BOARD_CLASSES
from assistive_arm_gym.hardware.port_check import port_hint
from assistive_arm_gym.rundir.files import write_text
from assistive_arm_gym.sim.arm import ArmSpec
from assistive_arm_gym.util.cli_help import description, optional
from assistive_arm_gym.util.output_file import check_output
from assistive_arm_gym.util.strict import cut, parse_toml

__all__ = ["CalibrateConfig", "main"]

_FAILURES: tuple[type[Exception], ...] = (BoardError, *PORT_ERRORS)


@dataclass(frozen=True)
class CalibrateConfig:
    """Write a bus-servo calibration (TOML) for deploy from the servos' present positions, or from a LeRobot JSON."""

    out: str
    """The calibration file to write."""
    arm: Annotated[str | None, optional("FILE.toml")] = None
    """The arm file the calibration is for (its zero pose, home pose, limits and wrist); default: the paper's arm."""
    board: Literal["feetech", "dynamixel"] = "feetech"
    """The servos' protocol."""
    ids: tuple[int, ...] = (1, 2, 3)
    """The servo ids in joint order: shoulder, upper arm, lower arm, then the wrist if the arm has one."""
    port: str = "/dev/ttyUSB0"
    """The servo bus's serial port (any pyserial URL)."""
    baud: Annotated[int | None, optional("BAUD")] = None
    """The bus's baud rate (default: 1000000)."""
    lerobot: Annotated[str | None, optional("FILE.json")] = None
    """Import this LeRobot calibration JSON instead of reading the servos (no port is opened)."""
    overwrite: bool = False
    """Replace --out if it exists."""


def _input(prompt: str) -> str:
    """``input``, with a closed stdin read as Enter (the poses taken as they are: a scripted run)."""
    try:
        return input(f"{prompt} " if prompt else "")
    except EOFError:
        print()
        return ""


def main(argv: list[str] | None = None, ask=_input) -> int:
    """Exit 0 written, 2 bad input, 3 the servos did not answer."""
    cfg = tyro.cli(CalibrateConfig, args=argv, prog="assistive-arm calibrate", description=description(__doc__))
    try:
        check_output(cfg.out, "--out", {"arm file": cfg.arm, "LeRobot calibration": cfg.lerobot})
        spec = ArmSpec.from_file(cfg.arm) if cfg.arm else ArmSpec()
        if not cfg.overwrite and Path(cfg.out).exists():
            raise CalibrationError(f"{cfg.out} exists; give --overwrite to replace it")
        joints = from_lerobot(cfg.lerobot, spec) if cfg.lerobot is not None else _measure(cfg, spec, ask)
        text = calibration_toml(cfg.board, joints, cfg.baud)
        cal = parse_calibration(parse_toml(text), source=cfg.out)
    except _FAILURES as exc:
        print(f"assistive-arm calibrate: {cut(str(exc))}; nothing written", file=sys.stderr)
        return 3
    except (CalibrationError, ValueError, OSError) as exc:
        print(f"assistive-arm calibrate: {cut(str(exc))}", file=sys.stderr)
        return 2
    try:
        write_text(cfg.out, text)
    except (OSError, ValueError) as exc:  # a full disk: written atomically, so nothing half-written is left
        print(f"assistive-arm calibrate: cannot write {cfg.out}: {getattr(exc, 'strerror', None) or exc}", file=sys.stderr)
        return 2
    print(f"{cfg.out} written ({cal.board}, servos {', '.join(str(j.channel) for j in cal.servos)})")
    for note in range_notes(cal, spec):
        print(f"note: {note}")
    return 0


class _Enter:
    """Whether the user has pressed Enter since the sweep began (``ask`` read in a thread, so the
    servos are read meanwhile)."""

    def __init__(self, ask):
        self._pressed = threading.Event()
        self._thread = threading.Thread(target=self._wait, args=(ask,), daemon=True)

    def _wait(self, ask) -> None:
        ask("")
        self._pressed.set()

    def __call__(self) -> bool:
        if not self._thread.is_alive() and not self._pressed.is_set():
            self._thread.start()
        return self._pressed.is_set()


def _measure(cfg: CalibrateConfig, spec: ArmSpec, ask):
    try:
        port = serial.serial_for_url(cfg.port, baudrate=cfg.baud or 1_000_000, timeout=0.1)
    except (serial.SerialException, ValueError, OSError) as exc:
        raise BoardError(f"cannot open {cfg.port}: {port_hint(exc, cfg.port)}") from None
    try:
        board = BUS_BOARD_CLASSES[cfg.board](port, cfg.ids)
        return measure_calibration(board, spec, ask, sweep_done=_Enter(ask))
    finally:
        port.close()
