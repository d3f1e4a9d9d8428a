"""The command line at the top and around the commands: ``--version``, ``--list-envs``,
help with defaults, user errors as one line on stderr with exit status 2 (argparse's
own included), options checked before anything is loaded or created, and a missing
optional dependency (the training extra, matplotlib) named with the extra that
installs it."""

from __future__ import annotations

import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import pytest

import multirotor_gym
from multirotor_gym.cli import env_descriptions, evaluate_main, main, train_main
from multirotor_gym.cli_common import Parser, train_arguments, train_config
from multirotor_gym.envs import ENV_IDS
from multirotor_gym.training.config import ConfigError
from tests.cli_errors import one_error_line

ROOT = Path(__file__).resolve().parents[1]


def test_version_is_the_installed_distribution_s(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"multirotor-gym {metadata.version('multirotor-gym')}"
    assert multirotor_gym.__version__ == metadata.version("multirotor-gym")


def test_list_envs_prints_every_id_with_its_summary(capsys):
    assert main(["--list-envs"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in lines] == list(ENV_IDS)
    summaries = env_descriptions()
    for line, (env_id, text) in zip(lines, summaries.items()):
        assert text and not text.startswith(env_id.split("/")[-1])  # the "Hover-v0: " prefix is dropped
        assert line.split(None, 1)[1] == text
    assert summaries["multirotor_gym/WindHover-v0"].startswith("hold position under steady wind")


@pytest.mark.parametrize("argv", [["--help"], ["train", "--help"], ["evaluate", "--help"]])
def test_help_exits_0_and_shows_defaults(argv, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 0
    out = " ".join(capsys.readouterr().out.split())  # help text is wrapped to the terminal's width
    assert out.startswith(f"usage: multirotor-gym {argv[0] if len(argv) > 1 else ''}".rstrip())
    if argv == ["--help"]:
        assert "--version" in out and "--list-envs" in out
        assert "train " in out and "evaluate " in out and "benchmark " in out  # the commands, one line each
    elif argv[0] == "train":
        assert "(default: 0)" in out  # --then-evaluate
        assert "(default: None)" not in out and "(default: False)" not in out
    else:
        assert "(default: 100)" in out and "(default: 100000)" in out and "(default: best)" in out
        assert "(default: None)" not in out


def test_the_commands_own_help_is_the_same_through_the_top(capsys):
    for command, fn in (("train", train_main), ("evaluate", evaluate_main)):
        with pytest.raises(SystemExit):
            fn(["--help"])
        alone = capsys.readouterr().out
        with pytest.raises(SystemExit):
            main([command, "--help"])
        assert capsys.readouterr().out == alone


def test_benchmark_is_handed_to_its_own_command_line(capsys):
    from multirotor_gym.benchmark import cli_main

    assert cli_main(["--list"]) == 0
    alone = capsys.readouterr().out
    assert main(["benchmark", "--list"]) == 0
    assert capsys.readouterr().out == alone and "hover-hold" in alone
    assert main(["benchmark", "--bogus"]) == 2
    assert "unrecognized arguments: --bogus" in one_error_line(capsys, "multirotor-gym benchmark")


def test_identify_is_handed_to_its_own_command_line(capsys):
    assert main(["identify", "truth", "--bogus"]) == 2
    assert "--bogus" in one_error_line(capsys, "multirotor-gym identify")
    assert main(["identify", "--help"]) == 0
    assert "truth" in capsys.readouterr().out
    assert main(["identify"]) == 2
    assert "required: source" in one_error_line(capsys, "multirotor-gym identify")


TOP_ERRORS = [
    ([], "multirotor-gym", "a command is needed: train, evaluate, benchmark or identify"),
    (["trian"], "multirotor-gym", "invalid choice: 'trian'"),
    (["--bogus"], "multirotor-gym", "unrecognized arguments: --bogus"),
    (["--list-envs", "train"], "multirotor-gym", "--list-envs takes no command"),
    (["train", "--bogus"], "multirotor-gym train", "unrecognized arguments: --bogus"),
    (["train", "--n-envs", "x"], "multirotor-gym train", "argument --n-envs: invalid int value: 'x'"),
    (["evaluate"], "multirotor-gym evaluate", "the following arguments are required: run"),
    (["evaluate", "run", "--which", "worst"], "multirotor-gym evaluate", "argument --which: invalid choice"),
]


@pytest.mark.parametrize("argv, prog, message", TOP_ERRORS)
def test_usage_errors_are_one_line_with_exit_2(argv, prog, message, capsys):
    assert main(argv) == 2
    line = one_error_line(capsys, prog)
    assert message in line and line.endswith(f"(see {prog} --help)")


BAD_FLAGS = [
    (["--n-envs", "0"], "--n-envs must be an integer >= 1, got 0"),
    (["--total-steps", "-5"], "--total-steps must be an integer >= 1, got -5"),
    (["--then-evaluate", "-1"], "--then-evaluate must be a number of episodes >= 0, got -1"),
    (["--seed", "-1"], "--seed must be an integer in [0, 2**31), got -1"),
]


@pytest.mark.parametrize("extra, message", BAD_FLAGS)
def test_bad_train_flags_name_the_flag_and_range_and_create_nothing(extra, message, tmp_path, capsys):
    out = tmp_path / "deep" / "run"
    for run in (main, train_main):  # the console command and scripts/train.py
        args = ["--output", str(out), *extra]
        assert run(["train", *args] if run is main else args) == 2
        assert message in one_error_line(capsys, "multirotor-gym train")
    assert not (tmp_path / "deep").exists()


def train_options(*argv: str):
    """``train``'s options parsed from ``argv``, as both backends parse them."""
    return train_arguments(Parser(prog="multirotor-gym train")).parse_args(list(argv))


@pytest.mark.parametrize(
    "backend, folder, resume_tail",
    [
        ("sb3", "runs/hover_ppo_hex_seed2", "(only --total-steps, to train further)"),
        ("rllib", "runs/hover_ppo_hex_rllib_seed2", "(only --total-steps, to train further, and the Ray options)"),
    ],
)
def test_train_config_is_the_same_on_both_backends(backend, folder, resume_tail, tmp_path, monkeypatch):
    """`train_config` builds both backends' configuration: the same overrides, --resume
    and --config rules and messages; the rllib backend's default folder ends in _rllib
    and its --resume also takes the Ray options."""
    pytest.importorskip("stable_baselines3", reason="the [train] extra is not installed")
    monkeypatch.chdir(tmp_path)
    given = ("--backend", backend)
    config = train_config(train_options(*given, "--seed", "2", "--vehicle", "hex", "--n-envs", "4", "--wind", "3"))
    assert (config.algo, config.seed, config.output, config.n_envs) == ("PPO", 2, folder, 4)
    assert (config.env_kwargs["vehicle"], config.env_kwargs["wind"]) == ("hex", 3.0)
    run = tmp_path / "run"
    run.mkdir()
    config.save(run / "config.toml")

    with pytest.raises(ConfigError) as error:
        train_config(train_options(*given, "--output", str(run), "--resume", "--algo", "PPO", "--n-envs", "2"))
    assert str(error.value).endswith(f"--algo, --n-envs cannot be given with it {resume_tail}")
    resumed = train_config(train_options(*given, "--output", str(run), "--resume", "--total-steps", "999"))
    assert (resumed.output, resumed.total_timesteps, resumed.seed) == (str(run), 999, 2)
    assert {**resumed.hyperparams, "total_timesteps": 0} == {**config.hyperparams, "total_timesteps": 0}

    with pytest.raises(ConfigError, match=r"--algo SAC differs from the algorithm of .* leave --algo out"):
        train_config(train_options(*given, "--config", str(run), "--algo", "SAC"))
    with pytest.raises(ConfigError, match=r"--env multirotor_gym/Track-v0 differs from the env of .* leave --env out"):
        train_config(train_options(*given, "--config", str(run), "--env", "multirotor_gym/Track-v0"))
    repeat = train_config(train_options(*given, "--config", str(run), "--algo", "ppo", "--seed", "5"))
    assert (repeat.seed, repeat.output, repeat.hyperparams) == (5, folder, config.hyperparams)
    with pytest.raises(ConfigError, match="--resume and --overwrite exclude each other"):
        train_config(train_options(*given, "--output", str(run), "--resume", "--overwrite"))


BAD_EVALUATE = [
    (["--episodes", "0"], "--episodes must be an integer >= 1, got 0"),
    (["--seed", "-1"], r"--seed must be an integer in [0, 2**31), got -1"),
    (["--target", "1.5"], "--target must be a success rate in (0, 1], got 1.5"),
]


@pytest.mark.parametrize("extra, message", BAD_EVALUATE)
def test_bad_evaluate_flags_are_reported_before_the_run_is_read(extra, message, tmp_path, capsys):
    """The run folder does not exist: the flag's error comes first, so nothing was loaded."""
    assert main(["evaluate", str(tmp_path / "no_run"), *extra]) == 2
    assert message in one_error_line(capsys, "multirotor-gym evaluate")


# A fresh interpreter in which the named top-level modules cannot be imported, as if
# they were not installed; then the command line with the remaining arguments.
WITHOUT = """
import sys

class NotInstalled:
    def __init__(self, names):
        self.names = names

    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in self.names:
            raise ModuleNotFoundError(f"No module named {name!r}", name=name)
        return None

sys.meta_path.insert(0, NotInstalled(set(sys.argv[1].split(","))))
from multirotor_gym.cli import main

sys.exit(main(sys.argv[2:]))
"""


def run_without(modules: str, *argv: str, cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-c", WITHOUT, modules, *argv], cwd=cwd, env=env, capture_output=True, text=True, timeout=300
    )


@pytest.mark.slow
@pytest.mark.parametrize("command", ["train", "evaluate"])
def test_missing_training_extra_is_one_line_naming_the_extra(command, tmp_path):
    out = tmp_path / "run"
    argv = ["--output", str(out)] if command == "train" else [str(out)]
    done = run_without("stable_baselines3", command, *argv, cwd=tmp_path)
    lines = done.stderr.strip().splitlines()
    assert done.returncode == 2 and len(lines) == 1, done.stderr
    assert lines[0] == (
        f"multirotor-gym {command}: error: multirotor-gym {command} needs stable_baselines3, which is not "
        "installed: pip install 'multirotor-gym[train]'"
    )
    assert not out.exists()


@pytest.mark.slow
def test_missing_matplotlib_is_reported_before_the_evaluation(tmp_path):
    """--plot needs the render extra; said before the (missing) run folder is read."""
    done = run_without("matplotlib", "evaluate", str(tmp_path / "no_run"), "--plot", "p.png", cwd=tmp_path)
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip() == (
        "multirotor-gym evaluate: error: --plot needs matplotlib, which is not installed: "
        "pip install 'multirotor-gym[render]'"
    )


@pytest.mark.slow
def test_the_bare_install_s_command_line_works_without_any_extra(tmp_path):
    blocked = "stable_baselines3,torch,matplotlib,moviepy,tqdm,rich,tensorboard"
    listed = run_without(blocked, "--list-envs", cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    assert [line.split()[0] for line in listed.stdout.splitlines()] == list(ENV_IDS)
    version = run_without(blocked, "--version", cwd=tmp_path)
    assert version.returncode == 0 and version.stdout.strip() == f"multirotor-gym {multirotor_gym.__version__}"
