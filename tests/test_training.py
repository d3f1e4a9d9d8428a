"""Training and evaluation: short runs of each algorithm on each id save, reload
and evaluate; metrics on hand-made episodes; configuration files."""

from __future__ import annotations

import functools
import operator
from pathlib import Path

import numpy as np
import pytest

from multirotor_gym.envs import ENV_IDS
from multirotor_gym.training.config import TrainConfig, parse_override
from multirotor_gym.training.evaluate import EpisodeRecord, episode_metrics, evaluate_policy_fn, summarise
from multirotor_gym.training.train import load_policy, read_status, read_train_time, train

SHORT = {
    "PPO": ["n_envs=4", "total_timesteps=2048", "n_steps=256", "batch_size=256", "n_epochs=1"],
    "SAC": [
        "n_envs=4",
        "total_timesteps=2000",
        "learning_starts=500",
        "batch_size=64",
        "buffer_size=5000",
        "gradient_steps=1",
    ],
    "TD3": [
        "n_envs=4",
        "total_timesteps=2000",
        "learning_starts=500",
        "batch_size=64",
        "buffer_size=5000",
        "gradient_steps=1",
    ],
}
COMMON = [
    "eval_freq=400",
    "eval_episodes=2",
    "checkpoint_freq=100000",
    "env_kwargs.episode_seconds=0.5",
    "policy_kwargs={net_arch=[16, 16]}",
]


@pytest.mark.slow
@pytest.mark.parametrize("env_id", list(ENV_IDS))
@pytest.mark.parametrize("algo", list(SHORT))
def test_short_training_saves_reloads_and_evaluates(algo, env_id, tmp_path, capsys):
    config = TrainConfig.build(algo, env_id, SHORT[algo] + COMMON, seed=1, output=str(tmp_path / "run"))
    out = train(config, progress_bar=False)
    # One printed line per periodic evaluation, at the steps evaluations.npz records.
    lines = [line for line in capsys.readouterr().out.splitlines() if line.startswith("evaluation at ")]
    recorded = np.load(out / "evaluations.npz")["timesteps"]
    assert [int(line.split()[2].replace(",", "")) for line in lines] == list(recorded) and len(lines) >= 2
    for name in ("config.toml", "model.zip", "vecnormalize.pkl", "best/best_model.zip", "status.json"):
        assert (out / name).is_file(), name
    assert not [p for p in out.rglob("*") if p.name.endswith(".tmp")], "temporary files left behind"
    assert TrainConfig.load(out / "config.toml") == config
    status = read_status(out)
    assert (status["state"], status["steps"], status["saved"]) == ("completed", config.total_timesteps, True)
    assert read_train_time(out)[1] == config.total_timesteps

    model, normalize_obs, loaded_config = load_policy(out, which="final")
    assert loaded_config == config and type(model).__name__ == algo
    assert model.num_timesteps == config.total_timesteps  # the final model, not a checkpoint or the best one
    # The statistics are the ones training gathered: they move observations (the
    # identity would mean they were not loaded) and are finite.
    obs = np.random.default_rng(0).normal(size=(8,) + model.observation_space.shape).astype(np.float32)
    normalised = normalize_obs(obs)
    assert np.all(np.isfinite(normalised)) and not np.allclose(normalised, obs)

    def act(o, venv):
        return model.predict(normalize_obs(o), deterministic=True)[0]

    summary = evaluate_policy_fn(env_id, act, episodes=3, seed=5, **loaded_config.env_kwargs)
    assert summary["episodes"] == 3
    assert summary["energy"] > 0  # the motors draw power in every episode
    assert evaluate_policy_fn(env_id, act, episodes=3, seed=5, **loaded_config.env_kwargs) == summary  # seeded


