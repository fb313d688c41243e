"""Play a joint trajectory or a controller on the real arm over a USB serial servo board.

    python deploy/real_arm.py --calibration deploy/calibration.example.toml --trajectory motion.csv
    python deploy/real_arm.py --calibration arm.toml --controller runs/x/controllers/c0.safetensors --goal 0.15 0.38 -0.36
    python deploy/real_arm.py ... --dry-run            # print the exact bytes, send nothing
    python deploy/emulator.py --board ssc32            # prints /dev/pts/N; then --port /dev/pts/N

Exit codes: 0 played (or dry run); 2 rejected, nothing sent; 3 the board did not answer,
answered garbage or reported an error (servos stopped); 130 interrupted (servos stopped).
The same as ``assistive-arm deploy``; the code is in ``assistive_arm_gym.hardware.session``.
"""

import sys

from assistive_arm_gym.commands import main

if __name__ == "__main__":
    sys.exit(main(["deploy", *sys.argv[1:]]))
