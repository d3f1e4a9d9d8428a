"""The Stable-Baselines3 adapter: per-env attribute access, frames, SB3's own VecEnv wrappers.

Expected values come from the native vector env (or single envs) seeded alike,
never from the adapter itself.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from gymnasium.wrappers import vector as vw

import multirotor_gym  # noqa: F401

pytest.importorskip("stable_baselines3")
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import VecFrameStack, VecVideoRecorder

from multirotor_gym.sb3 import SB3VecEnv

HOVER = "multirotor_gym/Hover-v0"
N = 3


def native(num_envs=N, **kwargs):
    return gym.make_vec(HOVER, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)


def test_render_mode_and_metadata_come_from_the_wrapped_env():
    plain = SB3VecEnv(HOVER, num_envs=N, seed=0)
    plain.reset()
    assert plain.render_mode is None and plain.get_images() == [None] * N
    env = SB3VecEnv(HOVER, num_envs=N, render_mode="rgb_array", render_size=32, control_hz=50.0)
    assert env.render_mode == "rgb_array" and env.metadata["render_fps"] == 50
    assert "rgb_array" in env.metadata["render_modes"]


@pytest.mark.slow
def test_get_images_gives_each_envs_frame():
    env = SB3VecEnv(HOVER, num_envs=N, seed=0, render_mode="rgb_array", render_size=32, control_hz=50.0)
    env.reset()
    twin = native(render_mode="rgb_array", render_size=32, control_hz=50.0)
    twin.reset(seed=0)
    images = env.get_images()
    assert len(images) == N
    for image, frame in zip(images, twin.render(), strict=True):
        np.testing.assert_array_equal(image, frame)
    assert env.render().shape == (2 * 32, 2 * 32, 3)  # SB3 tiles the frames (2 x 2 grid for 3)


def test_get_attr_gives_each_index_its_own_share():
    env = SB3VecEnv(HOVER, num_envs=N, seed=2)
    env.reset()
    twin = native()
    twin.reset(seed=2)
    states = env.get_attr("states", indices=[2, 0])
    np.testing.assert_array_equal(states[0], twin.unwrapped.states[2])
    np.testing.assert_array_equal(states[1], twin.unwrapped.states[0])
    assert not np.array_equal(states[0], states[1])
    assert env.get_attr("observation_space", 1) == [twin.single_observation_space]
    assert env.get_attr("action_space") == [twin.single_action_space] * N
    assert env.get_attr("num_envs", [0, 1]) == [N, N]  # vector-wide: the same for each index
    assert env.get_attr("render_mode") == [None] * N
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        env.get_attr("nope")
    with pytest.raises(ValueError, match=r"indices must be None, an int or ints in \[0, 2\], got \[3\]"):
        env.get_attr("states", [3])
    assert env.has_attr("states") and not env.has_attr("nope")


def test_set_attr_writes_the_rows_of_the_indices_only():
    env = SB3VecEnv(HOVER, num_envs=N, seed=0)
    env.set_attr("gain", np.zeros(N))  # a new attribute, for every env
    env.set_attr("gain", 2.0, indices=[1])
    assert env.get_attr("gain") == [0.0, 2.0, 0.0]
    with pytest.raises(ValueError, match="'tag' is one value for the whole vector env"):
        env.set_attr("tag", "x", indices=[0])
    env.set_attr("tag", "x")
    assert env.get_attr("tag", [2]) == ["x"]
    with pytest.raises(AttributeError, match="'states' is computed"):
        env.set_attr("states", 0.0, indices=[0])


def test_env_method_splits_per_env_results():
    env = SB3VecEnv(HOVER, num_envs=N, seed=5)
    env.reset()
    twin = native()
    twin.reset(seed=5)
    references = env.env_method("reference", indices=[1, 2])
    for i, reference in zip([1, 2], references, strict=True):
        for key, value in twin.unwrapped.reference().items():
            np.testing.assert_array_equal(reference[key], value[i])
    volts = np.linspace(5.0, 9.0, N * 4).reshape(N, 4)
    actions = env.env_method("voltage_to_action", volts, indices=0)
    np.testing.assert_array_equal(actions[0], twin.unwrapped.voltage_to_action(volts)[0])
    with pytest.raises(AttributeError, match="no method 'fly'"):
        env.env_method("fly")


def test_env_is_wrapped_looks_through_the_vector_wrappers():
    base = SB3VecEnv(HOVER, num_envs=N)
    assert base.env_is_wrapped(Monitor) == [False] * N  # single-env wrappers cannot wrap the batch
    wrapped = SB3VecEnv(vw.TransformReward(native(), lambda r: 2.0 * r))
    assert wrapped.env_is_wrapped(vw.TransformReward, indices=[0, 2]) == [True, True]
    assert wrapped.env_is_wrapped(vw.ClipReward) == [False] * N


def test_wrapped_chain_steps_with_the_wrapper_applied():
    env = SB3VecEnv(vw.TransformReward(native(), lambda r: 2.0 * r), seed=1)
    twin = native()
    env.reset()
    twin.reset(seed=1)
    action = np.zeros((N, 4), dtype=np.float32)
    _, reward, _, _ = env.step(action)
    np.testing.assert_allclose(reward, 2.0 * twin.step(action)[1], rtol=1e-6)


def test_only_same_step_autoreset_is_taken():
    with pytest.raises(ValueError, match=r"autoreset_mode must be AutoresetMode\.SAME_STEP for SB3"):
        SB3VecEnv(HOVER, num_envs=2, autoreset_mode=AutoresetMode.NEXT_STEP)


def test_reset_infos_are_each_envs_reset_info():
    env = SB3VecEnv(HOVER, num_envs=N, seed=3)
    env.reset()
    _, info = native().reset(seed=3)
    assert len(env.reset_infos) == N
    for i, reset_info in enumerate(env.reset_infos):
        assert reset_info["position_error"] == info["position_error"][i]


def test_frame_stack_after_reset_and_across_an_autoreset():
    n_stack, steps = 3, 5
    env = VecFrameStack(SB3VecEnv(HOVER, num_envs=2, seed=4, episode_seconds=0.05), n_stack=n_stack)
    twin = native(num_envs=2, episode_seconds=0.05)
    obs = env.reset()
    raw, _ = twin.reset(seed=4)
    d = raw.shape[1]
    assert obs.shape == (2, n_stack * d)
    assert not obs[:, : (n_stack - 1) * d].any()  # the older frames are zeros after a reset
    np.testing.assert_array_equal(obs[:, -d:], raw)
    history = [np.zeros_like(raw)] * (n_stack - 1) + [raw]
    for t in range(steps):  # the episodes end at step 5
        action = np.full((2, 4), 0.05 * t, dtype=np.float32)
        obs, _, done, infos = env.step(action)
        raw, _, terminated, truncated, info = twin.step(action)
        np.testing.assert_array_equal(done, terminated | truncated)
        if t < steps - 1:
            history.append(raw)
            np.testing.assert_array_equal(obs, np.concatenate(history[-n_stack:], axis=1))
    assert done.all()
    # After the autoreset: the new episode's first observation behind zeros, and the
    # finished episode's frames in terminal_observation.
    assert not obs[:, : (n_stack - 1) * d].any()
    np.testing.assert_array_equal(obs[:, -d:], raw)
    for i in range(2):
        expected = np.concatenate([h[i] for h in history[-(n_stack - 1) :]] + [info["final_obs"][i]])
        np.testing.assert_array_equal(infos[i]["terminal_observation"], expected)


@pytest.mark.slow
def test_vec_video_recorder_writes_a_video(tmp_path):
    import imageio_ffmpeg

    env = SB3VecEnv(HOVER, num_envs=2, seed=0, render_mode="rgb_array", render_size=32)
    env = VecVideoRecorder(env, str(tmp_path), record_video_trigger=lambda step: step == 0, video_length=4)
    env.reset()
    for _ in range(6):
        env.step(np.zeros((2, 4), dtype=np.float32))
    env.close()
    videos = list(tmp_path.glob("*.mp4"))
    assert len(videos) == 1
    reader = imageio_ffmpeg.read_frames(str(videos[0]))
    meta = next(reader)
    # The reset frame and one per step until more than video_length: 5; two envs, tiled 2 x 1.
    assert meta["size"] == (32, 64) and sum(1 for _ in reader) == 5
