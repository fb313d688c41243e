"""RL baseline: SB3 ``PPO("MlpPolicy", env)``, one run per task profile and seed (or morl-baselines' CAPQL).

    python training/rl_baseline.py                            # 4 profiles x 3 seeds, 10 min in all
    python training/rl_baseline.py --match runs/paper         # the MOEA run's tasks and wall clock
    python training/rl_baseline.py --quick --out runs/ppo_q   # a few thousand steps, for tests
    python training/rl_baseline.py --algo capql --out runs/capql   # the MORL peer ([morl] extra)

The same as ``assistive-arm ppo``; the code is in ``assistive_arm_gym.rl.baseline``.
"""

import sys

from assistive_arm_gym.commands import main

if __name__ == "__main__":
    sys.exit(main(["ppo", *sys.argv[1:]]))
