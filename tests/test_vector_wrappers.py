"""The native vector env's autoreset modes, its frames, and every Gymnasium vector wrapper on it.

Trajectories are checked against Gymnasium's own `SyncVectorEnv` over single envs
made with the same options and the same autoreset mode: that is the reference
for each mode's semantics, and for the seeding rule (env i of ``reset(seed=s)``
seeded ``s + i``). Episodes end asynchronously: the envs fly different action
styles (one hovers about, one falls, one climbs out, one tumbles) at 20 Hz, so
crashes come on different steps and before the 50-step time limit.

Wrappers are checked against a twin native env seeded alike, stepped with the
raw actions. Not covered, because they do not apply: `HumanRendering` (a
pygame window), `GrayscaleObservation`/`ResizeObservation` (image
observations), `FilterObservation` (Dict/Tuple observations), `JaxToNumpy`/`JaxToTorch` (jax).
"""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.spaces import Box
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.wrappers import vector as vw

import multirotor_gym  # noqa: F401
from multirotor_gym.envs import ENV_IDS

HOVER = "multirotor_gym/Hover-v0"
N = 4
STEPS = 120
# 20 Hz: the crashes of the falling, climbing and tumbling envs come on different steps
# well within a 2.5 s (50-step) episode.
FAST = dict(control_hz=20.0, episode_seconds=2.5)
EPISODE_STEPS = 50
HARD = dict(randomize=True, obs_noise=0.05, wind="severe")
MODES = [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED]


def make(mode=AutoresetMode.SAME_STEP, env_id=HOVER, num_envs=N, **kwargs):
    options = {**FAST, **kwargs}
    return gym.make_vec(
        env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", autoreset_mode=mode, **options
    )


def reference(mode, env_id=HOVER, num_envs=N, **kwargs):
    """Gymnasium's SyncVectorEnv over single envs with the same options and mode."""
    options = {**FAST, **kwargs}
    return SyncVectorEnv([lambda: gym.make(env_id, **options) for _ in range(num_envs)], autoreset_mode=mode)


