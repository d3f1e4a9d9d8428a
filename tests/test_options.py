"""Typed env options: visible in signatures, help() and the registry; checked by name;
the registered time limit agrees with the envs' own episode length."""

import dataclasses
import inspect
import pydoc

import gymnasium as gym
import numpy as np
import pytest

import multirotor_gym  # noqa: F401
from multirotor_gym.envs import ENV_IDS, EpisodeBatch
from multirotor_gym.envs.hover import HoverOptions, HoverTask
from multirotor_gym.envs.options import EnvOptions, episode_steps
from multirotor_gym.training.evaluate import task_class

TASK_OWN = {
    "multirotor_gym/Hover-v0": {"start_radius", "tilt_max_deg", "rate_max", "speed_max", "yaw_target"},
    "multirotor_gym/WindHover-v0": {"severity", "start_radius"},
    "multirotor_gym/Waypoint-v0": {"num_waypoints", "lookahead", "reach_radius", "guidance_speed"},
    "multirotor_gym/Trajectory-v0": {"path"},
    "multirotor_gym/ForwardFlight-v0": {"min_airspeed", "max_airspeed", "command_period"},
}
COMMON = {f.name for f in dataclasses.fields(EnvOptions)}


@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_every_option_is_in_the_signatures_help_and_registry(env_id):
    spec = gym.spec(env_id)
    single = gym.envs.registration.load_env_creator(spec.entry_point)
    vector = gym.envs.registration.load_env_creator(spec.vector_entry_point)
    for cls in (single, vector):
        params = inspect.signature(cls).parameters
        assert COMMON | TASK_OWN[env_id] <= set(params), cls
        assert all(params[name].kind is inspect.Parameter.KEYWORD_ONLY for name in COMMON)
    assert params["vehicle"].default == "quad_x"
    assert "reward_weights" in pydoc.render_doc(single) and min(TASK_OWN[env_id]) in pydoc.render_doc(single)
    assert set(spec.kwargs) == COMMON | {f.name for f in dataclasses.fields(task_class(env_id).options_class)}
    assert spec.kwargs["control_hz"] == 100.0 and spec.kwargs["episode_seconds"] is None


@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_registered_time_limit_is_the_default_episode(env_id):
    spec = gym.spec(env_id)
    assert spec.max_episode_steps == round(task_class(env_id).default_episode_seconds * 100)
    env = gym.make(env_id, vehicle="hex", episode_seconds=0.05)  # shorter: the env truncates first
    env.reset(seed=0)
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.zeros(6))
        steps, done = steps + 1, terminated or truncated
    assert steps == 5 and truncated
    assert env.spec.kwargs["vehicle"] == "hex" and env.spec.max_episode_steps == spec.max_episode_steps


def test_longer_episodes_need_max_episode_steps_and_a_cut_is_reported():
    env = gym.make("multirotor_gym/Hover-v0", control_hz=200.0, physics_hz=1000.0)  # 2000 steps of its own
    assert episode_steps("multirotor_gym/Hover-v0", control_hz=200.0) == 2000
    env.reset(seed=0)
    for _ in range(1000):
        *_, truncated, _ = env.step(np.zeros(4))
    assert truncated  # Gymnasium's TimeLimit at the registered 1000
    with pytest.warns(UserWarning, match="max_episode_steps=2000"):
        env.reset()
    whole = gym.make("multirotor_gym/Hover-v0", control_hz=200.0, physics_hz=1000.0, max_episode_steps=2000)
    whole.reset(seed=0)
    for _ in range(1000):
        *_, truncated, _ = whole.step(np.zeros(4))
    assert not truncated


def test_vector_env_applies_max_episode_steps_like_the_time_limit():
    with pytest.warns(UserWarning, match="episodes end at max_episode_steps=3"):
        venv = gym.make_vec(
            "multirotor_gym/Hover-v0", num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=3
        )
    venv.reset(seed=0)
    truncated = [venv.step(np.zeros((2, 4)))[3] for _ in range(3)]
    assert not truncated[1].any() and truncated[2].all()
    with pytest.raises(ValueError, match="max_episode_steps must be None or an integer >= 1"):
        gym.make_vec(
            "multirotor_gym/Hover-v0", num_envs=2, vectorization_mode="vector_entry_point", max_episode_steps=0
        )


def test_unknown_options_are_named_with_the_valid_ones():
    with pytest.raises(TypeError, match=r"unknown option\(s\) \['start_radus'\].*'start_radius'"):
        gym.make("multirotor_gym/Hover-v0", start_radus=1.0)
    with pytest.raises(TypeError, match="lookahead"):
        gym.make("multirotor_gym/Trajectory-v0", lookahead=2)  # another task's option


def test_task_receives_its_options_at_construction():
    options = HoverOptions(start_radius=0.5, observation_frame="heading", episode_seconds=2.0)
    batch = EpisodeBatch(HoverTask, 3, options=options)
    assert batch.task.options is options
    assert batch.task.observation_frame == "heading" and batch.task.start_radius == 0.5
    assert batch.task.episode_seconds == pytest.approx(2.0) and batch.max_steps == 200
    with pytest.raises(TypeError, match="HoverOptions"):
        EpisodeBatch(HoverTask, 1, options=options, vehicle="hex")
    with pytest.raises(TypeError, match="HoverOptions"):
        EpisodeBatch(HoverTask, 1, options=EnvOptions())