@pytest.mark.slow
def test_best_model_reproduces_its_recorded_evaluation(tmp_path):
    """``load_policy(run, "best")`` is the model and observation statistics that
    the periodic evaluation scored: flown again on envs seeded as that evaluation
    was, it earns the episode returns recorded in ``evaluations.npz``. With one
    evaluation, at the last step of the last rollout, the best model is that
    rollout's policy before its update and the final model is after it."""
    from multirotor_gym.training.train import make_vec_env, model_steps

    hp = [h for h in SHORT["PPO"] + COMMON if not h.startswith("eval_freq")] + ["eval_freq=2048"]
    config = TrainConfig.build("PPO", "multirotor_gym/Hover-v0", hp, seed=4, output=str(tmp_path / "run"))
    out = train(config, progress_bar=False)
    recorded = np.load(out / "evaluations.npz")
    assert recorded["timesteps"].tolist() == [2048]

    model, normalize_obs, _ = load_policy(out, which="best")
    episodes = int(config.hyperparams["eval_episodes"])
    venv = make_vec_env(config, config.seed + 10_000, n_envs=episodes)
    obs = venv.reset()
    returns, finished = np.zeros(episodes), np.zeros(episodes, dtype=bool)
    while not finished.all():
        obs, reward, done, _ = venv.step(model.predict(normalize_obs(obs), deterministic=True)[0])
        returns += np.where(finished, 0.0, reward)
        finished |= done
    venv.close()
    np.testing.assert_allclose(np.sort(returns), np.sort(recorded["results"][0]), rtol=1e-5)

    final, _, _ = load_policy(out, which="final")
    assert model_steps(out / "best" / "best_model.zip") == model_steps(out / "model.zip") == 2048
    best_params, final_params = model.policy.state_dict(), final.policy.state_dict()
    assert any(not np.array_equal(best_params[k].numpy(), final_params[k].numpy()) for k in best_params)


def record(success, error, terminated=False, dt=0.01, power=100.0):
    success = np.asarray(success, dtype=bool)
    return EpisodeRecord(success, np.asarray(error, dtype=float), np.full(len(success), power), terminated, dt)


def test_episode_metrics_on_hand_made_episodes():
    # 3 s at 100 Hz, successful only in the last 2 s: success with a 2 s window.
    flags = [False] * 100 + [True] * 200
    m = episode_metrics(record(flags, np.linspace(1.0, 0.0, 300)), window_seconds=2.0)
    assert m["success"] == 1.0 and m["crash"] == 0.0
    assert m["mean_error"] == pytest.approx(0.5)
    assert m["worst_error"] == pytest.approx(1.0)
    assert m["energy"] == pytest.approx(100.0 * 3.0)
    # One failing step inside the window spoils it.
    flags[250] = False
    assert episode_metrics(record(flags, np.zeros(300)), 2.0)["success"] == 0.0
    # A crash is never a success, even with the flag set.
    m = episode_metrics(record([True] * 300, np.zeros(300), terminated=True), 2.0)
    assert m["success"] == 0.0 and m["crash"] == 1.0
    # Shorter than the window: not a success.
    assert episode_metrics(record([True] * 50, np.zeros(50)), 2.0)["success"] == 0.0
    # Waypoint-style window of 0 s: judged on the last step.
    assert episode_metrics(record([False] * 9 + [True], np.zeros(10)), 0.0)["success"] == 1.0


def test_summary_aggregates():
    ms = [
        {"success": 1.0, "crash": 0.0, "mean_error": 0.1, "worst_error": 0.5, "energy": 10.0},
        {"success": 0.0, "crash": 1.0, "mean_error": 0.3, "worst_error": 2.0, "energy": 30.0},
        {"success": 1.0, "crash": 0.0, "mean_error": 0.2, "worst_error": 0.4, "energy": 20.0},
        {"success": 0.0, "crash": 0.0, "mean_error": 0.4, "worst_error": 1.0, "energy": 40.0},
    ]
    s = summarise(ms)
    assert s["success_rate"] == 0.5 and s["crash_rate"] == 0.25
    assert s["mean_error"] == pytest.approx(0.25) and s["worst_error"] == 2.0 and s["energy"] == 25.0
    with pytest.raises(ValueError, match="no episodes"):
        summarise([])