def mixed_actions(steps, n_rotors, seed=0):
    """(steps, N, n_rotors): env 0 small random, env 1 motors off, env 2 full throttle,
    env 3 rotor halves alternating (tumbles)."""
    rng = np.random.default_rng(seed)
    a = np.empty((steps, N, n_rotors), dtype=np.float32)
    a[:, 0] = rng.uniform(-0.3, 0.3, (steps, n_rotors))
    a[:, 1] = -1.0
    a[:, 2] = 1.0
    t = np.arange(steps)[:, None]
    a[:, 3] = np.where(np.arange(n_rotors) % 2 == (t // 7) % 2, 1.0, -1.0)
    return a


def assert_same_step(ours, theirs, where):
    for k, name in enumerate(("obs", "reward", "terminated", "truncated")):
        np.testing.assert_array_equal(ours[k], theirs[k], err_msg=f"{name}, {where}")
    info, ref = ours[4], theirs[4]
    assert ("final_obs" in info) == ("final_obs" in ref), where
    for key, value in info.items():
        if key.startswith("_") or key in ("final_obs", "final_info"):
            continue
        np.testing.assert_array_equal(value, ref[key], err_msg=f"info[{key!r}], {where}")
    if "final_obs" in ref:
        mask = ref["_final_obs"]
        np.testing.assert_array_equal(info["_final_obs"], mask)
        for i in np.flatnonzero(mask):
            np.testing.assert_array_equal(info["final_obs"][i], ref["final_obs"][i], err_msg=f"final_obs, {where}")
        for key, value in info["final_info"].items():
            np.testing.assert_array_equal(value[mask], ref["final_info"][key][mask], err_msg=f"final_info {key}")


def run_against_reference(mode, env_id=HOVER, steps=STEPS, **kwargs):
    """Step ours and the reference side by side; DISABLED: reset the ended envs with a
    reset_mask (every third time with a seed). Returns the (steps, N) episode ends."""
    ours, theirs = make(mode, env_id, **kwargs), reference(mode, env_id, **kwargs)
    np.testing.assert_array_equal(ours.reset(seed=5)[0], theirs.reset(seed=5)[0])
    actions = mixed_actions(steps, ours.single_action_space.shape[0])
    ends = np.zeros((steps, N), dtype=bool)
    partial_resets = 0
    for t in range(steps):
        result = ours.step(actions[t])
        assert_same_step(result, theirs.step(actions[t]), f"{env_id} {mode}, step {t}")
        ends[t] = result[2] | result[3]
        if mode is AutoresetMode.DISABLED and ends[t].any():
            seed = 100 + t if partial_resets % 3 == 0 else None
            obs, info = ours.reset(seed=seed, options={"reset_mask": ends[t].copy()})
            ref_obs, ref_info = theirs.reset(seed=seed, options={"reset_mask": ends[t].copy()})
            np.testing.assert_array_equal(obs, ref_obs, err_msg=f"partial reset at step {t}")
            for key, value in info.items():  # the single env's info also has "time"
                np.testing.assert_array_equal(value[ends[t]], ref_info[key][ends[t]], err_msg=key)
            partial_resets += 1
    return ends


def assert_asynchronous(ends):
    """Several episode ends per env, on steps where other envs go on."""
    assert ends.sum(axis=0).min() >= 2, ends.sum(axis=0)
    partial = ends.any(axis=1) & ~ends.all(axis=1)
    assert partial.sum() >= 4 and not ends.all(axis=1).any(), np.argwhere(ends)


# --------------------------------------------------------------------------- autoreset modes


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.value)
def test_each_mode_matches_gymnasiums_sync_vector_env_of_single_envs(mode):
    assert_asynchronous(run_against_reference(mode, **HARD))


@pytest.mark.slow
@pytest.mark.parametrize("mode", [AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED], ids=lambda m: m.value)
@pytest.mark.parametrize("env_id", [i for i in ENV_IDS if i != HOVER])
def test_each_mode_matches_single_envs_on_every_task(env_id, mode):
    ends = run_against_reference(mode, env_id, **HARD)
    assert ends.sum(axis=0).min() >= 2 and (ends.any(axis=1) & ~ends.all(axis=1)).sum() >= 2


def test_metadata_is_per_instance_and_complete():
    for mode in MODES:
        venv = make(mode, control_hz=50.0)
        assert venv.metadata["autoreset_mode"] is mode
        assert venv.metadata["render_fps"] == 50
        assert venv.metadata["render_modes"] == ["rgb_array"]
    assert make(control_hz=25.0).metadata["render_fps"] == 25
    assert make("NextStep").metadata["autoreset_mode"] is AutoresetMode.NEXT_STEP  # the value is accepted
    default = gym.make_vec(HOVER, num_envs=2, vectorization_mode="vector_entry_point")
    assert default.metadata["autoreset_mode"] is AutoresetMode.SAME_STEP  # the default stays


def test_next_step_ignores_the_action_of_an_env_being_reset():
    a, b = make(AutoresetMode.NEXT_STEP), make(AutoresetMode.NEXT_STEP)
    a.reset(seed=3)
    b.reset(seed=3)
    actions = mixed_actions(STEPS, 4)
    for t in range(STEPS):
        done = a.step(actions[t])[2:4]
        b.step(actions[t])
        if (done[0] | done[1]).any() and not (done[0] | done[1]).all():
            break
    pending = done[0] | done[1]
    other = actions[t + 1].copy()
    other[pending] = -other[pending] + 0.5
    ours, twin = a.step(actions[t + 1]), b.step(other)
    for x, y in zip(ours[:4], twin[:4], strict=True):
        np.testing.assert_array_equal(x, y)
    obs, reward, terminated, truncated, info = ours
    assert (reward[pending] == 0.0).all() and not terminated[pending].any() and not truncated[pending].any()
    assert "final_obs" not in info and (info["termination"][pending] == "").all()
    # The reset envs start a new episode: their observed previous action is zero.
    layout = a.unwrapped.batch.observation_layout
    assert not obs[pending][:, layout.slice("previous_action")].any()
    assert obs[~pending][:, layout.slice("previous_action")].any()


def test_disabled_mode_asks_for_a_reset_and_a_rejected_step_changes_nothing():
    venv = make(AutoresetMode.DISABLED)
    venv.reset(seed=0)
    actions = mixed_actions(STEPS, 4)
    for t in range(STEPS):
        ended = np.logical_or(*venv.step(actions[t])[2:4])
        if ended.any():
            break
    states = venv.unwrapped.states
    with pytest.raises(RuntimeError, match=re.escape(f"envs {np.flatnonzero(ended).tolist()} ended") + ".*reset_mask"):
        venv.step(actions[t + 1])
    np.testing.assert_array_equal(venv.unwrapped.states, states)
    obs, _ = venv.reset(options={"reset_mask": ended})
    assert venv.step(actions[t + 1])[0].shape == obs.shape


@pytest.mark.parametrize(
    "mask, message",
    [
        ([True, False, True, False], "bool numpy array of shape \\(4,\\), got list"),
        (np.ones(3, dtype=bool), "shape \\(4,\\), got bool array of shape \\(3,\\)"),
        (np.ones(4, dtype=int), "got int64 array"),
        (np.zeros(4, dtype=bool), "at least one env"),
    ],
)
def test_bad_reset_masks_are_named(mask, message):
    venv = make(AutoresetMode.DISABLED)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=r"options\['reset_mask'\] must " + ".*" + message):
        venv.reset(options={"reset_mask": mask})


