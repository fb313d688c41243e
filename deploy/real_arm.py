"""Play a joint trajectory or a controller on the real arm over a USB serial servo board.

    python deploy/real_arm.py --calibration deploy/calibration.example.toml --trajectory motion.csv
    python deploy/real_arm.py --calibration arm.toml --controller runs/x/controllers/c0.safetensors --goal 0.15 0.38 -0.36
    python deploy/real_arm.py ... --dry-run            # print the exact bytes, send nothing
    python deploy/emulator.py --board ssc32            # prints /dev/pts/N; then --port /dev/pts/N

Everything is validated before the first byte is sent (joint limits, the calibration's pulse
range, the joint speed limit); the arm starts at ``home``, approaches the first pose slowly,
plays, and holds the last pose (or goes home with --home-after). Ctrl-C / SIGTERM stops the
servos where they are.

Exit codes: 0 played (or dry run); 2 rejected, nothing sent; 3 the board did not answer,
answered garbage or reported an error (servos stopped); 130 interrupted (servos stopped).
"""

from __future__ import annotations

import sys
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Literal

import tyro

from assistive_arm_gym.hardware import EXIT_INTERRUPTED, run_real_arm


@dataclass
class RealArmConfig:
    """Options of one run on the real arm."""

    calibration: Path
    """Calibration TOML: board, baud, rate_hz and per joint channel, zero_us, us_per_rad, invert, min_us, max_us."""
    port: str = "/dev/ttyUSB0"
    """Serial port or any pyserial URL (/dev/ttyUSB0, COM3, /dev/pts/N of the emulator, socket://host:port, loop://)."""
    trajectory: Path | None = None
    """Joint trajectory CSV with header t,q1,q2,q3 (s, rad) to play."""
    controller: Path | None = None
    """Controller file to roll out in the simulator from --start-q to --goal; the result is played."""
    goal: tuple[float, float, float] | None = None
    """Goal hand position X Y Z in metres (with --controller)."""
    start_q: tuple[float, float, float] | None = None
    """Start joint angles Q1 Q2 Q3 in rad for the rollout (with --controller; default: home)."""
    speed_scale: float = 1.0
    """Playback speed factor: 0.5 plays at half speed; every step is still checked against the joint speed limit."""
    approach_speed: float = 0.25
    """Peak joint speed going from home to the first pose (and back with --home-after), as a fraction of the arm's limit."""
    settle: float = 1.0
    """Seconds to hold home after the first command, before the approach."""
    home_after: bool = False
    """Go back home slowly at the end instead of holding the last pose."""
    gripper: Literal["open", "closed"] | None = None
    """Set the gripper to 'open' or 'closed' with the first command (needs [gripper] in the calibration)."""
    dry_run: bool = False
    """Print the exact bytes of every move and send nothing (the port is not opened)."""
    timeout: float = 0.5
    """Seconds to wait for a board reply before stopping and exiting with code 3."""
    log: Path | None = None
    """Command log file (default: <input stem>.real_arm-<time>.log beside the trajectory or controller file)."""


def main(argv: list[str] | None = None) -> int:
    cfg = tyro.cli(RealArmConfig, args=argv, prog="real_arm.py", description=__doc__)
    try:
        return run_real_arm(**asdict(cfg))
    except KeyboardInterrupt:  # before playback started: nothing was sent
        print("real_arm: interrupted before anything was sent", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":
    sys.exit(main())