def test_env_is_success_is_the_evaluation_success():
    """The env's ``is_success`` at an episode's end (what SB3's evaluation logs) is
    the success `episode_metrics` computes from the per-step flags, over episodes
    that succeed, fail and crash."""
    import gymnasium as gym

    from multirotor_gym import get_vehicle
    from multirotor_gym.agents.controllers import ControllerPolicy
    from multirotor_gym.training.evaluate import success_window

    n = 16
    venv = gym.make_vec(
        "multirotor_gym/Hover-v0", num_envs=n, vectorization_mode="vector_entry_point", episode_seconds=4.0
    )
    controller = ControllerPolicy(get_vehicle("quad_x"))
    obs, _ = venv.reset(seed=3)
    flags, reported, terminated = [[] for _ in range(n)], [None] * n, [False] * n
    while any(r is None for r in reported):
        action = controller(obs, venv)
        action[:3] = -1.0  # motors off: these episodes crash
        obs, _, term, trunc, info = venv.step(action)
        final = info.get("final_info", info)
        for i in range(n):
            if reported[i] is None:
                flags[i].append(bool(final["success"][i]))
                if term[i] or trunc[i]:
                    reported[i], terminated[i] = bool(final["is_success"][i]), bool(term[i])
    window = success_window("multirotor_gym/Hover-v0")
    expected = [
        episode_metrics(record(f, np.zeros(len(f)), terminated=t), window)["success"] == 1.0
        for f, t in zip(flags, terminated)
    ]
    assert reported == expected
    assert sum(expected) >= 1 and sum(terminated) == 3 and sum(not e for e in expected) > 3, "not all kinds of episode"


def test_best_model_is_the_most_successful_evaluation(tmp_path):
    """The kept model is the evaluation with the highest success rate, ties broken
    by the higher mean reward, not SB3's highest mean reward alone."""
    from types import SimpleNamespace

    from multirotor_gym.training.train import SaveBest

    saved = []

    def save(path):
        saved.append(evaluation.evaluations_timesteps[-1])
        Path(path).write_bytes(b"model")

    callback = SaveBest(tmp_path / "best", normalize=False)
    callback.model = SimpleNamespace(save=save)
    evaluation = SimpleNamespace(evaluations_timesteps=[], evaluations_successes=[], last_mean_reward=0.0)
    callback.parent = evaluation
    # (step, successes, mean reward): 200 has the best reward but fails more often than 300;
    # 400 ties 300 on success with a higher reward; 500 is worse on both.
    for step, successes, reward in [
        (100, [0, 0], 5.0),
        (200, [1, 0], 9.0),
        (300, [1, 1], 1.0),
        (400, [1, 1], 2.0),
        (500, [0, 1], 8.0),
    ]:
        evaluation.evaluations_timesteps.append(step)
        evaluation.evaluations_successes.append(successes)
        evaluation.last_mean_reward = reward
        callback._on_step()
    assert saved == [100, 200, 300, 400]
    assert [p.name for p in (tmp_path / "best").iterdir()] == ["best_model.zip"]  # saved atomically, no temp left


def test_config_round_trip_and_overrides(tmp_path):
    config = TrainConfig.build(
        "ppo",
        "multirotor_gym/Hover-v0",
        ["learning_rate=1e-4", "policy_kwargs={net_arch=[32, 32]}", 'env_kwargs.vehicle="hex"'],
        seed=3,
        output=str(tmp_path / "r"),
    )
    assert config.algo == "PPO"
    assert config.hyperparams["learning_rate"] == 1e-4
    assert config.hyperparams["policy_kwargs"] == {"net_arch": [32, 32]}
    assert config.env_kwargs["vehicle"] == "hex"
    from multirotor_gym.training.config import HYPERPARAMS_DIR, tomllib  # tomli on Python 3.10

    table = tomllib.loads((HYPERPARAMS_DIR / "ppo.toml").read_text())["multirotor_gym/Hover-v0"]
    assert config.hyperparams["n_envs"] == table["n_envs"]  # not overridden: from the file
    assert config.env_kwargs["observation_frame"] == table["env_kwargs"]["observation_frame"]  # merged, not replaced
    path = config.save(tmp_path / "config.toml")
    assert TrainConfig.load(path) == config
    assert parse_override("gamma=0.99") == ("gamma", 0.99)
    schedule = TrainConfig.build("PPO", "multirotor_gym/Hover-v0", ['learning_rate="lin_1e-3"']).algorithm_kwargs()
    assert schedule["learning_rate"](1.0) == pytest.approx(1e-3) and schedule["learning_rate"](0.25) == pytest.approx(
        2.5e-4
    )
    assert parse_override("policy=MlpPolicy") == ("policy", "MlpPolicy")


