"""Controller benchmark: a versioned scenario suite, metrics, runner and report.

* `multirotor_gym.benchmark.suite`: `Scenario`, the suites (``standard-v0``), `describe_suite`.
* `multirotor_gym.benchmark.scenario_env`: the native vector env of a scenario.
* `multirotor_gym.benchmark.protocol`: the controller protocol and adapters
  (state feedback, SB3 models and run folders, built-ins by name).
* `multirotor_gym.benchmark.metrics`: pure metric functions of recorded arrays.
* `multirotor_gym.benchmark.runner`: `run_suite`, JSON results.
* `multirotor_gym.benchmark.report`: Markdown tables, figures, comparisons.
* `cli_main`: ``multirotor-gym benchmark``.

Quick start::

    from multirotor_gym.benchmark import make_controller, run_suite
    results = run_suite(make_controller("cascaded"), "quad_x", repeats=4)
"""

from multirotor_gym.benchmark.cli import cli_main
from multirotor_gym.benchmark.protocol import (
    ControlContext,
    Controller,
    PolicyController,
    StateFeedback,
    make_controller,
)
from multirotor_gym.benchmark.runner import load_results, run_scenario, run_suite, save_results
from multirotor_gym.benchmark.suite import SUITES, Scenario, describe_suite, get_suite

__all__ = [
    "SUITES",
    "ControlContext",
    "Controller",
    "PolicyController",
    "Scenario",
    "StateFeedback",
    "cli_main",
    "describe_suite",
    "get_suite",
    "load_results",
    "make_controller",
    "run_scenario",
    "run_suite",
    "save_results",
]
