"""rl-zoo support: the shipped YAML recipes are the TOML recipes converted (no drift,
every field traced back), the native vector env as rl-zoo's ``vec_env_wrapper`` gives
rl-zoo's evaluation env the recipe's env kwargs, and a tiny ``rl_zoo3.train`` run with
the shipped file trains, evaluates, saves and replays."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import multirotor_gym  # noqa: F401  (registers the ids)
from multirotor_gym.training import zoo
from multirotor_gym.training.config import ConfigError, load_hyperparams, tomllib


@pytest.fixture
def yaml():
    return pytest.importorskip("yaml", reason="the rl-zoo recipes are YAML (PyYAML comes with rl_zoo3 and mkdocs)")


ROOT = Path(__file__).resolve().parents[1]
HOVER = "multirotor_gym/Hover-v0"
WRAPPER = "multirotor_gym.training.zoo.native_vec_env"


def toml_tables(algo: str) -> dict:
    with (ROOT / "agents" / "hyperparams" / f"{algo}.toml").open("rb") as fh:
        return tomllib.load(fh)


def shipped(algo: str) -> Path:
    return ROOT / "agents" / "hyperparams" / "zoo" / f"{algo}.yml"


def rl_zoo_like_venv(n_envs: int, seed: int, env_kwargs: dict, env_id: str = HOVER, wrapper_class=None):
    """The vector of single envs that rl-zoo's ExperimentManager.create_envs builds."""
    from stable_baselines3.common.env_util import make_vec_env

    spec = gym.spec(env_id)
    return make_vec_env(
        lambda **kw: spec.make(**kw), n_envs=n_envs, seed=seed, env_kwargs=env_kwargs, wrapper_class=wrapper_class
    )


# ---------------------------------------------------------------- the shipped files


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_shipped_yaml_is_what_the_converter_writes_now(algo, yaml):
    assert shipped(algo).read_text() == zoo.zoo_yaml_text(algo), "regenerate: python -m multirotor_gym.training.zoo"


def test_every_toml_recipe_file_has_its_yaml_and_no_yaml_is_orphaned():
    tomls = {p.stem for p in (ROOT / "agents" / "hyperparams").glob("*.toml")}
    ymls = {p.stem for p in (ROOT / "agents" / "hyperparams" / "zoo").glob("*.yml")}
    assert tomls == ymls == set(zoo.ZOO_ALGOS)


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
def test_every_yaml_field_maps_back_to_its_toml_value(algo, yaml):
    import torch.nn as nn

    tables, text = toml_tables(algo), shipped(algo).read_text()
    loaded = yaml.safe_load(text)
    assert list(loaded) == list(tables)  # the same ids, in the same order
    for env_id, toml in tables.items():
        table = dict(loaded[env_id])
        assert table.pop("n_timesteps") == toml["total_timesteps"]
        assert table.pop("policy") == toml.get("policy", "MlpPolicy")
        # rl-zoo evaluates policy_kwargs with torch.nn in scope as `nn`.
        policy_kwargs = eval(table.pop("policy_kwargs"), {"dict": dict, "nn": nn})
        assert policy_kwargs == toml["policy_kwargs"]
        env_kwargs = toml.get("env_kwargs", {})
        assert table.pop("vec_env_wrapper") == [{WRAPPER: {"env_kwargs": env_kwargs}}]
        if "env_kwargs" in toml:
            assert table.pop("env_kwargs") == env_kwargs
        # The evaluation keys are command-line options, written in the comment above the table.
        expected_options = (
            f"--eval-freq {toml['eval_freq']} --eval-episodes {toml['eval_episodes']} "
            f"--n-eval-envs {min(64, toml['eval_episodes'])}"
        )
        assert f"# {env_id}: {expected_options}\n{env_id}:" in text
        rest = {k: v for k, v in toml.items() if k not in ("total_timesteps", "policy_kwargs", "env_kwargs")}
        rest = {k: v for k, v in rest.items() if k not in ("eval_freq", "eval_episodes", "checkpoint_freq")}
        assert table == rest
        for key, value in rest.items():  # 3e-4 must stay a float: rl-zoo reads a string as "lin_<x>"
            assert type(table[key]) is type(value), key