@pytest.mark.parametrize(
    "text, value",
    [
        ("policy=MlpPolicy", "MlpPolicy"),
        ("learning_rate=lin_3e-4", "lin_3e-4"),
        ("env_kwargs.vehicle=vehicles/my_quad.toml", "vehicles/my_quad.toml"),
        ("env_kwargs.vehicle=./q.toml", "./q.toml"),
        ('policy="MlpPolicy"', "MlpPolicy"),
        ("env_kwargs.wind=none", "none"),
        ("gamma=0.98", 0.98),
        ("normalize=false", False),
        ("n_envs = 8", 8),
        ("policy_kwargs={net_arch=[8, 8]}", {"net_arch": [8, 8]}),
        ('env_kwargs.model="two words"', "two words"),
    ],
)
def test_override_values(text, value):
    assert parse_override(text)[1] == value


@pytest.mark.parametrize(
    "text, message",
    [
        ("policy_kwargs={net_arch=[64,64]", "not valid TOML"),  # a malformed table is not a string
        ("policy_kwargs={net_arch=[64,64]}}", "not valid TOML"),
        ("learning_rate=3e-4x", "not valid TOML"),
        ("learning_rate=.5", "not valid TOML"),
        ("policy=Mlp Policy", "not valid TOML"),
        ("env_kwargs.model='model1", "not valid TOML"),
        ("normalize=False", r"False is not a TOML value \(write false\)"),
        ("target_kl=None", "TOML has no null"),
        ("gamma=0.9\nn_envs = 2", "one TOML value"),
        ("gamma=", "no value"),
        ("=0.9", "the key before '='"),
    ],
)
def test_malformed_overrides_are_errors(text, message):
    from multirotor_gym.training.config import ConfigError

    with pytest.raises(ConfigError, match=message):
        parse_override(text)


BAD = [
    (["learnin_rate=1e-3"], ValueError, r"unknown hyperparameter\(s\) \['learnin_rate'\] for PPO; valid:"),
    (["learning_rate=-1"], ValueError, "learning_rate must be a positive number"),
    (['learning_rate="lin_x"'], ValueError, "learning_rate must be a positive number or 'lin_"),
    (["gamma=1.5"], ValueError, r"gamma must be in \(0, 1\]"),
    (["n_envs=0"], ValueError, "n_envs must be a positive number"),
    (["batch_size=12.5"], ValueError, "batch_size must be a positive number"),
    (["env_kwargs=3"], ValueError, "env_kwargs must be a table"),
    (["nokey"], ValueError, "override must look like key=value"),
    (["learning_rate=inf"], ValueError, "learning_rate must be a positive number"),
    (["normalize=1"], ValueError, "normalize must be true or false"),
    (["policy_kwargs=3"], ValueError, "policy_kwargs must be a table"),
]


@pytest.mark.parametrize("overrides, error, message", BAD)
def test_bad_hyperparameters_are_clear_errors(overrides, error, message):
    with pytest.raises(error, match=message):
        TrainConfig.build("PPO", "multirotor_gym/Hover-v0", overrides)


def test_bad_algorithm_env_and_config_file(tmp_path):
    with pytest.raises(ValueError, match="unknown algorithm 'PPX'"):
        TrainConfig(algo="PPX")
    with pytest.raises(ValueError, match="unknown env id 'multirotor_gym/Hoover-v0'"):
        TrainConfig(env_id="multirotor_gym/Hoover-v0")
    bad = tmp_path / "c.toml"
    bad.write_text('algo = "PPO"\ncolour = "red"\n')
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['colour'\]"):
        TrainConfig.load(bad)
    with pytest.raises(FileNotFoundError, match="config file not found"):
        TrainConfig.load(tmp_path / "none.toml")


