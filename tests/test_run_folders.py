"""Run folders and the command line around them: ``train --config`` repeats a run
into a new folder, an existing run is refused unless ``--resume`` or
``--overwrite``, SIGINT/SIGTERM save the run and ``--resume`` continues it at its
step count, bad options and broken folders are one line on stderr with exit
status 2, and nothing is created before the configuration is valid."""

from __future__ import annotations

import functools
import operator
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from multirotor_gym.cli import main
from multirotor_gym.training.config import ConfigError, TrainConfig, atomic_path, atomic_write_text
from multirotor_gym.training.run_folder import RunStatus
from multirotor_gym.training.train import (
    checkpoints,
    load_policy,
    model_steps,
    new_run_folder,
    read_status,
    read_train_time,
    resume_point,
    train,
)

ROOT = Path(__file__).resolve().parents[1]
TINY = [
    "n_envs=4",
    "total_timesteps=2048",
    "n_steps=256",
    "batch_size=256",
    "n_epochs=1",
    "eval_freq=1024",
    "eval_episodes=2",
    "checkpoint_freq=1024",
    "env_kwargs.episode_seconds=0.5",
    "policy_kwargs={net_arch=[16, 16]}",
]


def hp_args(hp):
    return functools.reduce(operator.iadd, (["--hp", h] for h in hp), [])


def tiny(*extra, hp=TINY):
    return ["train", "--no-progress", *extra, *hp_args(hp)]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def one_error_line(capsys, command="train") -> str:
    """The single line a user error writes to stderr (no traceback)."""
    err = capsys.readouterr().err
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"multirotor-gym {command}: error: "), err
    return lines[0]


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    """A finished tiny PPO run (seed 3, checkpoints and evaluations at 1024 and 2048 steps); read-only."""
    out = tmp_path_factory.mktemp("runs") / "hover"
    assert main(tiny("--seed", "3", "--output", str(out))) == 0
    return out


def test_config_repeats_the_run_into_a_new_folder(run, capsys):
    """``train --config RUN/config.toml`` trains the same algorithm with the same
    seed into ``RUN-repeat1``: the same evaluations, statistics and parameters;
    the original folder is not touched."""
    from stable_baselines3 import PPO

    before = snapshot(run)
    assert main(["train", "--no-progress", "--config", str(run / "config.toml")]) == 0
    assert "seed 3" in capsys.readouterr().out
    repeat = run.with_name("hover-repeat1")
    assert snapshot(run) == before
    original, again = TrainConfig.load(run / "config.toml"), TrainConfig.load(repeat / "config.toml")
    assert again.output == str(repeat) and again.seed == 3 and again.algo == "PPO"
    assert (again.env_id, again.hyperparams) == (original.env_id, original.hyperparams)
    first, second = np.load(run / "evaluations.npz"), np.load(repeat / "evaluations.npz")
    assert first.files == second.files
    for key in first.files:
        np.testing.assert_array_equal(first[key], second[key])
    a, b = PPO.load(run / "model.zip", device="cpu"), PPO.load(repeat / "model.zip", device="cpu")
    for key, value in a.policy.state_dict().items():
        np.testing.assert_array_equal(value.numpy(), b.policy.state_dict()[key].numpy())
    obs = np.random.default_rng(0).normal(size=(5,) + a.observation_space.shape).astype(np.float32)
    np.testing.assert_array_equal(load_policy(run, "final")[1](obs), load_policy(repeat, "final")[1](obs))
    # A repeat of the repeat is numbered on, not nested.
    assert new_run_folder(again.output) == str(run.with_name("hover-repeat2"))


@pytest.mark.parametrize("algo", ["SAC", "td3"])
def test_config_refuses_another_algorithm(run, capsys, algo):
    folders = sorted(run.parent.iterdir())
    assert main(["train", "--config", str(run / "config.toml"), "--algo", algo]) == 2
    assert "differs from the algorithm" in one_error_line(capsys) and sorted(run.parent.iterdir()) == folders