def test_schedules_and_floats_reach_rl_zoo_as_it_reads_them(yaml):
    loaded = yaml.safe_load(shipped("ppo").read_text())
    assert loaded[HOVER]["learning_rate"] == pytest.approx(3e-4) and isinstance(loaded[HOVER]["learning_rate"], float)
    # No shipped recipe has a schedule now: one written from a table that has it stays a string.
    table = {**load_hyperparams("ppo", HOVER), "learning_rate": "lin_3e-4"}
    written = yaml.safe_load(zoo.zoo_yaml_text("ppo", {HOVER: table}))
    assert written[HOVER]["learning_rate"] == "lin_3e-4"


def test_cli_check_and_write(tmp_path, monkeypatch, yaml):
    monkeypatch.setattr(zoo, "ZOO_DIR", tmp_path)
    (tmp_path / "ppo.yml").write_text(shipped("ppo").read_text().replace("n_epochs: 5", "n_epochs: 6", 1))
    assert zoo.main(["--check", "--algo", "ppo"]) == 1  # a hand edit is caught
    assert zoo.main(["--algo", "ppo"]) == 0
    assert (tmp_path / "ppo.yml").read_text() == shipped("ppo").read_text()
    assert zoo.main(["--check", "--algo", "ppo"]) == 0


def test_cli_writes_a_recipe_with_overrides(tmp_path, yaml):
    out = tmp_path / "mine.yml"
    argv = ["--algo", "ppo", "--env", HOVER, "--hp", "env_kwargs.vehicle=hex", "--hp", "n_envs=32", "-o", str(out)]
    assert zoo.main(argv) == 0
    table = yaml.safe_load(out.read_text())[HOVER]
    expected = {**toml_tables("ppo")[HOVER]["env_kwargs"], "vehicle": "hex"}
    assert table["env_kwargs"] == expected and table["n_envs"] == 32
    assert table["vec_env_wrapper"] == [{WRAPPER: {"env_kwargs": expected}}]


def test_cli_errors_are_one_line_with_status_2(capsys):
    assert zoo.main(["--hp", "n_envs=3"]) == 2  # overrides need one algorithm and a file
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--output" in err


# ---------------------------------------------------------------- conversion


def test_activation_fn_becomes_the_torch_module_and_a_bad_one_is_named():
    import torch.nn as nn

    hp = {"total_timesteps": 1000, "policy_kwargs": {"net_arch": [32], "activation_fn": "Tanh"}}
    text = zoo.zoo_hyperparams("ppo", HOVER, hp)["policy_kwargs"]
    assert text == "dict(net_arch=[32], activation_fn=nn.Tanh)"
    assert eval(text, {"dict": dict, "nn": nn}) == {"net_arch": [32], "activation_fn": nn.Tanh}
    with pytest.raises(ConfigError, match=r"policy_kwargs\.activation_fn must be the name of a torch\.nn module"):
        zoo.zoo_hyperparams("ppo", HOVER, {"policy_kwargs": {"activation_fn": "Tanhh"}})


def test_keys_a_table_leaves_out_get_the_defaults_of_multirotor_gym_train_not_rl_zoo_s():
    from multirotor_gym.training.config import TrainConfig

    config = TrainConfig(algo="PPO", env_id=HOVER)
    table = zoo.zoo_hyperparams("ppo", HOVER, {"n_steps": 128})
    assert table["normalize"] is True  # rl-zoo's default is no normalisation
    assert (table["n_envs"], table["n_timesteps"]) == (config.n_envs, config.total_timesteps)
    assert table["policy"] == "MlpPolicy" and table["vec_env_wrapper"] == [{WRAPPER: {"env_kwargs": {}}}]


