"""``assistive-arm emulator``: a servo board on a pseudo-terminal, to try deploy without the arm.

assistive-arm emulator --board ssc32            # prints /dev/pts/N; then assistive-arm deploy --port /dev/pts/N
assistive-arm emulator --board maestro --drop-replies 10
assistive-arm emulator --board feetech --ids 1 2 3 --stall 2   # bus servos (also: --error, --silent, --corrupt, --duplicate)
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from typing import Annotated, Literal

import tyro

from assistive_arm_gym.hardware.emulator import make_emulator
from assistive_arm_gym.hardware.pty_board import format_event
from assistive_arm_gym.util.cli_help import optional
from assistive_arm_gym.util.signals import StopSignals
from assistive_arm_gym.util.strict import cut

__all__ = ["EmulatorConfig", "main"]


@dataclass(frozen=True)
class EmulatorConfig:
    """Emulate a servo board on a pseudo-terminal, for trying assistive-arm deploy without the arm.
    It prints the device path (e.g. /dev/pts/7), then every command it receives; Ctrl-C ends it."""

    board: Literal["ssc32", "maestro", "feetech", "dynamixel"] = "ssc32"
    """Board to emulate (feetech: STS3215 bus servos, dynamixel: X-series Protocol 2.0)."""
    drop_replies: Annotated[int | None, optional("N")] = None
    """Answer this many queries, then none (0: silent from the start)."""
    garbage: Annotated[int | None, optional("N")] = None
    """Answer this many queries, then reply garbage (0: garbage from the start)."""
    ids: tuple[int, ...] = (1, 2, 3)
    """Bus servos only: the servo ids on the bus."""
    stall: tuple[int, ...] = ()
    """Bus servos only: these servos stop where they are --stall-after S after their first goal."""
    stall_after: float = 0.0
    """Seconds a --stall servo moves before it stops (0: it never moves)."""
    error: tuple[int, ...] = ()
    """Bus servos only: these servos report an overload error bit (and drop their torque)."""
    silent: tuple[int, ...] = ()
    """Bus servos only: these servos neither answer nor obey, as if unplugged."""
    corrupt: Annotated[int | None, optional("N")] = None
    """Bus servos only: every status packet after the first N has a bad checksum."""
    duplicate: tuple[int, ...] = ()
    """Bus servos only: a second servo answers to each of these ids; the answers collide."""
    quiet: bool = False
    """Print only the device path, not every command received."""

    def __post_init__(self) -> None:
        for name in ("drop_replies", "garbage", "corrupt"):
            value = getattr(self, name)
            if value is not None and value < 0:
                raise ValueError(f"--{name.replace('_', '-')} N must be >= 0, got {value}")
        if self.stall_after < 0:
            raise ValueError(f"--stall-after must be >= 0 s, got {self.stall_after:g}")
        faults = {name: getattr(self, name) for name in ("stall", "error", "silent", "duplicate")}
        if self.board in ("ssc32", "maestro"):
            used = [f"--{name}" for name, ids in faults.items() if ids] + (["--corrupt"] if self.corrupt is not None else [])
            if used:
                raise ValueError(f"{', '.join(used)}: only for bus servos (--board feetech or dynamixel), not {self.board}")
            return
        if not self.ids:
            raise ValueError("--ids: give at least one servo id")
        if len(set(self.ids)) != len(self.ids) or not all(0 <= i <= 252 for i in self.ids):
            raise ValueError(f"--ids must be distinct servo ids 0..252, got {' '.join(map(str, self.ids))}")
        for name, ids in faults.items():
            stray = [i for i in ids if i not in self.ids]
            if stray:
                raise ValueError(f"--{name} {stray[0]}: no servo {stray[0]} on the bus (--ids {' '.join(map(str, self.ids))})")

    def emulator_options(self) -> dict:
        """The options :func:`make_emulator` takes for this board."""
        options: dict = {"drop_replies_after": self.drop_replies, "garbage_after": self.garbage}
        if self.board in ("feetech", "dynamixel"):
            options.update(ids=self.ids, stall=self.stall, stall_after=self.stall_after, error=self.error)
            options.update(silent=self.silent, corrupt=self.corrupt, duplicate=self.duplicate)
        return options


def main(argv: list[str] | None = None) -> int:
    """Runs until Ctrl-C or SIGTERM; exit 2 on bad options."""
    try:
        cfg = tyro.cli(EmulatorConfig, args=argv, prog="assistive-arm emulator")
    except ValueError as exc:
        print(f"error: {cut(str(exc))}", file=sys.stderr)
        return 2
    on_event = None if cfg.quiet else (lambda ev: print(format_event(ev), flush=True))
    with (
        StopSignals() as sig,
        make_emulator(cfg.board, on_event=on_event, **cfg.emulator_options()) as emu,
    ):
        print(emu.port, flush=True)
        while sig.received is None:
            time.sleep(0.1)
    return 0
