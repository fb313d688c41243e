"""``assistive-arm urdf``: write the arm as URDF (:meth:`~assistive_arm_gym.arm.ArmSpec.to_urdf`).

assistive-arm urdf --out assistive_arm.urdf     # for ROS 2 / MoveIt, MuJoCo, PyBullet, viser
assistive-arm urdf                              # to stdout
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import tyro

from ..arm import ArmSpec
from ..runs import write_text

__all__ = ["UrdfConfig", "main"]


@dataclass(frozen=True)
class UrdfConfig:
    """Write this package's arm (ArmSpec(), the paper's D-H rows) as a URDF file."""

    out: str | None = None
    """File to write (default: print to stdout)."""
    name: str = "assistive_arm"
    """The robot's name in the URDF."""


def main(argv: list[str] | None = None) -> int:
    """Exit 0 written, 2 the file cannot be written."""
    cfg = tyro.cli(UrdfConfig, args=argv, prog="assistive-arm urdf", description=__doc__)
    text = ArmSpec().to_urdf(cfg.name)
    if cfg.out is None:
        sys.stdout.write(text)
        return 0
    try:
        write_text(cfg.out, text)
    except OSError as exc:
        print(f"error: cannot write {cfg.out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"{cfg.out} written (links and joints of ArmSpec(); its hand frame is forward_kinematics)")
    return 0
