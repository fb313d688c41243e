"""SIGINT/SIGTERM as a flag: the training loop, the serial player, the GUI and the emulator stop through it."""

from __future__ import annotations

import signal
import threading

__all__ = ["StopSignals"]


class StopSignals:
    """SIGINT/SIGTERM set ``received`` (the signal's number) while the block runs; the loop looks
    at it where stopping is safe (between generations, between commands: never mid-write).

    Our own handlers, so it works even when the process started with SIGINT ignored (a background
    job of a script, where Python installs no ``KeyboardInterrupt``). ``second_raises``: a second
    signal raises ``KeyboardInterrupt`` at once (a second Ctrl-C when the first one's orderly stop
    takes too long). Off the main thread it installs nothing.
    """

    def __init__(self, second_raises: bool = False) -> None:
        self.received: int | None = None
        self.second_raises = second_raises
        self._old: dict[int, object] = {}

    def __enter__(self) -> StopSignals:
        if threading.current_thread() is threading.main_thread():
            for s in (signal.SIGINT, signal.SIGTERM):
                self._old[s] = signal.signal(s, self._handle)
        return self

    def _handle(self, signum, frame) -> None:
        if self.received is not None and self.second_raises:
            raise KeyboardInterrupt
        self.received = signum

    def __exit__(self, *exc) -> None:
        for s, h in self._old.items():
            signal.signal(s, h)  # type: ignore[arg-type]  # what signal.signal returned before