def test_bad_vector_options_are_named():
    with pytest.raises(ValueError, match=r"autoreset_mode must be a gymnasium\.vector\.AutoresetMode.*got 'next'"):
        make("next")
    with pytest.raises(ValueError, match="render_size must be an integer in \\[16, 4096\\]"):
        make(render_mode="rgb_array", render_size=8)
    with pytest.raises(ValueError, match="camera must be one of \\['chase', 'fixed'\\]"):
        make(camera="top")
    with pytest.raises(RuntimeError, match="reset\\(\\) without a reset_mask first"):
        make().reset(options={"reset_mask": np.ones(N, dtype=bool)})


def test_a_partial_reset_reseeds_only_the_masked_envs():
    venv = make(AutoresetMode.DISABLED, **HARD)
    first, _ = venv.reset(seed=1)
    mask = np.array([False, True, False, True])
    obs, _ = venv.reset(seed=40, options={"reset_mask": mask})
    np.testing.assert_array_equal(obs[~mask], first[~mask])  # not observed again: no noise drawn
    for i in np.flatnonzero(mask):
        single = gym.make(HOVER, **FAST, **HARD)
        np.testing.assert_array_equal(obs[i], single.reset(seed=40 + int(i))[0])


# --------------------------------------------------------------------------- frames


def test_render_gives_one_frame_per_env():
    venv = make(num_envs=3, render_mode="rgb_array", render_size=32)
    venv.reset(seed=0)
    frames = venv.render()
    assert isinstance(frames, tuple) and len(frames) == 3
    assert all(f.shape == (32, 32, 3) and f.dtype == np.uint8 for f in frames)
    assert not np.array_equal(frames[0], frames[1])  # each env is drawn in its own state
    with pytest.warns(UserWarning, match="render_mode"):
        assert make().render() is None


