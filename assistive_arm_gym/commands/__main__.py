"""``python -m assistive_arm_gym.commands``: runs the ``assistive-arm`` command line and exits with its code."""

import sys

from assistive_arm_gym.commands import main

__all__: list[str] = []

sys.exit(main())
