"""Where a command may write: never over one of its own inputs (paths resolved: a symlink, ``./a`` and a
hard link are the input too), never over a FIFO, a device such as ``/dev/full`` or a socket (a write
there would hang, fail late, or, replaced atomically, destroy the device node), and a directory only
where a directory is wanted. Each check is a ``ValueError`` naming the flag, the path and why."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import IO, Any

from assistive_arm_gym.util.input_file import special_kind

__all__ = ["check_output", "check_output_dir", "same_file", "write_atomic"]

Inputs = Mapping[str, "str | Path | None"]
"""``{what it is: path}`` of a command's inputs (``None``: not given)."""


def same_file(a: str | Path, b: str | Path) -> bool:
    """Whether ``a`` and ``b`` name one file (symlinks, relative paths and hard links resolved)."""
    try:
        return Path(a).resolve() == Path(b).resolve() or (Path(a).exists() and Path(b).exists() and Path(a).samefile(b))
    except OSError:
        return False


def _clash(out: Path, inputs: Inputs) -> str | None:
    return next((f"the {what} being read ({p})" for what, p in inputs.items() if p is not None and same_file(p, out)), None)


def check_output(out: str | Path, flag: str, inputs: Inputs) -> Path:
    """``out`` as a ``Path`` if a file may be written there: not an input, not a special file or a directory."""
    out = Path(out)
    kind = special_kind(out)
    if kind is not None:
        raise ValueError(f"{flag} {out}: {kind}, not a file; give a file to write")
    clash = _clash(out, inputs)
    if clash is not None:
        raise ValueError(f"{flag} {out} is {clash}; write to another file")
    return out


def check_output_dir(out: str | Path, flag: str, inputs: Inputs, written: Iterable[str] = ()) -> Path:
    """``out`` as a ``Path`` if it may be the directory a command writes (``written``: the names it writes
    there): not an existing file or special file, and no input is ``out`` itself or one of those files."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ValueError(f"{flag} {out}: {special_kind(out) or 'a file'}, not a directory; give a directory to write into")
    for name in written:  # a name may be a folder (controllers/): an input inside it would go with it
        target = (out / name).resolve()
        for what, p in inputs.items():
            if p is not None and (same_file(p, target) or Path(p).resolve().is_relative_to(target)):
                raise ValueError(f"{flag} {out}: its {name} would be written over the {what} being read ({p}); write elsewhere")
    return out


def write_atomic(path: str | Path, write: Callable[[IO[Any]], object], binary: bool = False, tag: str = "") -> Path:
    """Call ``write(f)`` on a temporary file beside ``path`` (``.<name><tag>.tmp``), then move it into place
    (its directory made first if it is missing, e.g. a bench's new ``--docs`` page), so a crash leaves the old
    file or the new one, never half of one. Writers that may race for one path give each a ``tag``."""
    path = Path(path)
    kind = special_kind(path)  # os.replace over /dev/full would replace the device node itself
    if kind is not None:
        raise ValueError(f"{path}: {kind}, not a file; nothing was written")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}{tag}.tmp")
    try:
        f: IO[Any]
        with open(tmp, "wb") if binary else open(tmp, "w", newline="", encoding="utf-8") as f:
            write(f)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