@pytest.mark.slow
@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP], ids=lambda m: m.value)
def test_frames_are_those_of_single_envs_across_an_autoreset(mode):
    kwargs = dict(render_mode="rgb_array", render_size=48, control_hz=100.0, episode_seconds=0.03)
    ours, theirs = make(mode, num_envs=2, **kwargs), reference(mode, num_envs=2, **kwargs)
    ours.reset(seed=2)
    theirs.reset(seed=2)
    for t in range(5):  # the episodes end at step 3
        action = np.full((2, 4), 0.1 * t, dtype=np.float32)
        ours.step(action)
        theirs.step(action)
        for i, (frame, ref) in enumerate(zip(ours.render(), theirs.render(), strict=True)):
            np.testing.assert_array_equal(frame, ref, err_msg=f"step {t}, env {i}")


# --------------------------------------------------------------------------- wrappers


def rollout(env, mode, steps=STEPS, seed=7, actions=None):
    """(observations, rewards, dones, infos) of ``env`` from reset(seed) under the mixed actions."""
    actions = mixed_actions(steps, 4) if actions is None else actions
    obs, info = env.reset(seed=seed)
    out = {"obs": [obs], "reward": [], "terminated": [], "truncated": [], "info": [info]}
    for t in range(steps):
        obs, reward, terminated, truncated, info = env.step(actions[t])
        for key, value in zip(out, (obs, reward, terminated, truncated, info), strict=True):
            out[key].append(value)
    return out


def twin(mode, steps=STEPS, actions=None):
    return rollout(make(mode), mode, steps, actions=actions)


def test_normalize_observation_keeps_the_statistics_of_every_observation():
    env = vw.NormalizeObservation(make(AutoresetMode.NEXT_STEP))
    out, raw = rollout(env, AutoresetMode.NEXT_STEP), twin(AutoresetMode.NEXT_STEP)
    seen = np.concatenate(raw["obs"])  # every batch, the reset observations included
    rms = env.obs_rms
    assert rms.count == pytest.approx(len(seen), abs=1e-3)
    np.testing.assert_allclose(rms.mean, seen.mean(axis=0), rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(rms.var, seen.var(axis=0), rtol=1e-3, atol=1e-6)
    expected = (raw["obs"][-1] - rms.mean) / np.sqrt(rms.var + env.epsilon)
    np.testing.assert_allclose(out["obs"][-1], expected, rtol=1e-4, atol=1e-4)
    with pytest.raises(ValueError, match="NEXT_STEP"):
        vw.NormalizeObservation(make(AutoresetMode.SAME_STEP))


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP], ids=lambda m: m.value)
def test_normalize_reward_scales_every_env_alike_and_skips_autoreset_steps(mode):
    env = vw.NormalizeReward(make(mode), gamma=0.9)
    out, raw = rollout(env, mode), twin(mode)
    reward, wrapped = np.array(raw["reward"]), np.array(out["reward"])
    scale = 1.0 / np.sqrt(env.return_rms.var + env.epsilon)
    np.testing.assert_allclose(wrapped[-1], reward[-1] * scale, rtol=1e-6)
    done = np.array(raw["terminated"]) | np.array(raw["truncated"])
    # NEXT_STEP: the step after an episode end belongs to no episode.
    autoreset = np.vstack([np.zeros((1, N), bool), done[:-1]]) if mode is AutoresetMode.NEXT_STEP else 0 * done
    assert done.sum() >= 8
    assert env.return_rms.count == pytest.approx(1e-4 + done.size - autoreset.sum())


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP], ids=lambda m: m.value)
def test_record_episode_statistics_reports_each_episode(mode):
    env = vw.RecordEpisodeStatistics(make(mode))
    out, raw = rollout(env, mode), twin(mode)
    returns, lengths, previous_done = np.zeros(N), np.zeros(N, dtype=int), np.zeros(N, dtype=bool)
    episodes = 0
    for t, info in enumerate(out["info"][1:]):
        done = raw["terminated"][t] | raw["truncated"][t]
        live = ~previous_done if mode is AutoresetMode.NEXT_STEP else np.ones(N, dtype=bool)
        returns[live] += raw["reward"][t][live]
        lengths[live] += 1
        assert ("episode" in info) == done.any()
        for i in np.flatnonzero(done):
            assert info["_episode"][i] and info["episode"]["l"][i] == lengths[i]
            assert info["episode"]["r"][i] == pytest.approx(returns[i], rel=1e-12)
            if raw["truncated"][t][i]:
                assert lengths[i] == EPISODE_STEPS
            episodes += 1
        returns[done], lengths[done], previous_done = 0.0, 0, done
    assert episodes == len(env.return_queue) >= 8


