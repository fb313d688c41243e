"""``assistive-arm select``: the controller of a finished run that suits a task profile.

assistive-arm select runs/paper --profile glass_of_water --out glass.safetensors
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from typing import Annotated

import tyro

from assistive_arm_gym.loading.run import select_controller
from assistive_arm_gym.util.cli_help import optional
from assistive_arm_gym.util.strict import cut

__all__ = ["SelectConfig", "main"]


@dataclass(frozen=True)
class SelectConfig:
    """Pick the controller of a finished run that suits a task profile."""

    run_dir: Annotated[tyro.conf.Positional[str], tyro.conf.arg(metavar="RUN")]
    """A finished MOEA run directory."""
    profile: str = "balanced"
    """glass_of_water, empty_bottle, shortest_path, balanced, or one from --profiles-file."""
    out: Annotated[str | None, optional("FILE")] = None
    """Copy the chosen controller file here."""
    profiles_file: Annotated[str | None, optional("FILE.json")] = None
    """JSON file with extra profiles: {"name": {"method": "pseudo_weights"|"asf", "weights": [t, d, s]}}."""
    min_validation_success: Annotated[float | None, optional("SHARE")] = None
    """Pick among the members reaching this share of the validation tasks (default: the run's own floor)."""


def main(argv: list[str] | None = None) -> int:
    """Prints the choice as JSON; exit 2 on bad input."""
    args = tyro.cli(SelectConfig, args=argv, prog="assistive-arm select")
    try:
        result = select_controller(args.run_dir, args.profile, args.out, args.profiles_file, args.min_validation_success)
    except ValueError as exc:
        print(f"error: {cut(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:  # a full disk: the copy is written atomically, nothing half-written is left
        print(f"error: cannot write {args.out}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(json.dumps(result, indent=2))
    return 0