def test_existing_run_is_refused_then_overwritten_whole(run, tmp_path, capsys):
    out = tmp_path / "run"
    shutil.copytree(run, out)
    before = snapshot(out)
    assert main(tiny("--output", str(out))) == 2
    line = one_error_line(capsys)
    assert "already holds a run" in line and "--resume" in line and "--overwrite" in line
    assert snapshot(out) == before
    assert main(tiny("--output", str(out), "--resume", "--overwrite")) == 2
    assert "exclude each other" in one_error_line(capsys) and snapshot(out) == before

    # A configuration that fails leaves the old run where it was.
    assert main(tiny("--output", str(out), "--overwrite", hp=TINY + ["env_kwargs.colour=1"])) == 2
    assert "invalid env_kwargs" in one_error_line(capsys)
    assert snapshot(out) == before and sorted(p.name for p in tmp_path.iterdir()) == ["run"]

    # --overwrite: the old run moves aside whole; the new one has nothing of it
    # (this one takes no checkpoints and makes one evaluation).
    new_hp = [h for h in TINY if not h.startswith(("checkpoint_freq", "eval_freq"))]
    assert (
        main(tiny("--output", str(out), "--overwrite", hp=new_hp + ["checkpoint_freq=100000", "eval_freq=2048"])) == 0
    )
    (old,) = [p for p in tmp_path.iterdir() if p.name.startswith("run.old-")]
    assert f"moved the old run aside to {old}" in capsys.readouterr().out
    assert snapshot(old) == before
    assert checkpoints(out) == [] and np.load(out / "evaluations.npz")["timesteps"].tolist() == [2048]
    assert TrainConfig.load(out / "config.toml").hyperparams["checkpoint_freq"] == 100000

    empty = tmp_path / "empty"
    empty.mkdir()
    assert new_run_folder(empty) == str(empty)  # an empty folder is free
    afile = tmp_path / "file"
    afile.write_text("x")
    assert main(tiny("--output", str(afile))) == 2
    assert "exists and is not a folder" in one_error_line(capsys)


def test_default_output_names_the_seed(tmp_path, monkeypatch, capsys):
    """Without --output the folder is runs/<task>_<algo>_<vehicle>, with _seed<N>
    for a seed other than 0, so the README's seeds 1-3 do not collide with seed 0."""
    monkeypatch.chdir(tmp_path)
    hp = [h for h in TINY if not h.startswith(("total_timesteps", "checkpoint_freq"))]
    hp += ["total_timesteps=1024", "checkpoint_freq=100000"]
    assert main(tiny("--seed", "2", "--vehicle", "hex", hp=hp)) == 0
    assert "-> runs/hover_ppo_hex_seed2" in capsys.readouterr().out
    assert TrainConfig.load(tmp_path / "runs" / "hover_ppo_hex_seed2" / "config.toml").seed == 2


BAD_TRAIN = [
    (["--hp", "learnin_rate=1e-3"], r"unknown hyperparameter\(s\) \['learnin_rate'\]"),
    (["--hp", "policy_kwargs={net_arch=[16, 16]"], "not valid TOML"),
    (["--hp", "normalize=False"], "write false"),
    (["--hp", "n_envs=0"], "n_envs must be a positive number"),
    (["--hp", "env_kwargs.colour=1"], "invalid env_kwargs for multirotor_gym/Hover-v0"),
    (["--vehicle", "nosuch"], "unknown vehicle 'nosuch'"),
    (["--hp", "policy_kwargs={foo=1}"], "PPO rejects the configuration: .*'foo'"),
    (["--hp", "policy_kwargs={activation_fn='Tanhh'}"], "not a torch.nn module"),
    (["--algo", "PPX"], "unknown algorithm 'PPX'"),
    (["--env", "multirotor_gym/Hoover-v0"], "unknown env id"),
    (["--seed", "-1"], r"seed must be an integer in \[0, 2\*\*31\)"),
    (["--then-evaluate", "-1"], "--then-evaluate must be"),
    (["--resume"], "--resume needs --output"),
]


@pytest.mark.parametrize("extra, message", BAD_TRAIN)
def test_bad_train_options_are_one_line_and_create_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "deep" / "run"
    args = ["train", "--no-progress", *hp_args(TINY), *extra] + ([] if "--resume" in extra else ["--output", str(out)])
    assert main(args) == 2
    import re

    assert re.search(message, one_error_line(capsys))
    assert not (tmp_path / "deep").exists()


