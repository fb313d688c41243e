"""Evolve a Pareto set of FFNN arm controllers with multi-population NSGA-II (the main job).

    python training/moea_ffnn.py                       # paper scale: islands 500/500/400, 80 generations
    python training/moea_ffnn.py --quick --out runs/q  # tiny, for a smoke test
    python training/moea_ffnn.py --resume runs/paper   # continue a stopped run
    python training/moea_ffnn.py select runs/paper --profile glass_of_water --out glass.safetensors
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass

import tyro

from assistive_arm_gym.moea_run import TrainConfig, select, train


@dataclass
class SelectArgs:
    """Pick the controller of a finished run that suits a task profile."""

    run_dir: tyro.conf.Positional[str]
    """A finished run directory."""
    profile: str = "balanced"
    """glass_of_water, empty_bottle, shortest_path, balanced, or one from --profiles-file."""
    out: str | None = None
    """Copy the chosen controller file here."""
    profiles_file: str | None = None
    """JSON file with extra profiles: {"name": {"method": "pseudo_weights"|"asf", "weights": [t, d, s]}}."""


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] == ["select"]:
        args = tyro.cli(SelectArgs, args=argv[1:], prog="moea_ffnn.py select")
        try:
            result = select(args.run_dir, args.profile, args.out, args.profiles_file)
        except (FileNotFoundError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        print(json.dumps(result, indent=2))
        return 0
    resume = None
    if "--resume" in argv:
        i = argv.index("--resume")
        if i + 1 >= len(argv):
            print("error: --resume needs a run directory", file=sys.stderr)
            return 2
        resume = argv[i + 1]
        argv = argv[:i] + argv[i + 2:]
    cfg = tyro.cli(TrainConfig, args=argv, prog="moea_ffnn.py", description=__doc__)
    try:
        out = train(cfg, resume=resume)
    except KeyboardInterrupt:
        return 130
    except (FileExistsError, FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(f"run written to {out}/ (summary: {out}/summary.md)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