def test_bad_tables_are_one_line_errors():
    with pytest.raises(ConfigError, match="unknown hyperparameter") as err:
        zoo.zoo_hyperparams("ppo", HOVER, {"learning_rat": 1e-3})
    assert "\n" not in str(err.value)
    with pytest.raises(ConfigError, match=r"no ppo recipe for 'multirotor_gym/Nope-v0'"):
        zoo.zoo_hyperparams("ppo", "multirotor_gym/Nope-v0")
    with pytest.raises(ConfigError, match="algo must be one of"):
        zoo.recipe_path("dqn")
    with pytest.raises(ConfigError, match=r"key '2x' is not a Python name"):
        zoo.python_literal({"2x": 1}, "policy_kwargs")


def test_recipe_path_is_the_shipped_file():
    assert zoo.recipe_path("PPO").resolve() == shipped("ppo").resolve()


# ---------------------------------------------------------------- the native vector env


RECIPE = {"observation_frame": "heading", "error_integral": 2.0}


def test_native_env_gives_an_env_built_without_kwargs_the_recipe_s():
    """rl-zoo 2.9's evaluation env: built with no env kwargs (the YAML's reach only its
    training env); the native env has the recipe's observation and rl-zoo's seeds."""
    from multirotor_gym.sb3 import SB3VecEnv

    venv = zoo.native_vec_env(rl_zoo_like_venv(3, seed=7, env_kwargs={}), env_kwargs=RECIPE)
    reference = SB3VecEnv(HOVER, num_envs=3, seed=7, **RECIPE)
    try:
        assert venv.num_envs == 3
        assert venv.observation_space.shape == gym.make(HOVER, **RECIPE).observation_space.shape
        assert venv.observation_space.shape != gym.make(HOVER).observation_space.shape  # the kwargs matter
        np.testing.assert_array_equal(venv.reset(), reference.reset())
    finally:
        venv.close()
        reference.close()


def test_native_env_keeps_the_kwargs_rl_zoo_gave_over_the_recipe_s():
    venv = zoo.native_vec_env(rl_zoo_like_venv(2, seed=0, env_kwargs={"vehicle": "hex"}), env_kwargs=RECIPE)
    try:
        single = gym.make(HOVER, vehicle="hex", **RECIPE)
        assert venv.action_space.shape == (6,) == single.action_space.shape
        assert venv.observation_space.shape == single.observation_space.shape
    finally:
        venv.close()


def test_native_env_episode_length_follows_episode_seconds():
    venv = zoo.native_vec_env(rl_zoo_like_venv(1, seed=0, env_kwargs={"episode_seconds": 0.05}))
    try:
        venv.reset()
        dones = [venv.step(np.zeros((1, 4), dtype=np.float32))[2][0] for _ in range(5)]
        assert dones == [False, False, False, False, True]  # 0.05 s at 100 Hz
    finally:
        venv.close()


def test_native_env_refuses_what_it_would_lose():
    from gymnasium.wrappers import ClipAction
    from stable_baselines3.common.vec_env import VecNormalize

    with pytest.raises(ConfigError, match=r"env_wrapper \['ClipAction'\] would be lost"):
        zoo.native_vec_env(rl_zoo_like_venv(1, 0, {}, wrapper_class=ClipAction))
    with pytest.raises(ConfigError, match="must come first"):
        zoo.native_vec_env(VecNormalize(rl_zoo_like_venv(1, 0, {})))
    with pytest.raises(ConfigError, match=r"builds multirotor_gym ids .* got 'CartPole-v1'"):
        zoo.native_vec_env(rl_zoo_like_venv(1, 0, {}, env_id="CartPole-v1"))
    with pytest.raises(ConfigError, match=r"not a window: run rl_zoo3\.enjoy with --no-render"):
        zoo.native_vec_env(rl_zoo_like_venv(1, 0, {"render_mode": "human"}))
    with pytest.raises(ConfigError, match="invalid env_kwargs for multirotor_gym/Hover-v0"):
        zoo.native_vec_env(rl_zoo_like_venv(1, 0, {}), env_kwargs={"observation_frame": "sideways"})


