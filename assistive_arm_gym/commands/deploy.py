"""``assistive-arm deploy``: play a joint trajectory or a controller on the real arm over a USB serial servo board.

assistive-arm deploy --calibration deploy/calibration.example.toml --trajectory motion.csv
assistive-arm deploy --calibration arm.toml --controller glass.safetensors --goal 0.15 0.38 -0.36
assistive-arm deploy ... --dry-run            # print the exact bytes, send nothing

Exit codes: 0 played (or dry run); 2 rejected, nothing sent; 3 the board did not answer,
answered garbage or reported an error (servos stopped); 130 interrupted (servos stopped).
"""

from __future__ import annotations

import sys

import tyro

from assistive_arm_gym.hardware.player import EXIT_INTERRUPTED
from assistive_arm_gym.hardware.session import RealArmConfig, run_real_arm
from assistive_arm_gym.util.cli_help import joined_help

__all__ = ["main"]

_TRIPLES = {"--goal": "X Y Z in metres", "--start-q": "Q1 Q2 Q3 in rad"}
"""The flags that take three numbers, and what the numbers are (for one line instead of tyro's box)."""


def _is_value(arg: str) -> bool:
    """Whether ``arg`` is a flag's value, not the next flag (-0.36 is a value)."""
    if not arg.startswith("-"):
        return True
    try:
        float(arg)
    except ValueError:
        return False
    return True


def _triple_problem(argv: list[str]) -> str | None:
    """'--goal takes 3 numbers ...' if --goal or --start-q is given with another number of values."""
    for i, arg in enumerate(argv):
        flag, eq, first = arg.partition("=")
        flag = flag.replace("_", "-")
        if flag not in _TRIPLES:
            continue
        values = [first] if eq else []
        for a in argv[i + 1 :]:
            if not _is_value(a):
                break
            values.append(a)
        if len(values) != 3 and values != ["None"]:
            return f"{flag} takes 3 numbers {_TRIPLES[flag]} (got {len(values)})"
    return None


def main(argv: list[str] | None = None) -> int:
    """Its exit code (0, 2, 3 or 130)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    problem = _triple_problem(argv)
    if problem:
        print(f"error: {problem}", file=sys.stderr)
        return 2
    cfg = tyro.cli(joined_help(RealArmConfig), args=argv, prog="assistive-arm deploy")
    try:
        return run_real_arm(cfg)
    except KeyboardInterrupt:  # before playback started: nothing was sent
        print("assistive-arm deploy: interrupted before anything was sent", file=sys.stderr)
        return EXIT_INTERRUPTED
