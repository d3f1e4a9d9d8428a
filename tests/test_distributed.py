"""The distributed backend: Ray options and search spaces checked with one-line errors, the
SB3 recipe mapped to RLlib, each runner's native vector env; a tiny RLlib run on a local Ray
instance trains, checkpoints, restores (the same weights and statistics) and evaluates with
the success metrics; a two-trial Tune sweep runs to completion and writes its best recipe.

Tests that need Ray skip with the reason when the distributed extra is not installed (CI
installs it); the option and CLI tests run without it."""

from __future__ import annotations

import csv
import json
import math
import sys

import numpy as np
import pytest

from multirotor_gym.cli import main
from multirotor_gym.distributed.cli import backend_of
from multirotor_gym.distributed.options import RayOptions, check_resources
from multirotor_gym.distributed.tune import Dimension, SweepOptions, apply_sample, parse_dimension, parse_space
from multirotor_gym.training.config import ConfigError, TrainConfig, load_hyperparams
from tests.cli_errors import one_error_line

HOVER = "multirotor_gym/Hover-v0"
NO_EXTRA = "the [distributed] extra is not installed"
METRIC_KEYS = ("episodes", "success_rate", "crash_rate", "mean_error", "worst_error", "energy")


# ---------------------------------------------------------------- options (no Ray needed)


@pytest.mark.parametrize(
    ("field", "value", "range_"),
    [
        ("runners", -1, "[0, 4096]"),
        ("runners", 1.5, "[0, 4096]"),
        ("envs_per_runner", 0, "[1, 1000000]"),
        ("cpus_per_runner", 0, "[1, 64]"),
        ("learners", True, "[0, 1024]"),
        ("num_cpus", 0, "[1, 4096]"),
    ],
)
def test_ray_options_name_the_option_and_its_range(field, value, range_):
    with pytest.raises(ConfigError) as error:
        RayOptions(**{field: value})
    message = str(error.value)
    assert message.startswith(f"{field} must be an integer in {range_}") and "\n" not in message


def test_ray_options_device_address_and_their_exclusion():
    with pytest.raises(ConfigError, match=r"device must be one of auto, cpu, cuda, got 'gpu'"):
        RayOptions(device="gpu")
    with pytest.raises(ConfigError, match="address must be auto, host:port"):
        RayOptions(address="somewhere")
    with pytest.raises(ConfigError, match=r"num_cpus .* cannot be given with address"):
        RayOptions(address="auto", num_cpus=2)
    for address in ("auto", "10.0.0.1:6379", "ray://head:10001"):
        assert RayOptions(address=address).address == address


def test_envs_per_runner_share_the_recipe_s_envs_unless_given():
    assert RayOptions(runners=2).envs_for(256) == 128
    assert RayOptions(runners=3).envs_for(256) == 86  # rounded up: every env of the recipe has a place
    assert RayOptions(runners=0).envs_for(256) == 256  # sampling in the driver: one vector env
    assert RayOptions(runners=2, envs_per_runner=64).envs_for(256) == 64


def test_resources_a_cluster_lacks_are_an_error_naming_what_needs_them():
    options = RayOptions(runners=3, cpus_per_runner=1)
    check_resources(options, "cpu", {"CPU": 3.0})
    with pytest.raises(ConfigError, match=r"runners 3 x cpus_per_runner 1 need 3 CPUs, but the Ray cluster has 2"):
        check_resources(options, "cpu", {"CPU": 2.0})
    with pytest.raises(ConfigError, match=r"learners 2 on cuda .* need 2 GPUs, but the Ray cluster has 1"):
        check_resources(RayOptions(runners=0, learners=2), "cuda", {"CPU": 4.0, "GPU": 1.0})


