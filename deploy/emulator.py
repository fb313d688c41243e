"""Emulate a servo board on a pseudo-terminal, for trying deploy/real_arm.py without the arm.

    python deploy/emulator.py --board ssc32          # prints e.g. /dev/pts/7, then what it receives
    python deploy/real_arm.py --port /dev/pts/7 ...  # in another terminal

``--drop-replies N`` answers N queries and then goes silent; ``--garbage N`` answers N and
then replies garbage (0: from the start). Ctrl-C ends it. The same as
``assistive-arm emulator``; the code is in ``assistive_arm_gym.hardware.emulator``.
"""

import sys

from assistive_arm_gym.commands import main

if __name__ == "__main__":
    sys.exit(main(["emulator", *sys.argv[1:]]))
