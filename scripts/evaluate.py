"""Evaluate a trained run: ``python scripts/evaluate.py runs/hover_ppo_quad_x --episodes 100``.

Same as the console command ``multirotor-gym evaluate`` (see ``--help``).
"""

import sys

from multirotor_gym.cli import evaluate_main

if __name__ == "__main__":
    sys.exit(evaluate_main())