def test_search_space_entries_parse_and_bad_ones_are_one_line_errors():
    assert parse_dimension("learning_rate=loguniform(1e-4, 1e-3)") == Dimension(
        "learning_rate", "loguniform", (1e-4, 1e-3)
    )
    assert parse_dimension("n_epochs=int(3, 10)").args == (3, 10)
    arch = parse_dimension("policy_kwargs.net_arch=choice([64, 64], [128, 128])")
    assert arch.value(1) == [128, 128]  # lists are chosen by index (Optuna takes scalars)
    assert parse_dimension("batch_size=choice(512, 1024)").value(1024) == 1024
    for text, pattern in [
        ("lr=normal(0, 1)", "unknown distribution 'normal'"),
        ("lr=loguniform(0, 1e-3)", "0 < LOW < HIGH"),
        ("lr=uniform(2, 1)", "LOW < HIGH"),
        ("n=int(1.5, 3)", "two integers"),
        ("x=choice()", "at least one value"),
        ("lr 1e-3", "expected KEY=DIST"),
        ("lr=uniform(1, two)", "not TOML values"),
    ]:
        with pytest.raises(ConfigError, match=pattern) as error:
            parse_dimension(text)
        assert "\n" not in str(error.value)
    with pytest.raises(ConfigError, match="given more than once"):
        parse_space(["gamma=uniform(0.9, 0.99)", "gamma=uniform(0.95, 0.99)"])


def test_a_sample_merges_into_policy_and_env_options():
    hp = load_hyperparams("PPO", HOVER)
    out = apply_sample(hp, {"policy_kwargs.net_arch": [32], "env_kwargs.error_integral": 1.5, "gamma": 0.98})
    assert out["policy_kwargs"] == {**hp["policy_kwargs"], "net_arch": [32]}
    assert out["env_kwargs"] == {**hp["env_kwargs"], "error_integral": 1.5}
    assert out["gamma"] == 0.98 and hp["gamma"] == 0.99  # the recipe itself is not changed


@pytest.mark.parametrize(
    ("field", "value", "pattern"),
    [
        ("trials", 0, r"trials must be an integer in \[1, 100000\]"),
        ("cpus_per_trial", 0, r"cpus_per_trial must be an integer in \[1, 64\]"),
        ("gpus_per_trial", -1.0, r"gpus_per_trial must be a number in \[0, 8\]"),
        ("metric", "reward", "metric must be one of success_rate, crash_rate, mean_error"),
        ("search", "grid", "search must be one of auto, optuna, random"),
    ],
)
def test_sweep_options_name_the_option_and_its_range(field, value, pattern):
    with pytest.raises(ConfigError, match=pattern):
        SweepOptions(**{field: value})


def test_backend_is_read_from_train_s_options():
    assert backend_of(["--seed", "1"]) == "sb3"
    assert backend_of(["--backend", "rllib", "--runners", "2"]) == "rllib"
    assert backend_of(["--backend=rllib"]) == "rllib"


@pytest.mark.parametrize(
    ("argv", "pieces"),
    [
        (["train", "--backend", "rllib", "--runners", "-1"], ["--runners must be an integer in [0, 4096]", "-1"]),
        (["train", "--backend", "rllib", "--envs-per-runner", "0"], ["--envs-per-runner", "[1, 1000000]"]),
        (["train", "--backend", "rllib", "--algo", "SAC"], ["--algo SAC", "PPO recipes only"]),
        (["train", "--backend", "rllib", "--address", "auto", "--num-cpus", "2"], ["--num-cpus", "address 'auto'"]),
        (["tune", "--param", "lr=normal(0, 1)"], ["unknown distribution 'normal'"]),
        (["tune", "--trials", "0"], ["--trials must be an integer in [1, 100000]"]),
    ],
)
def test_bad_options_are_one_line_errors_before_ray_starts(argv, pieces, capsys, tmp_path):
    out = tmp_path / "run"
    assert main([*argv, "--output", str(out)]) == 2
    line = one_error_line(capsys, f"multirotor-gym {argv[0]}")
    assert all(piece in line for piece in pieces), line
    assert not out.exists()


def test_rllib_train_checks_its_run_options_as_the_sb3_path_does(capsys, tmp_path):
    """--resume and --config follow the SB3 path's rules and messages (`train_config`),
    before Ray starts."""
    pytest.importorskip("ray.rllib", reason=NO_EXTRA)
    run = tmp_path / "run"
    run.mkdir()
    _tiny(run).save(run / "config.toml")
    before = sorted(tmp_path.rglob("*"))
    rllib = ["train", "--backend", "rllib"]
    assert main([*rllib, "--output", str(run), "--resume", "--algo", "PPO", "--n-envs", "2"]) == 2
    refused = "--algo, --n-envs cannot be given with it (only --total-steps, to train further, and the Ray options)"
    assert refused in one_error_line(capsys, "multirotor-gym train")
    assert main([*rllib, "--config", str(run), "--env", "multirotor_gym/Track-v0"]) == 2
    line = one_error_line(capsys, "multirotor-gym train")
    assert "differs from the env of" in line and "leave --env out to repeat the run" in line
    assert sorted(tmp_path.rglob("*")) == before


