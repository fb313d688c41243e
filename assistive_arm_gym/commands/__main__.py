import sys

from assistive_arm_gym.commands import main

sys.exit(main())