def test_resume_refusals(run, tmp_path, capsys):
    assert main(["train", "--output", str(run), "--resume", "--hp", "gamma=0.9"]) == 2
    assert "--hp cannot be given" in one_error_line(capsys)
    assert main(["train", "--output", str(run), "--resume", "--config", str(run / "config.toml")]) == 2
    assert "--config cannot be given" in one_error_line(capsys)
    assert main(["train", "--output", str(run), "--resume"]) == 2
    assert "already trained 2,048 of its 2,048 steps" in one_error_line(capsys)
    assert main(["train", "--output", str(tmp_path / "none"), "--resume"]) == 2
    assert "no such run folder" in one_error_line(capsys)
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(run / "config.toml", bare)
    assert main(["train", "--output", str(bare), "--resume"]) == 2
    assert "nothing to resume" in one_error_line(capsys)


def observation_count(run: Path) -> float:
    """How many observations the run's saved statistics have seen."""
    import pickle

    with open(run / "vecnormalize.pkl", "rb") as fh:
        return float(pickle.load(fh).obs_rms.count)


def wait_for(path: Path, process: subprocess.Popen, seconds: float = 180.0) -> None:
    deadline = time.monotonic() + seconds
    while not path.is_file():
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, f"{path} did not appear"
        time.sleep(0.05)


@pytest.mark.slow
def test_sigint_saves_the_run_and_resume_continues_at_its_step(tmp_path, capsys):
    """Ctrl-C in the middle of training: exit status 130, model.zip, statistics,
    train_time.txt and status.json at the step of the last update, the resume
    command printed; ``--resume`` then continues from exactly that step with the
    saved statistics, checkpoints and evaluations at the same step counts as before."""
    out = tmp_path / "run"
    # Checkpoints every 1280 steps, not a multiple of the 1024-step rollout: the
    # resumed run must keep them at multiples of 1280, not count afresh.
    long = [h for h in TINY if not h.startswith(("total_timesteps", "checkpoint_freq"))]
    long += ["total_timesteps=100000000", "checkpoint_freq=1280"]
    command = [sys.executable, "-m", "multirotor_gym.cli", *tiny("--output", str(out), hp=long)]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    process = subprocess.Popen(
        command, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        wait_for(out / "checkpoints" / "rl_model_2560_steps.zip", process)
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=120)
    finally:
        process.kill()
    assert process.returncode == 130, stderr
    assert f"resume with: multirotor-gym train --output {out} --resume" in stdout

    status = read_status(out)
    steps = status["steps"]
    assert (status["state"], status["signal"], status["saved"]) == ("interrupted", "SIGINT", True)
    assert steps >= 2048 and steps % 1024 == 0  # the end of the last complete rollout (1024 steps)
    assert model_steps(out / "model.zip") == steps and read_train_time(out)[1] == steps
    assert resume_point(out).model == out / "model.zip"  # also over a checkpoint of the discarded rollout
    interrupted_count = observation_count(out)
    interrupted_seconds = status["train_seconds"]
    assert interrupted_count >= steps
    evaluations_before = np.load(out / "evaluations.npz")["timesteps"].tolist()

    # The interrupted run evaluates (no "model.zip.zip").
    assert main(["evaluate", str(out), "--which", "final", "--episodes", "2"]) == 0
    capsys.readouterr()

    assert main(["train", "--output", str(out), "--resume", "--total-steps", str(steps + 2048), "--no-progress"]) == 0
    assert f"resuming {out} at step {steps:,} of {steps + 2048:,} from model.zip" in capsys.readouterr().out
    status = read_status(out)
    assert (status["state"], status["steps"]) == ("completed", steps + 2048)
    assert model_steps(out / "model.zip") == steps + 2048
    assert TrainConfig.load(out / "config.toml").total_timesteps == steps + 2048
    assert [s for s, _, _ in checkpoints(out)] == list(range(1280, steps + 2049, 1280))
    timesteps = np.load(out / "evaluations.npz")["timesteps"].tolist()
    assert timesteps[: len(evaluations_before)] == [t for t in evaluations_before if t <= steps]
    assert timesteps == list(range(1024, steps + 2049, 1024))
    # The statistics went on from the saved ones (a fresh start would count about 2048).
    assert observation_count(out) >= interrupted_count + 2048
    assert status["train_seconds"] > interrupted_seconds  # the time of both sessions
    assert abs(status["train_seconds"] - read_train_time(out)[0]) <= 0.1


