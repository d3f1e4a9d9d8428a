"""Beyond one process: Ray RLlib training on the native vector env and Ray Tune sweeps.

Needs the ``distributed`` extra (``pip install 'multirotor-gym[distributed]'``: Ray
with Tune, RLlib's own dependencies and Optuna). Modules, one job each:

* `multirotor_gym.distributed.options`: the Ray options (runners, envs per runner,
  learners, device, CPUs, cluster address), checked, and the Ray session;
* `multirotor_gym.distributed.envs`: the env creator each RLlib EnvRunner calls,
  one native vector env through Gymnasium's vector entry point;
* `multirotor_gym.distributed.rllib`: an SB3 PPO recipe as an RLlib ``PPOConfig``
  (new API stack);
* `multirotor_gym.distributed.runs`: RLlib training into a run folder (config,
  checkpoints, evaluations with the success metrics, status), restore and evaluation;
* `multirotor_gym.distributed.tune`: Ray Tune sweeps over the SB3 recipes and env
  options, the best configuration written as a recipe file;
* `multirotor_gym.distributed.cli`: ``multirotor-gym train --backend rllib`` and
  ``multirotor-gym tune`` (also ``python -m multirotor_gym.distributed``, which adds ``evaluate``).
"""

from __future__ import annotations

import importlib

from multirotor_gym.training.config import ConfigError

#: What installs this package's dependencies.
INSTALL_HINT = "pip install 'multirotor-gym[distributed]'"


def require(needed_by: str, *modules: str) -> None:
    """Import ``modules`` now; one that is missing is a one-line `ConfigError` naming the extra."""
    for name in modules:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as exc:
            missing = (exc.name or name).split(".")[0]
            raise ConfigError(f"{needed_by} needs {missing}, which is not installed: {INSTALL_HINT}") from None