def test_dict_info_to_list_gives_each_env_its_info():
    mode = AutoresetMode.SAME_STEP
    out, raw = rollout(vw.DictInfoToList(make(mode)), mode), twin(mode)
    finals = 0
    for listed, info in zip(out["info"], raw["info"], strict=True):
        assert isinstance(listed, list) and len(listed) == N
        for i, env_info in enumerate(listed):
            assert env_info["position_error"] == info["position_error"][i]
            assert ("final_info" in env_info) == ("final_obs" in info and bool(info["_final_obs"][i]))
            if "final_info" in env_info:
                np.testing.assert_array_equal(env_info["final_obs"], info["final_obs"][i])
                assert env_info["final_info"]["termination"] == info["final_info"]["termination"][i]
                finals += 1
    assert finals >= 8


# Gymnasium's own warnings on the spaces it builds (float64 bounds cast to float32, a
# transformed space that is not the batched single space).
GYMNASIUM_SPACE_WARNINGS = "ignore:.*(precision lowered|overflow encountered|observation space and the batched)"


@pytest.mark.filterwarnings(GYMNASIUM_SPACE_WARNINGS)
def test_observation_transforms():
    mode = AutoresetMode.NEXT_STEP
    raw = twin(mode)
    obs = np.array(raw["obs"])
    space = make(mode).single_observation_space
    d = space.shape[0]

    out = rollout(vw.FlattenObservation(make(mode)), mode)
    np.testing.assert_array_equal(np.array(out["obs"]), obs)  # already flat

    env = vw.DtypeObservation(make(mode), np.float64)
    out = rollout(env, mode)
    assert env.observation_space.dtype == np.float64 and out["obs"][-1].dtype == np.float64
    np.testing.assert_array_equal(np.array(out["obs"]), obs.astype(np.float64))

    env = vw.TransformObservation(make(mode), lambda o: o[:, :3], observation_space=Box(-40, 40, (N, 3), np.float32))
    out = rollout(env, mode)
    assert out["obs"][-1].shape == (N, 3)
    np.testing.assert_array_equal(np.array(out["obs"]), obs[..., :3])

    env = vw.ReshapeObservation(make(mode), (d, 1))
    out = rollout(env, mode)
    assert env.observation_space.shape == (N, d, 1)
    np.testing.assert_array_equal(np.array(out["obs"])[..., 0], obs)

    env = vw.RescaleObservation(make(mode), min_obs=-1.0, max_obs=1.0)
    out = rollout(env, mode)
    scaled = np.array(out["obs"])
    assert scaled.min() >= -1.0 and scaled.max() <= 1.0
    expected = -1.0 + 2.0 * (obs - space.low) / (space.high - space.low)
    np.testing.assert_allclose(scaled, expected, atol=1e-6)


@pytest.mark.filterwarnings(GYMNASIUM_SPACE_WARNINGS)
def test_observation_wrappers_take_next_step_and_disabled_and_refuse_same_step():
    # (NormalizeObservation takes NEXT_STEP alone: see its own test.)
    wrappers = [
        vw.FlattenObservation,
        lambda e: vw.DtypeObservation(e, np.float64),
        lambda e: vw.ReshapeObservation(e, (26, 1)),
        lambda e: vw.RescaleObservation(e, -1.0, 1.0),
        lambda e: vw.TransformObservation(e, lambda o: o),
    ]
    for wrap in wrappers:
        for mode in (AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED):
            obs, _ = wrap(make(mode, num_envs=2)).reset(seed=0)
            assert obs.shape[0] == 2
        with pytest.raises(ValueError, match="NEXT_STEP"):
            wrap(make(AutoresetMode.SAME_STEP, num_envs=2))