@pytest.mark.slow
def test_sigterm_saves_an_off_policy_run_with_its_replay_buffer(tmp_path, capsys):
    """SIGTERM to an SAC run (in this process): status "interrupted", the replay
    buffer saved with the model; resuming loads it and the finished run drops it."""
    out = tmp_path / "sac"
    hp = [
        "n_envs=4",
        "total_timesteps=100000000",
        "learning_starts=200",
        "batch_size=32",
        "buffer_size=4000",
        "gradient_steps=1",
        "eval_freq=100000",
        "eval_episodes=2",
        "checkpoint_freq=400",
        "env_kwargs.episode_seconds=0.5",
        "policy_kwargs={net_arch=[16, 16]}",
    ]
    config = TrainConfig.build("SAC", "multirotor_gym/Hover-v0", hp, seed=5, output=str(out))

    def stop_after_first_checkpoint():  # only while training runs: the handler is installed then
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            if (out / "checkpoints" / "rl_model_400_steps.zip").is_file():
                os.kill(os.getpid(), signal.SIGTERM)
                return
            time.sleep(0.02)

    watcher = threading.Thread(target=stop_after_first_checkpoint, daemon=True)
    watcher.start()
    train(config, progress_bar=False)
    watcher.join()
    status = read_status(out)
    steps = status["steps"]
    assert (status["state"], status["signal"]) == ("interrupted", "SIGTERM") and steps >= 400
    assert "SIGTERM: interrupted at step" in capsys.readouterr().out
    assert (out / f"replay_buffer_{steps}_steps.pkl").is_file() and model_steps(out / "model.zip") == steps
    assert resume_point(out).replay_buffer == out / f"replay_buffer_{steps}_steps.pkl"

    config = TrainConfig.load(out / "config.toml")
    config.hyperparams["total_timesteps"] = steps + 200
    train(config, progress_bar=False, resume=True)
    assert "with its replay buffer" in capsys.readouterr().out
    assert read_status(out)["state"] == "completed" and model_steps(out / "model.zip") == steps + 200
    assert not list(out.glob("replay_buffer_*"))


def break_run(run: Path, tmp_path: Path, change) -> Path:
    out = tmp_path / "broken"
    shutil.copytree(run, out)
    change(out)
    return out


BROKEN = [
    (
        "final model missing",
        lambda r: (r / "model.zip").unlink(),
        ["--which", "final"],
        r"broken/model\.zip: missing; status\.json: completed at step 2,048",
    ),
    (
        "no model at all",
        lambda r: ((r / "model.zip").unlink(), shutil.rmtree(r / "best")),
        [],
        "broken: no best/best_model.zip nor model.zip",
    ),
    (
        "model not a zip",
        lambda r: (r / "model.zip").write_text("junk"),
        ["--which", "final"],
        r"broken/model\.zip: cannot be loaded as a PPO model",
    ),
    (
        "statistics missing",
        lambda r: (r / "best" / "vecnormalize.pkl").unlink(),
        [],
        r"broken/best/vecnormalize\.pkl: missing; the run normalises observations",
    ),
    (
        "statistics broken",
        lambda r: (r / "vecnormalize.pkl").write_bytes(b"\x80junk"),
        ["--which", "final"],
        r"broken/vecnormalize\.pkl: cannot be read as VecNormalize statistics",
    ),
    ("no config", lambda r: (r / "config.toml").unlink(), [], r"broken: not a run folder \(no config\.toml\)"),
    (
        "config not TOML",
        lambda r: (r / "config.toml").write_text("algo = [PPO"),
        [],
        r"broken/config\.toml: not valid TOML",
    ),
    (
        "config not text",
        lambda r: (r / "config.toml").write_bytes(b"\xff\xfe\x00"),
        [],
        r"broken/config\.toml: not a UTF-8 text file",
    ),
    (
        "config bad value",
        lambda r: (r / "config.toml").write_text('algo = "PPO"\nseed = "zero"\n'),
        [],
        r"broken/config\.toml: seed must be an integer",
    ),
    (
        "checkpoint name",
        lambda r: (r / "checkpoints" / "rl_model_last_steps.zip").write_text(""),
        ["--checkpoints"],
        r"rl_model_last_steps\.zip: not a checkpoint name \(rl_model_<steps>_steps\.zip\)",
    ),
    (
        "train time",
        lambda r: (r / "train_time.txt").write_text("12 seconds\n"),
        ["--checkpoints"],
        r"broken/train_time\.txt: expected '<seconds> s for <steps> steps', got '12 seconds'",
    ),
    (
        "other vehicle",
        lambda r: atomic_write_text(
            r / "config.toml",
            (r / "config.toml")
            .read_text()
            .replace("[hyperparams.env_kwargs]", '[hyperparams.env_kwargs]\nvehicle = "hex"'),
        ),
        [],
        r"the model takes observations \(\d+,\) and gives actions \(4,\), but the env of .*config\.toml has",
    ),
]


