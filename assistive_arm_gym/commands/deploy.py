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


def main(argv: list[str] | None = None) -> int:
    """Its exit code (0, 2, 3 or 130)."""
    argv = sys.argv[1:] if argv is None else list(argv)
    cfg = tyro.cli(joined_help(RealArmConfig), args=argv, prog="assistive-arm deploy")
    try:
        return run_real_arm(cfg)
    except KeyboardInterrupt:  # before playback started: nothing was sent
        print("assistive-arm deploy: interrupted before anything was sent", file=sys.stderr)
        return EXIT_INTERRUPTED
