"""PPO baseline: SB3 ``PPO("MlpPolicy", env)``, one run per task profile and seed.

    python training/rl_baseline.py                            # 4 profiles x 1 seed, 10 min in all
    python training/rl_baseline.py --match runs/paper         # the MOEA run's tasks and wall clock
    python training/rl_baseline.py --quick --out runs/ppo_q   # a few thousand steps, for tests

The same as ``assistive-arm ppo``; the code is in ``assistive_arm_gym.rl.baseline``.
"""

import sys

from assistive_arm_gym.cli import main

if __name__ == "__main__":
    sys.exit(main(["ppo", *sys.argv[1:]]))
