"""Evolve a Pareto set of FFNN arm controllers with multi-population NSGA-II (the main job).

    python training/moea_ffnn.py                       # paper preset: islands 500/500/400, 80 generations
    python training/moea_ffnn.py --quick --out runs/q  # tiny, for a smoke test
    python training/moea_ffnn.py --resume runs/paper   # continue a stopped run
    python training/moea_ffnn.py select runs/paper --profile glass_of_water --out glass.safetensors

The same as ``assistive-arm train`` (and ``assistive-arm select``); the code is in
``assistive_arm_gym.moea.run``.
"""

import sys

from assistive_arm_gym.commands import main

if __name__ == "__main__":
    argv = sys.argv[1:]
    sys.exit(main(argv if argv[:1] == ["select"] else ["train", *argv]))
