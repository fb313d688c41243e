"""Emulate a servo board on a pseudo-terminal, for trying deploy/real_arm.py without the arm.

    python deploy/emulator.py --board ssc32          # prints e.g. /dev/pts/7, then what it receives
    python deploy/real_arm.py --port /dev/pts/7 ...  # in another terminal

The emulator answers with the same bytes as the board (replies, position queries, moving
state, errors). ``--drop-replies [N]`` answers N queries and then goes silent; ``--garbage [N]``
answers N and then replies garbage. Ctrl-C ends it.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from dataclasses import dataclass

from assistive_arm_gym.hardware.emulator import EMULATORS, format_event, make_emulator


@dataclass
class EmulatorConfig:
    board: str = "ssc32"
    """Board to emulate: ssc32 or maestro."""
    drop_replies: int | None = None
    """Answer this many queries, then none (0: silent from the start)."""
    garbage: int | None = None
    """Answer this many queries, then reply garbage (0: garbage from the start)."""
    quiet: bool = False
    """Print only the device path, not every command received."""


def parse_args(argv: list[str] | None = None) -> EmulatorConfig:
    p = argparse.ArgumentParser(prog="emulator.py", description=__doc__.split("\n\n")[0])
    p.add_argument("--board", choices=sorted(EMULATORS), default="ssc32", help="board to emulate (default: ssc32)")
    p.add_argument("--drop-replies", type=int, nargs="?", const=0, default=None, metavar="N",
                   help="answer N queries, then go silent (no N: silent from the start)")
    p.add_argument("--garbage", type=int, nargs="?", const=0, default=None, metavar="N",
                   help="answer N queries, then reply garbage (no N: garbage from the start)")
    p.add_argument("--quiet", action="store_true", help="print only the device path")
    ns = p.parse_args(argv)
    for name in ("drop_replies", "garbage"):
        if getattr(ns, name) is not None and getattr(ns, name) < 0:
            p.error(f"--{name.replace('_', '-')} N must be ≥ 0")
    return EmulatorConfig(**vars(ns))


def main(argv: list[str] | None = None) -> int:
    cfg = parse_args(argv)
    on_event = None if cfg.quiet else (lambda ev: print(format_event(ev), flush=True))
    done = threading.Event()
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, lambda *_: done.set())
    with make_emulator(cfg.board, drop_replies_after=cfg.drop_replies, garbage_after=cfg.garbage, on_event=on_event) as emu:
        print(emu.port, flush=True)
        while not done.wait(0.1):
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
