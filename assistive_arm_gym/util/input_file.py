"""The one way an input file is read: a regular file only (a FIFO, a device such as ``/dev/zero``,
a socket or a directory is refused, also behind a symlink, and never opened in a way that could
block), at most a size that is named in the error, whole bytes back."""

from __future__ import annotations

import os
import stat
from pathlib import Path

__all__ = ["MIB", "read_input", "special_kind"]

MIB = 1 << 20

_KINDS = (
    (stat.S_ISFIFO, "a FIFO"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
    (stat.S_ISDIR, "a directory"),
)


def _kind(mode: int) -> str:
    """What a file of ``st_mode`` ``mode`` that is not a regular file is: ``"a FIFO"``, ``"a directory"`` …"""
    return next((name for test, name in _KINDS if test(mode)), "not a regular file")


def special_kind(path: str | Path) -> str | None:
    """What ``path`` is if it exists and is not a regular file (``"a FIFO"`` …), else ``None``."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return None
    return None if stat.S_ISREG(mode) else _kind(mode)


def read_input(path: str | Path, what: str, max_bytes: int) -> bytes:
    """The bytes of the regular file ``path`` (``what`` it should be, for the messages), at most
    ``max_bytes``; ``FileNotFoundError`` if there is none, ``ValueError`` for a special file or
    one too large. Opened non-blocking and checked on the open descriptor (no race with a swap)."""
    path = Path(path)
    try:
        mode = os.stat(path).st_mode  # follows symlinks: the target is what gets read
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: no such {what}") from None
    if not stat.S_ISREG(mode):
        raise ValueError(f"{path}: {_kind(mode)}, not a file; not a {what}")
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(f.fileno())
        if not stat.S_ISREG(st.st_mode):
            raise ValueError(f"{path}: {_kind(st.st_mode)}, not a file; not a {what}")
        if st.st_size > max_bytes:
            raise ValueError(f"{path}: {st.st_size} bytes, more than a {what} may have ({max_bytes} bytes)")
        data = f.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise ValueError(f"{path}: more than a {what} may have ({max_bytes} bytes)")
    return data
