"""Compare a MOEA run with a PPO run: same evaluator, same held-out tasks, same indicators.

    python training/compare.py runs/paper runs/ppo                 # writes runs/ppo/comparison/
    python training/compare.py runs/paper runs/ppo --out report/   # elsewhere

The same as ``assistive-arm compare``; the code is in ``assistive_arm_gym.compare``.
"""

import sys

from assistive_arm_gym.commands import main

if __name__ == "__main__":
    sys.exit(main(["compare", *sys.argv[1:]]))