@pytest.mark.parametrize("name, change, extra, message", BROKEN, ids=[b[0] for b in BROKEN])
def test_broken_run_folders_are_one_clear_line(run, tmp_path, capsys, name, change, extra, message):
    import re

    out = break_run(run, tmp_path, change)
    assert main(["evaluate", str(out), "--episodes", "2", *extra]) == 2
    line = one_error_line(capsys, "evaluate")
    assert re.search(message, line), line
    assert "model.zip.zip" not in line and "invalid literal" not in line


def test_broken_status_file_and_missing_folders(run, tmp_path, capsys):
    out = break_run(run, tmp_path, lambda r: (r / "status.json").write_text("{"))
    assert main(["train", "--output", str(out), "--resume", "--total-steps", "4096"]) == 2
    assert "broken/status.json: not a JSON status file" in one_error_line(capsys)
    assert main(["evaluate", str(tmp_path / "nowhere")]) == 2
    assert "nowhere: no such run folder" in one_error_line(capsys, "evaluate")


@pytest.mark.parametrize("target", ["2", "0", "-0.5", "nan", "1.0001"])
def test_evaluate_target_outside_0_1_is_refused(tmp_path, capsys, target):
    assert main(["evaluate", str(tmp_path), "--checkpoints", "--target", target]) == 2
    assert r"--target must be a success rate in (0, 1]" in one_error_line(capsys, "evaluate")


def test_run_status_is_written_as_read_status_reads_it(tmp_path):
    """`RunStatus`, which both backends write with: running, then completed or interrupted
    (saved, with train_time.txt), or interrupted or failed (not saved) after an error."""
    status = RunStatus(tmp_path, "resume-me", total_timesteps=100, backend="x")
    status.running(10, 1.23)
    assert read_status(tmp_path) == {
        "state": "running",
        "steps": 10,
        "total_timesteps": 100,
        "backend": "x",
        "train_seconds": 1.2,
        "saved": False,
        "resume": "resume-me",
    }
    assert list(read_status(tmp_path))[-1] == "resume"
    status.ended(60, 5.06, "SIGTERM")
    assert read_train_time(tmp_path) == (5.1, 60)
    ended = read_status(tmp_path)
    assert (ended["state"], ended["steps"], ended["saved"], ended["signal"]) == ("interrupted", 60, True, "SIGTERM")
    status.ended(100, 9.0)
    assert read_status(tmp_path)["state"] == "completed" and "signal" not in read_status(tmp_path)
    status.failed(KeyboardInterrupt(), 70, 6.0)
    assert read_status(tmp_path)["error"] == "aborted without saving"
    assert read_status(tmp_path)["state"] == "interrupted" and not read_status(tmp_path)["saved"]
    status.failed(ValueError("bad\nvalue"), 80, 7.0)
    failed = read_status(tmp_path)
    assert (failed["state"], failed["steps"], failed["error"]) == ("failed", 80, "ValueError: bad value")
    assert read_train_time(tmp_path) == (9.0, 100)  # an error leaves the last saved time


def test_atomic_writes_keep_the_old_file_on_failure(tmp_path):
    path = tmp_path / "config.toml"
    atomic_write_text(path, "old")
    with pytest.raises(RuntimeError), atomic_path(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("killed while writing")
    assert path.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["config.toml"]
    with atomic_path(path) as tmp:
        assert tmp.parent == path.parent and tmp.suffix == ".tmp"
        tmp.write_text("new")
    assert path.read_text() == "new" and [p.name for p in tmp_path.iterdir()] == ["config.toml"]


def test_config_errors_are_value_errors_naming_the_file(tmp_path):
    bad = tmp_path / "c.toml"
    bad.write_text('algo = "PPO"\nhyperparams = 3\n')
    with pytest.raises(ConfigError, match=r"c\.toml: hyperparams must be a table, got 3"):
        TrainConfig.load(bad)
    assert issubclass(ConfigError, ValueError)