class SeenActions(gym.vector.VectorWrapper):
    """Keeps the actions that reach the env."""

    def __init__(self, env):
        super().__init__(env)
        self.seen = []

    def step(self, actions):
        self.seen.append(np.array(actions))
        return self.env.step(actions)


@pytest.mark.filterwarnings(GYMNASIUM_SPACE_WARNINGS)
def test_action_transforms():
    mode = AutoresetMode.NEXT_STEP
    actions = mixed_actions(STEPS, 4)

    spy = SeenActions(make(mode))
    env = vw.ClipAction(spy)
    out = rollout(env, mode, actions=3.0 * actions)
    np.testing.assert_array_equal(np.array(spy.seen), np.clip(3.0 * actions, -1.0, 1.0))
    np.testing.assert_array_equal(np.array(out["obs"]), np.array(twin(mode, actions=spy.seen)["obs"]))

    env = vw.RescaleAction(make(mode), min_action=0.0, max_action=1.0)
    out = rollout(env, mode, actions=(actions + 1.0) / 2.0)
    ref = twin(mode, actions=actions)
    np.testing.assert_allclose(np.array(out["obs"]), np.array(ref["obs"]), atol=1e-5)
    np.testing.assert_array_equal(np.array(out["terminated"]), np.array(ref["terminated"]))

    env = vw.TransformAction(make(mode), lambda a: -a, action_space=Box(-1.0, 1.0, (N, 4), np.float32))
    out = rollout(env, mode, actions=-actions)
    np.testing.assert_array_equal(np.array(out["obs"]), np.array(twin(mode, actions=actions)["obs"]))


def test_reward_transforms():
    mode = AutoresetMode.NEXT_STEP
    reward = np.array(twin(mode)["reward"])
    out = rollout(vw.TransformReward(make(mode), lambda r: 2.0 * r), mode)
    np.testing.assert_array_equal(np.array(out["reward"]), 2.0 * reward)
    out = rollout(vw.ClipReward(make(mode), min_reward=-0.5, max_reward=0.5), mode)
    np.testing.assert_array_equal(np.array(out["reward"]), np.clip(reward, -0.5, 0.5))
    assert (np.abs(reward) > 0.5).any()  # the clip bites


def video_frames(path):
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    return meta["size"], sum(1 for _ in reader)


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore:.*autoreset mode is same-step")
@pytest.mark.parametrize(
    "mode, frames",
    # Episode of 5 steps: the reset frame and one per step; same-step autoreset
    # cannot show the last one (the env already shows the next episode).
    [(AutoresetMode.NEXT_STEP, 6), (AutoresetMode.SAME_STEP, 5)],
    ids=["NextStep", "SameStep"],
)
def test_record_video_writes_one_video_per_episode(tmp_path, mode, frames):
    venv = make(mode, num_envs=2, render_mode="rgb_array", render_size=32, control_hz=100.0, episode_seconds=0.05)
    folder = tmp_path / "videos"
    env = vw.RecordVideo(venv, str(folder), episode_trigger=lambda e: e == 0, disable_logger=True)
    env.reset(seed=0)
    for _ in range(7):
        env.step(np.zeros((2, 4), dtype=np.float32))
    env.close()
    videos = sorted(folder.glob("*.mp4"))
    assert [v.name for v in videos] == ["rl-video-episode-0.mp4"]
    assert video_frames(videos[0]) == ((64, 32), frames)  # two envs side by side