def test_a_missing_extra_names_it(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now fails as if it were not installed
    assert main(["train", "--backend", "rllib", "--output", str(tmp_path / "run")]) == 2
    line = one_error_line(capsys, "multirotor-gym train")
    assert "needs ray, which is not installed: pip install 'multirotor-gym[distributed]'" in line


# ---------------------------------------------------------------- the mapping and the runners' env


TINY = [
    "n_envs=8",
    "n_steps=64",
    "batch_size=256",
    "n_epochs=2",
    "policy_kwargs={net_arch=[32, 32], log_std_init=-1.0}",
    "env_kwargs.episode_seconds=2.5",
]


def _tiny(output, *extra) -> TrainConfig:
    return TrainConfig.build("PPO", HOVER, [*TINY, *extra], output=str(output))


def test_the_recipe_maps_to_rllib_key_by_key(tmp_path):
    pytest.importorskip("ray.rllib", reason=NO_EXTRA)
    from multirotor_gym.distributed.rllib import ppo_config

    hp = load_hyperparams("PPO", HOVER)
    config = TrainConfig.build("PPO", HOVER, ["learning_rate=lin_3e-4"], output=str(tmp_path))
    ppo = ppo_config(config, RayOptions(runners=2))
    assert ppo.num_env_runners == 2 and ppo.num_envs_per_env_runner == hp["n_envs"] // 2
    assert ppo.gym_env_vectorize_mode == "vector_entry_point"
    assert ppo.rollout_fragment_length == hp["n_steps"]
    assert ppo.train_batch_size_per_learner == hp["n_steps"] * hp["n_envs"]  # SB3's rollout
    assert ppo.minibatch_size == hp["batch_size"] and ppo.num_epochs == hp["n_epochs"]
    assert (ppo.gamma, ppo.lambda_, ppo.clip_param, ppo.entropy_coeff) == (
        hp["gamma"],
        hp["gae_lambda"],
        hp["clip_range"],
        hp["ent_coef"],
    )
    assert ppo.lr == [[0, 3e-4], [hp["total_timesteps"], 0.0]]
    assert (ppo.vf_loss_coeff, ppo.grad_clip) == (0.5, 0.5)  # SB3's defaults for keys the recipe leaves out
    assert not ppo.use_kl_loss and math.isinf(ppo.vf_clip_param)
    model = ppo.rl_module_spec.model_config
    assert model["fcnet_hiddens"] == hp["policy_kwargs"]["net_arch"] and not model["vf_share_layers"]
    assert model["log_std_init"] == hp["policy_kwargs"]["log_std_init"] and model["free_log_std"]
    assert ppo.env_config["env_id"] == HOVER and ppo.env_config["env_kwargs"] == hp["env_kwargs"]
    with pytest.raises(ConfigError, match=r"batch_size 4096 exceeds the train batch of a learner \(2048"):
        ppo_config(_tiny(tmp_path, "batch_size=4096", "n_envs=32"), RayOptions(runners=1))


def test_the_learner_takes_cuda_when_torch_sees_a_gpu_and_the_envs_stay_on_cpu(monkeypatch, tmp_path):
    torch = pytest.importorskip("torch")
    from multirotor_gym.distributed.options import resolve_device

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == "cpu" and resolve_device("cpu") == "cpu"
    with pytest.raises(ConfigError, match=r"device cuda: torch .* sees no CUDA GPU"):
        resolve_device("cuda")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert resolve_device("auto") == "cuda" and resolve_device("cpu") == "cpu"
    pytest.importorskip("ray.rllib", reason=NO_EXTRA)
    from multirotor_gym.distributed.rllib import ppo_config

    for learners in (0, 2):  # 0: the local learner (in the driver) on its GPU; 2: one GPU per learner actor
        ppo = ppo_config(_tiny(tmp_path), RayOptions(runners=2, learners=learners), device="cuda")
        assert ppo.num_gpus_per_learner == 1 and ppo.num_learners == learners
        assert ppo.num_gpus_per_env_runner == 0  # the envs and the runners' inference stay on CPU
    assert ppo_config(_tiny(tmp_path), RayOptions(runners=2), device="cpu").num_gpus_per_learner == 0


def test_each_runner_gets_one_native_vector_env_with_next_step_autoreset():
    from gymnasium.vector import AutoresetMode

    from multirotor_gym.distributed.envs import make_runner_env, runner_env_config
    from multirotor_gym.envs import HoverVectorEnv

    config = runner_env_config(HOVER, {"episode_seconds": 0.05}, True, 0.99, 1)
    env = make_runner_env({**config, "num_envs": 6})
    try:
        assert isinstance(env.unwrapped, HoverVectorEnv) and env.num_envs == 6
        assert env.metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP
        obs, _ = env.reset(seed=3)
        zeros = np.zeros((6, env.single_action_space.shape[0]), dtype=np.float32)
        for _ in range(5):  # 0.05 s at 100 Hz: the fifth step ends every episode
            obs, reward, terminated, truncated, _ = env.step(zeros)
        assert (terminated | truncated).all() and np.all(np.abs(reward) <= 10.0)
        reset_obs, reward, terminated, truncated, _ = env.step(zeros)  # NEXT_STEP: this step only resets
        assert not (terminated | truncated).any() and np.all(reward == 0.0)
        assert not np.allclose(reset_obs, obs)
    finally:
        env.close()


# ---------------------------------------------------------------- RLlib and Tune on a local Ray instance


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray", reason=NO_EXTRA)
    pytest.importorskip("ray.rllib", reason=NO_EXTRA)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()


@pytest.mark.slow
def test_tiny_rllib_run_trains_checkpoints_restores_and_evaluates(local_ray, tmp_path, capsys):
    import torch
    from ray.rllib.core.rl_module.rl_module import RLModule

    from multirotor_gym.distributed import runs
    from multirotor_gym.training.train import read_status

    out = tmp_path / "run"
    extra = ["total_timesteps=1500", "eval_freq=1000", "eval_episodes=4", "checkpoint_freq=1000"]
    config = _tiny(out, *extra)
    overrides = [a for text in TINY + extra for a in ("--hp", text)]
    argv = ["train", "--backend", "rllib", "--output", str(out), "--runners", "1", "--then-evaluate", "3"]
    assert main(argv + overrides) == 0
    printed = capsys.readouterr().out
    assert f"saved to {out}" in printed and "success" in printed

    # The run folder: the SB3 path's files where they apply, RLlib checkpoints for the models.
    for name in ("config.toml", "rllib.toml", "evaluations.json", "train_time.txt", "status.json"):
        assert (out / name).is_file(), name
    assert TrainConfig.load(out / "config.toml") == config
    status = read_status(out)
    assert status["state"] == "completed" and status["saved"] and status["steps"] >= 1500
    assert runs.checkpoint_steps(out / "model") == status["steps"]
    # Every 1000 steps (at the first iteration past the mark) and, for evaluations, at the end.
    first = [steps for steps, _ in runs.checkpoints(out)]
    evaluations = json.loads((out / "evaluations.json").read_text())
    assert len(first) == 1 and 1000 <= first[0] < status["steps"]
    assert [e["steps"] for e in evaluations] == [first[0], status["steps"]]
    for record in evaluations:
        assert record["episodes"] == 4 and all(0.0 <= record[k] <= 1.0 for k in ("success_rate", "crash_rate"))
    assert (out / "best").is_dir() and not list(out.rglob("*.tmp"))

    # --then-evaluate: the success metrics of multirotor_gym.training.evaluate, written next to the run.
    record = json.loads((out / "evaluation.json").read_text())
    assert record["episodes"] == 3 and set(METRIC_KEYS) <= set(record) and record["which"] == "best"
    assert 0 < record["mean_error"] <= record["worst_error"]
    assert record["steps"] == runs.checkpoint_steps(out / "best")

    # Restore: the whole algorithm from the final checkpoint has the weights and statistics saved.
    act, _, steps = runs.load_policy(out, "final")
    saved = RLModule.from_checkpoint(str((out / "model" / runs.MODULE_PATH).resolve())).state_dict()
    algo = runs.restore_algorithm(out / "model")
    try:
        restored = algo.get_module().state_dict()
        assert set(restored) <= set(saved) and len(restored) >= 4
        assert all(torch.equal(restored[k], saved[k]) for k in restored)
        obs = np.random.default_rng(0).normal(size=(5, algo.get_module().observation_space.shape[0]))
        obs = obs.astype(np.float32)
        live = runs._live_policy(algo, normalize=True)
        assert np.array_equal(live(obs, None), act(obs, None))  # the same observation statistics too
        assert not np.allclose(act(obs, None), act(np.zeros_like(obs), None))
        result = algo.train()  # and it trains on from the saved step count
        assert result["num_env_steps_sampled_lifetime"] > steps
    finally:
        runs.stop_algorithm(algo)

    # The evaluate entry point of python -m multirotor_gym.distributed: any checkpoint, no Ray cluster.
    from multirotor_gym.distributed.cli import main as distributed_main

    assert distributed_main(["evaluate", str(out), "--episodes", "2", "--which", "final"]) == 0
    final = json.loads((out / "evaluation.json").read_text())
    assert final["which"] == "final" and final["steps"] == status["steps"] and final["episodes"] == 2
    # and `multirotor-gym evaluate` hands an RLlib run folder to it, refusing the SB3-only options.
    assert main(["evaluate", str(out), "--episodes", "3", "--which", "best"]) == 0
    assert json.loads((out / "evaluation.json").read_text())["episodes"] == 3
    assert main(["evaluate", str(out), "--panel"]) == 2
    assert "RLlib run is evaluated with --episodes, --seed and --which only" in capsys.readouterr().err

    # --resume continues from the checkpoint with the most steps, keeping the evaluations so far.
    assert main(["train", "--backend", "rllib", "--output", str(out), "--resume", "--total-steps", "2500"]) == 0
    resumed = read_status(out)
    assert resumed["state"] == "completed" and resumed["steps"] >= 2500
    after = json.loads((out / "evaluations.json").read_text())
    assert after[: len(evaluations)] == evaluations and after[-1]["steps"] == resumed["steps"]
    kept = [steps for steps, _ in runs.checkpoints(out)]
    assert kept[0] == first[0] and len(kept) == 2 and 2000 <= kept[1] < resumed["steps"]  # the next mark


@pytest.mark.slow
def test_two_trial_tune_sweep_completes_and_writes_its_best_recipe(local_ray, tmp_path, capsys):
    fixed = ["n_envs=4", "n_steps=64", "batch_size=64", "n_epochs=1", "env_kwargs.episode_seconds=0.5"]
    argv = ["tune", "--trials", "2", "--total-steps", "512", "--report-every", "256", "--eval-episodes", "2"]
    argv += ["--metric", "mean_error", "--scheduler", "none", "--output", str(tmp_path / "sweep")]
    argv += ["--param", "learning_rate=loguniform(1e-4, 1e-3)"]
    argv += ["--param", "env_kwargs.error_integral=uniform(1.0, 3.0)"]
    assert main(argv + [a for text in fixed for a in ("--hp", text)]) == 0
    printed = capsys.readouterr().out
    assert "best configuration: " in printed and "param learning_rate" in printed  # the results table

    with open(tmp_path / "sweep" / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 and all(int(r["env_steps"]) == 512 and not r["error"] for r in rows)
    for row in rows:
        assert 1e-4 <= float(row["param learning_rate"]) <= 1e-3
        assert 1.0 <= float(row["param env_kwargs.error_integral"]) <= 3.0
    best_row = min(rows, key=lambda r: float(r["mean_error"]))

    # The recipe file: a table for the env id that the recipe reader and TrainConfig accept.
    recipe = load_hyperparams("PPO", HOVER, directory=tmp_path / "sweep")
    text = (tmp_path / "sweep" / "ppo.toml").read_text()
    assert '["multirotor_gym/Hover-v0"]' in text and "\nenv_kwargs = { " in text  # the shipped recipes' layout
    assert math.isclose(recipe["learning_rate"], float(best_row["param learning_rate"]), rel_tol=1e-6)
    assert math.isclose(
        recipe["env_kwargs"]["error_integral"], float(best_row["param env_kwargs.error_integral"]), rel_tol=1e-6
    )
    assert recipe["n_envs"] == 4 and recipe["total_timesteps"] == 512
    assert recipe["env_kwargs"]["observation_frame"] == "heading"  # the rest of the recipe is kept
    TrainConfig(algo="PPO", env_id=HOVER, output=str(tmp_path / "x"), hyperparams=recipe)
    assert TrainConfig.load(tmp_path / "sweep" / "best_config.toml").hyperparams == recipe
    trial_folders = [p.parent for p in (tmp_path / "sweep" / "tune").rglob("model.zip")]
    assert len(trial_folders) == 2 and all((p / "config.toml").is_file() for p in trial_folders)