@pytest.mark.slow
def test_cli_train_then_evaluate(tmp_path, capsys):
    """``train --then-evaluate`` trains with the options given and prints the
    evaluation of the best model on the documented seeds (100000, 100001, ...)."""
    from multirotor_gym.cli import main
    from multirotor_gym.training.evaluate import format_table
    from multirotor_gym.training.train import policy_fn

    out = tmp_path / "cli"
    args = [
        "train",
        "--algo",
        "PPO",
        "--env",
        "multirotor_gym/Hover-v0",
        "--output",
        str(out),
        "--no-progress",
        "--seed",
        "7",
        "--then-evaluate",
        "2",
    ] + functools.reduce(operator.iadd, (["--hp", h] for h in SHORT["PPO"] + COMMON), [])
    assert main(args) == 0
    text = capsys.readouterr().out
    config = TrainConfig.load(out / "config.toml")
    assert (config.algo, config.env_id, config.seed, config.output) == ("PPO", "multirotor_gym/Hover-v0", 7, str(out))
    assert config.hyperparams["n_steps"] == 256 and config.hyperparams["policy_kwargs"] == {"net_arch": [16, 16]}
    assert config.env_kwargs["episode_seconds"] == 0.5
    assert read_status(out)["state"] == "completed"
    model, normalize_obs, _ = load_policy(out, "best")
    expected = evaluate_policy_fn(config.env_id, policy_fn(model, normalize_obs), 2, 100_000, **config.env_kwargs)
    row = format_table([("as trained", expected)]).splitlines()[-1]
    assert row in text.splitlines()


@pytest.mark.slow
def test_checkpoints_reload_and_evaluate(tmp_path, capsys, monkeypatch):
    """Checkpoints are listed by step count, each reloads with its own observation
    statistics, and `evaluate --checkpoints` reports success against steps."""
    from multirotor_gym.cli import main
    from multirotor_gym.training import evaluate
    from multirotor_gym.training.train import checkpoints, model_steps

    hp = [h for h in SHORT["PPO"] + COMMON if not h.startswith("checkpoint_freq")] + ["checkpoint_freq=1024"]
    config = TrainConfig.build("PPO", "multirotor_gym/Hover-v0", hp, seed=2, output=str(tmp_path / "run"))
    out = train(config, progress_bar=False)
    found = checkpoints(out)
    assert [steps for steps, _, _ in found] == [1024, 2048]
    assert all(zip_.is_file() and stats.is_file() for _, zip_, stats in found)

    obs = np.random.default_rng(1).normal(size=(4,) + load_policy(out, "final")[0].observation_space.shape)
    obs = obs.astype(np.float32)
    actions, normalised = [], []
    for steps, zip_, _ in found:
        model, normalize_obs, _ = load_policy(out, which=steps)
        assert model.num_timesteps == model_steps(zip_) == steps  # the file named after its step count holds it
        actions.append(model.predict(obs, deterministic=True)[0])
        normalised.append(normalize_obs(obs))
    # A checkpoint is taken as the rollout that ends at its step count is complete,
    # before the update: 1024 is the initial policy, 2048 has had one update.
    assert not np.array_equal(actions[0], actions[1])
    # Each checkpoint has the statistics of its own step: 1024's differ from 2048's,
    # and 2048's are the final ones (the last update does not change them).
    assert not np.allclose(normalised[0], normalised[1])
    np.testing.assert_array_equal(normalised[1], load_policy(out, "final")[1](obs))
    from multirotor_gym.training.config import ConfigError

    with pytest.raises(ConfigError, match="no checkpoint at 999 steps"):
        load_policy(out, which=999)

    # 0.5 s episodes are shorter than Hover's 2 s success window: no checkpoint succeeds.
    assert (
        main(
            [
                "evaluate",
                str(out),
                "--checkpoints",
                "--episodes",
                "2",
                "--target",
                "1",
                "--curve",
                str(tmp_path / "curve.png"),
            ]
        )
        == 0
    )
    text = capsys.readouterr().out
    assert "1,024 steps" in text and "2,048 steps" in text
    assert "steps to 100 % success: not reached" in text
    assert (tmp_path / "curve.png").stat().st_size > 0

    # Steps to a target and the training time it took, on made-up success rates.
    rates = iter([0.25, 0.5])
    monkeypatch.setattr(evaluate, "evaluate_policy_fn", lambda *a, **k: {**SUMMARY, "success_rate": next(rates)})
    (out / "train_time.txt").write_text("100.0 s for 2048 steps\n")
    assert main(["evaluate", str(out), "--checkpoints", "--episodes", "2", "--target", "0.5"]) == 0
    assert "steps to 50 % success: 2,048 (about 100 s of this run's training)" in capsys.readouterr().out


SUMMARY = {
    "episodes": 2.0,
    "success_rate": 0.0,
    "crash_rate": 0.0,
    "mean_error": 0.1,
    "worst_error": 0.2,
    "energy": 10.0,
}
