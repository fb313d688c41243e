"""``assistive-arm emulator``: a servo board on a pseudo-terminal, to try deploy without the arm.

assistive-arm emulator --board ssc32            # prints /dev/pts/N; then assistive-arm deploy --port /dev/pts/N
assistive-arm emulator --board maestro --drop-replies 10
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from typing import Annotated, Literal

import tyro

from assistive_arm_gym.hardware.emulator import format_event, make_emulator
from assistive_arm_gym.util.cli_help import optional
from assistive_arm_gym.util.signals import StopSignals
from assistive_arm_gym.util.strict import cut

__all__ = ["EmulatorConfig", "main"]


@dataclass(frozen=True)
class EmulatorConfig:
    """Emulate a servo board on a pseudo-terminal, for trying assistive-arm deploy without the arm.
    It prints the device path (e.g. /dev/pts/7), then every command it receives; Ctrl-C ends it."""

    board: Literal["ssc32", "maestro"] = "ssc32"
    """Board to emulate."""
    drop_replies: Annotated[int | None, optional("N")] = None
    """Answer this many queries, then none (0: silent from the start)."""
    garbage: Annotated[int | None, optional("N")] = None
    """Answer this many queries, then reply garbage (0: garbage from the start)."""
    quiet: bool = False
    """Print only the device path, not every command received."""

    def __post_init__(self) -> None:
        for name in ("drop_replies", "garbage"):
            value = getattr(self, name)
            if value is not None and value < 0:
                raise ValueError(f"--{name.replace('_', '-')} N must be >= 0, got {value}")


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
        make_emulator(cfg.board, drop_replies_after=cfg.drop_replies, garbage_after=cfg.garbage, on_event=on_event) as emu,
    ):
        print(emu.port, flush=True)
        while sig.received is None:
            time.sleep(0.1)
    return 0