# ---------------------------------------------------------------- a tiny rl-zoo run


def run(argv: list[str], cwd: Path, timeout: float) -> str:
    env = {**os.environ, "MPLBACKEND": "Agg"}
    done = subprocess.run(
        [sys.executable, *argv], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout, check=False
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    return done.stdout


def native_env_lines(output: str) -> list[tuple[int, dict]]:
    found = re.findall(r"native vector env: (\d+) x multirotor_gym/Hover-v0, seed \d+, env_kwargs (\{.*\})", output)
    return [(int(n), ast.literal_eval(kwargs)) for n, kwargs in found]


@pytest.mark.slow
def test_rl_zoo_trains_evaluates_saves_and_replays_with_the_shipped_recipe(tmp_path, yaml):
    pytest.importorskip("rl_zoo3", reason="rl-zoo is the optional extra 'zoo': pip install 'multirotor-gym[zoo]'")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from multirotor_gym.sb3 import SB3VecEnv

    recipe = toml_tables("ppo")[HOVER]
    env_kwargs = recipe["env_kwargs"]
    rollout = recipe["n_envs"] * recipe["n_steps"]  # one PPO update with the recipe as shipped
    common = ["--algo", "ppo", "--env", HOVER, "--gym-packages", "multirotor_gym", "-f", "logs"]
    train = [*common, "--conf-file", str(shipped("ppo")), "-n", str(rollout), "--seed", "0", "--verbose", "0"]
    train += ["--eval-freq", str(rollout // 2), "--eval-episodes", "4", "--n-eval-envs", "4"]
    output = run(["-m", "rl_zoo3.train", *train], tmp_path, timeout=240)

    # The evaluation env (4 envs, built first) and the training env both got the recipe's kwargs.
    assert native_env_lines(output) == [(4, env_kwargs), (recipe["n_envs"], env_kwargs)]
    folder = tmp_path / "logs" / "ppo" / "multirotor_gym-Hover-v0_1"
    with np.load(folder / "evaluations.npz") as data:
        np.testing.assert_array_equal(data["timesteps"], [rollout // 2, rollout])
        assert data["results"].shape == (2, 4) and np.isfinite(data["results"]).all()
        assert (data["ep_lengths"] > 0).all() and data["successes"].shape == (2, 4)
    for name in ("multirotor_gym-Hover-v0.zip", "best_model.zip", "multirotor_gym-Hover-v0/vecnormalize.pkl"):
        assert (folder / name).is_file(), name
    # What rl_zoo3.enjoy rebuilds its env from (rl-zoo writes it with Python tags and reads it with UnsafeLoader).
    saved = dict(yaml.load((folder / "multirotor_gym-Hover-v0" / "config.yml").read_text(), Loader=yaml.UnsafeLoader))
    assert saved["env_kwargs"] == env_kwargs and saved["vec_env_wrapper"] == [{WRAPPER: {"env_kwargs": env_kwargs}}]

    model = PPO.load(folder / "multirotor_gym-Hover-v0.zip", device="cpu")
    assert model.observation_space.shape == gym.make(HOVER, **env_kwargs).observation_space.shape
    assert model.num_timesteps == rollout

    replay = ["-m", "rl_zoo3.enjoy", *common, "--exp-id", "1", "-n", "50", "--no-render", "--deterministic"]
    assert native_env_lines(run(replay, tmp_path, timeout=120)) == [(1, env_kwargs)]

    statistics = folder / "multirotor_gym-Hover-v0" / "vecnormalize.pkl"
    venv = VecNormalize.load(str(statistics), SB3VecEnv(HOVER, seed=0, **env_kwargs))
    venv.training, venv.norm_reward = False, False
    obs = venv.reset()
    for _ in range(20):
        action, _ = model.predict(obs, deterministic=True)
        assert action.shape == (1, 4) and np.isfinite(action).all()
        obs, reward, _, _ = venv.step(action)
        assert np.isfinite(obs).all() and np.isfinite(reward).all()
    venv.close()
