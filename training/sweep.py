"""A seed sweep of the MOEA: one training run per seed, then sweep.md and a hypervolume figure over seeds.

    python training/sweep.py --seeds 0 1 2 3 --preset best                 # one run after the other
    python training/sweep.py --seeds 0 1 2 3 --preset best --backend ray   # the runs as Ray tasks

The same as ``assistive-arm sweep``; the code is in ``assistive_arm_gym.moea.sweep``.
"""

import sys

from assistive_arm_gym.commands import main

if __name__ == "__main__":
    sys.exit(main(["sweep", *sys.argv[1:]]))
