"""``assistive-arm train``: evolve a Pareto set of FFNN arm controllers (the main job).

assistive-arm train                          # paper preset: islands 500/500/400, 80 generations
assistive-arm train --quick --out runs/q     # tiny, for a smoke test
assistive-arm train --resume runs/paper      # continue a stopped run
"""

from __future__ import annotations

import sys

from assistive_arm_gym.moea.ray_backend import IslandLost
from assistive_arm_gym.moea.run import train
from assistive_arm_gym.moea.train_config import parse_train_config
from assistive_arm_gym.rundir.files import RunError
from assistive_arm_gym.util.strict import cut

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Exit 0 done, 2 bad input, 3 a Ray island lost, 130 interrupted."""
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        cfg = parse_train_config(argv)
        out = train(cfg)
    except KeyboardInterrupt:
        return 130
    except IslandLost as exc:
        print(f"error: {cut(str(exc))}", file=sys.stderr)
        return 3
    except (FileExistsError, FileNotFoundError, RunError, ValueError) as exc:
        print(f"error: {cut(str(exc))}", file=sys.stderr)
        return 2
    except OSError as exc:  # a full disk, a read-only directory: every file is written atomically, none is half-written
        print(
            f"error: cannot write {exc.filename or 'the run directory'}: {exc.strerror or exc}; the files written before "
            "(the last checkpoint included) are intact",
            file=sys.stderr,
        )
        return 2
    print(f"run written to {out}/ (summary: {out}/summary.md)")
    return 0
