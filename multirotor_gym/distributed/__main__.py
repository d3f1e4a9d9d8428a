"""``python -m multirotor_gym.distributed train|tune ...`` (`multirotor_gym.distributed.cli.main`)."""

import sys

from multirotor_gym.distributed.cli import main

if __name__ == "__main__":
    sys.exit(main())
