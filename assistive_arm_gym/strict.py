"""One strict parser for the numbers a user's text file gives (trajectories): decimal notation only.

Python's ``float()`` also reads ``0_1`` (as 1.0), ``nan``, ``inf``, ``infinity`` and surrounding
whitespace of any kind; a joint angle typed as ``0_1`` would then be played as 1 rad. Here a number
is ``[+-]digits[.digits][e[+-]digits]`` (or ``.digits``), finite, and nothing else.
"""

from __future__ import annotations

import math
import re

__all__ = ["NUMBER", "strict_float"]

NUMBER = re.compile(r"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
"""What counts as a number: ASCII decimal digits (``\\d`` would take any script's), an optional fraction and exponent."""


def strict_float(text: str) -> float:
    """``text`` (spaces and tabs around it allowed) as a finite float; ``ValueError`` otherwise."""
    cell = text.strip(" \t")
    if not NUMBER.fullmatch(cell):
        raise ValueError(f"{cell[:20]!r} is not a decimal number")
    value = float(cell)
    if not math.isfinite(value):
        raise ValueError(f"{cell[:20]!r} is too large")
    return value
