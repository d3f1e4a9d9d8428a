"""Train an SB3 agent: ``python scripts/train.py --algo PPO --env multirotor_gym/Hover-v0``.

Same as the console command ``multirotor-gym train`` (see ``--help``).
"""

import sys

from multirotor_gym.cli import train_main

if __name__ == "__main__":
    sys.exit(train_main())
