"""Reliability: asynchronous autoresets, rejected calls, reward caps and a bounded fuzz.

* A vector env whose envs end their episodes on different steps reproduces, env by
  env and bit for bit, single envs seeded s + i, with observation noise, severe wind
  and domain randomization on (every random stream is drawn per env).
* A rejected call (bad action, bad seed, step after the end) leaves every state as
  it was: the next valid steps equal those of a twin that never saw the call.
* No step that does not terminate scores below -crash weight, and every step
  survived scores above every crash step, under random and adversarial actions.
* Fuzz: every id and vehicle preset with everything hard at once (scripts/fuzz.py
  runs the same checks for longer).

All random cases are seeded with fixed numbers, so a failure replays exactly.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import multirotor_gym  # noqa: F401
from multirotor_gym.envs import ENV_IDS
from multirotor_gym.vehicles import list_vehicles
from multirotor_gym.wrappers import CTBRAction, RotorSpeedAction, VectorCTBRAction, VectorRotorSpeedAction

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "scripts"))
import fuzz

IDS = list(ENV_IDS)
HARD = dict(randomize=True, obs_noise=0.05, wind="severe")


def make_vec(env_id, num_envs, **kwargs):
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)


def _mixed_actions(step, n_rotors, rng):
    """One row per env, each env its own style, so that episodes end on different steps:
    small random (survives or truncates), motors off (falls), full throttle (climbs out),
    rotor halves alternating (tumbles)."""
    a = np.empty((4, n_rotors))
    a[0] = rng.uniform(-0.3, 0.3, n_rotors)
    a[1] = -1.0
    a[2] = 1.0
    a[3] = np.where(np.arange(n_rotors) % 2 == (step // 7) % 2, 1.0, -1.0)
    return a.astype(np.float32)


# --------------------------------------------------------------------------- asynchronous autoreset


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
def test_vector_env_matches_single_envs_under_asynchronous_autoresets(env_id):
    n, seed, steps = 4, 10, 600
    kwargs = dict(HARD, episode_seconds=2.0)
    venv = make_vec(env_id, n, **kwargs)
    singles = [gym.make(env_id, **kwargs).unwrapped for _ in range(n)]
    vobs, _ = venv.reset(seed=seed)
    np.testing.assert_array_equal(vobs, np.array([e.reset(seed=seed + i)[0] for i, e in enumerate(singles)]))
    rng = np.random.default_rng(0)
    n_rotors = venv.single_action_space.shape[0]
    ends = np.zeros((steps, n), dtype=bool)
    for t in range(steps):
        actions = _mixed_actions(t, n_rotors, rng)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(actions)
        for i, env in enumerate(singles):
            obs, rew, term, trunc, info = env.step(actions[i])
            assert (rew, term, trunc) == (vrew[i], vterm[i], vtrunc[i]), (t, i)
            if term or trunc:
                ends[t, i] = True
                np.testing.assert_array_equal(vinfo["final_obs"][i], obs, err_msg=f"final obs, step {t}, env {i}")
                assert vinfo["final_info"]["termination"][i] == info["termination"]
                obs, _ = env.reset()
            np.testing.assert_array_equal(vobs[i], obs, err_msg=f"step {t}, env {i}")
            np.testing.assert_array_equal(venv.unwrapped.batch.sim.state[i], env.batch.sim.state[0])
    # The case is asynchronous: several resets per env, on steps where other envs go on.
    assert ends.sum(axis=0).min() >= 2, ends.sum(axis=0)
    partial = ends.any(axis=1) & ~ends.all(axis=1)
    assert partial.sum() >= 4 and not ends.all(axis=1).any()


@pytest.mark.slow
def test_vector_ctbr_matches_single_ctbr_under_asynchronous_autoresets():
    """The CTBR rate integral restarts per env at its own autoreset."""
    n, seed = 4, 3
    kwargs = dict(HARD, episode_seconds=1.5)
    venv = VectorCTBRAction(make_vec("multirotor_gym/Hover-v0", n, **kwargs))
    singles = [CTBRAction(gym.make("multirotor_gym/Hover-v0", **kwargs)) for _ in range(n)]
    venv.reset(seed=seed)
    for i, e in enumerate(singles):
        e.reset(seed=seed + i)
    rng = np.random.default_rng(1)
    ends = np.zeros((450, n), dtype=bool)
    for t in range(450):
        a = np.empty((n, 4), dtype=np.float32)
        a[0] = rng.uniform(-0.2, 0.2, 4)
        a[1] = [-1.0, 0.0, 0.0, 0.0]  # no thrust: falls
        a[2] = [1.0, 0.3, 0.0, 0.0]  # full thrust, rolling
        a[3] = [0.0, 1.0, -1.0, 1.0]  # tumbling
        vobs, vrew, _vterm, _vtrunc, _ = venv.step(a)
        for i, e in enumerate(singles):
            obs, rew, term, trunc, _ = e.step(a[i])
            assert rew == vrew[i]
            if term or trunc:
                ends[t, i] = True
                obs, _ = e.reset()
            np.testing.assert_array_equal(vobs[i], obs, err_msg=f"step {t}, env {i}")
            np.testing.assert_array_equal(venv.rate_integral[i], e.rate_integral)
    assert ends.sum(axis=0).min() >= 2 and (ends.any(axis=1) & ~ends.all(axis=1)).sum() >= 4, np.argwhere(ends)


# --------------------------------------------------------------------------- rejected calls


def _build(kind, seed=5):
    """(env, step-able action width, is_vector) of a kind, reset with ``seed``."""
    env_id = "multirotor_gym/WindHover-v0"
    kwargs = dict(randomize=True, obs_noise=0.05)
    if kind.startswith("vector"):
        venv = make_vec(env_id, 3, **kwargs)
        env = {"vector": lambda e: e, "vector_rotor_speed": VectorRotorSpeedAction, "vector_ctbr": VectorCTBRAction}[
            kind
        ](venv)
    else:
        base = gym.make(env_id, **kwargs)
        env = {"single": lambda e: e, "rotor_speed": RotorSpeedAction, "ctbr": CTBRAction}[kind](base)
    env.reset(seed=seed)
    vector = kind.startswith("vector")
    width = 4
    return env, width, vector


def _valid_actions(vector, width, count, seed):
    rng = np.random.default_rng(seed)
    shape = (count, 3, width) if vector else (count, width)
    return rng.uniform(-0.3, 0.3, shape).astype(np.float32)


def _run(env, actions):
    out = []
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        out.append((np.array(obs, copy=True), np.array(reward, copy=True), np.array(terminated), np.array(truncated)))
    return out


def _state(env):
    """Everything a rejected call could change: physics, rewards' memory, streams, wrapper state."""
    batch = env.unwrapped.batch
    rand = batch.sim.random
    state = {
        "x": batch.sim.state.copy(),
        "t": batch.sim.time.copy(),
        "prev": batch.prev_action.copy(),
        "steps": batch.steps.copy(),
        "integral": batch.integral.copy(),
        "rng": [(s["state"]["state"], buffer.tobytes(), pos) for s, buffer, pos in rand.snapshot(range(rand.num_envs))],
    }
    inner = env
    while inner is not env.unwrapped:
        if isinstance(inner, (CTBRAction, VectorCTBRAction)):
            state["ctbr_integral"] = inner.rate_integral
        inner = inner.env
    return state


def _assert_same_state(a, b):
    assert a.keys() == b.keys()
    for key in a:
        np.testing.assert_array_equal(np.asarray(a[key]), np.asarray(b[key]), err_msg=key)


def _assert_twins_agree(env, twin, vector, width, count, seed):
    """The next ``count`` valid steps of ``env`` and ``twin`` are identical, field by field."""
    actions = _valid_actions(vector, width, count, seed)
    for a, b in zip(_run(env, actions), _run(twin, actions)):
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)


KINDS = ["single", "rotor_speed", "ctbr", "vector", "vector_rotor_speed", "vector_ctbr"]


def _bad_actions(vector, width):
    good = np.zeros((3, width) if vector else width, dtype=np.float32)
    nan, inf = good.copy(), good.copy()
    nan.flat[1] = np.nan
    inf.flat[-1] = -np.inf
    wrong = (
        [np.zeros((3, width + 1)), np.zeros((2, width)), np.zeros(width)]
        if vector
        else [np.zeros(width + 1), np.zeros((1, width)), np.zeros((2, width // 2))]
    )
    return [
        (nan, "NaN or inf"),
        (inf, "NaN or inf"),
        (good.astype(str), "real numeric array"),
        (good.astype(bool), "real numeric array"),
        ([[0.0], [0.0, 1.0]], "real numeric array"),
        (None, "real numeric array"),
    ] + [(w, "must have shape") for w in wrong]


@pytest.mark.parametrize("kind", KINDS)
def test_rejected_actions_change_nothing(kind):
    """Each bad action raises ValueError naming the action (not an internal array such as
    rotor_speed), and the following valid steps equal those of a twin that never saw it."""
    env, width, vector = _build(kind)
    twin, _, _ = _build(kind)
    warm = _valid_actions(vector, width, 30, 0)  # mid-episode: non-zero CTBR integral, filters running
    np.testing.assert_array_equal(np.array([r[0] for r in _run(env, warm)]), np.array([r[0] for r in _run(twin, warm)]))
    before = _state(env)
    if "ctbr" in kind:
        assert np.abs(before["ctbr_integral"]).max() > 1e-4  # the integral is in play
    for action, message in _bad_actions(vector, width):
        with pytest.raises(ValueError, match=message) as excinfo:
            env.step(action)
        text = str(excinfo.value)
        assert "action" in text and "rotor_speed" not in text, text
        if kind not in ("single", "vector"):
            assert text.startswith(type(env).__name__), text  # the wrapper names its own action
        _assert_same_state(_state(env), before)
    _assert_twins_agree(env, twin, vector, width, 40, 1)


@pytest.mark.parametrize("kind", ["single", "rotor_speed", "ctbr"])
def test_step_after_the_episode_end_is_rejected_without_changes(kind):
    """The env itself rejects the call (reset needed): the wrapper must not have committed."""
    env, _width, _ = _build(kind)
    action = np.array([1.0, 0.5, -0.5, 0.2], dtype=np.float32)  # climbs and tilts: ends the episode
    for _ in range(2000):
        *_, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    assert terminated or truncated
    before = _state(env)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(action)
    _assert_same_state(_state(env), before)


BAD_SEEDS = [
    ([7, -1, 9], "seed\\[1\\] must be an integer >= 0"),
    ([7, 1.5, 9], "seed\\[1\\] must be an integer"),
    ([7, True, 9], "seed\\[1\\] must be an integer"),
    ([7, "8", 9], "seed\\[1\\] must be an integer"),
    ([7, 8], "seed list must have 3 entries"),
    (-1, "seed must be an integer >= 0"),
    ("abc", "seed must be an integer"),
    (2.5, "seed must be an integer"),
    (True, "seed must be an integer"),
]


@pytest.mark.parametrize("seed, message", BAD_SEEDS)
def test_rejected_vector_reset_seed_changes_nothing(seed, message):
    """All seeds are checked before any env is reseeded (env 0 of [7, -1, 9] included)."""
    env, width, vector = _build("vector_ctbr")
    twin, _, _ = _build("vector_ctbr")
    warm = _valid_actions(vector, width, 10, 2)
    _run(env, warm), _run(twin, warm)
    before = _state(env)
    with pytest.raises(ValueError, match=message):
        env.reset(seed=seed)
    _assert_same_state(_state(env), before)
    _assert_twins_agree(env, twin, vector, width, 20, 3)
    # A valid list with None entries is accepted and reseeds as given.
    env.reset(seed=[7, None, 9])
    np.testing.assert_array_equal(
        env.unwrapped.batch.sim.state[[0, 2]],
        _build("vector_ctbr", seed=[7, 8, 9])[0].unwrapped.batch.sim.state[[0, 2]],
    )


def test_rejected_single_reset_seed_changes_nothing():
    env, width, vector = _build("ctbr")
    twin, _, _ = _build("ctbr")
    warm = _valid_actions(vector, width, 10, 2)
    _run(env, warm), _run(twin, warm)
    before = _state(env)
    for seed in (-1, 1.5, "abc"):
        with pytest.raises(gym.error.Error):  # Gymnasium's own seed check
            env.reset(seed=seed)
        _assert_same_state(_state(env), before)
    _assert_twins_agree(env, twin, vector, width, 20, 3)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(rate_max=0.0), r"rate_max must be .*\(0, 100\] rad/s"),
        (dict(rate_max=(1.0, 2.0)), "rate_max must be"),
        (dict(rate_gain=float("nan")), r"rate_gain must be .*\[0, 1000\]"),
        (dict(rate_integral_gain="x"), "rate_integral_gain must be"),
    ],
)
def test_ctbr_gains_are_validated(kwargs, message):
    with pytest.raises(ValueError, match=message):
        CTBRAction(gym.make("multirotor_gym/Hover-v0"), **kwargs)


# --------------------------------------------------------------------------- reward caps


@pytest.mark.parametrize("env_id", IDS)
def test_no_surviving_step_scores_below_a_crash(env_id):
    """Random and adversarial actions (bang-bang, alternating rotors, +-1 saturations,
    +-1e6) in severe wind with randomization and noise, two airframes: no step that does
    not terminate scores below -crash weight, and each scores above every crash step.
    ForwardFlight's alive bonus outweighs every penalty of a step survived, so that
    ending the episode (-crash, then nothing) never beats flying on, whatever the
    discount: there no step survived scores below 0."""
    stats = fuzz.Stats()
    for k, vehicle in enumerate(("quad_x", "hex")):
        stats.add(fuzz.fuzz_vector(env_id, vehicle, 300, seed=k))
    assert not stats.exceptions, stats.exceptions
    assert stats.crashes >= 10 and stats.steps > 10000, stats.line()  # the adversaries did crash
    assert stats.below_crash == 0, stats.line()
    assert stats.min_surviving > -stats.crash_weight, stats.line()
    assert stats.min_surviving > stats.max_crash, stats.line()
    if env_id == "multirotor_gym/ForwardFlight-v0":
        assert stats.min_surviving >= 0.0, stats.line()
        assert stats.max_crash < 0.0, stats.line()


def test_forward_flight_alive_bonus_follows_the_weights():
    """The alive bonus is derived from the weights: at the defaults 7.2, above the hand sum
    of the capped penalties (0.5 x 10 airspeed + 0.1 x 2 attitude + 0.5 x 2 heading + 0.1 x 5
    rate + 0.1 x 4 smoothness + 0.01 x 5 energy = 7.15); with heavier penalties it grows so
    that fuzzed steps survived still score >= 0; an "alive" the user sets is kept."""
    weights = gym.make("multirotor_gym/ForwardFlight-v0").unwrapped.batch.weights
    assert weights["alive"] == pytest.approx(7.2) and weights["alive"] > 7.15
    heavy = {"airspeed": 2.0, "rate": 0.5, "smoothness": 1.0}
    stats = fuzz.fuzz_vector("multirotor_gym/ForwardFlight-v0", "quad_x", 200, seed=3, reward_weights=heavy)
    assert not stats.exceptions, stats.exceptions
    assert stats.crashes >= 5 and stats.min_surviving >= 0.0, stats.line()
    kept = gym.make("multirotor_gym/ForwardFlight-v0", reward_weights={**heavy, "alive": 1.0}).unwrapped.batch
    assert kept.weights["alive"] == 1.0


def test_forward_flight_airspeed_penalty_is_capped():
    """A 40 m/s air-velocity error costs what a 10 m/s one does (0.5 * 10), not 0.5 * 40."""
    env = gym.make("multirotor_gym/ForwardFlight-v0").unwrapped
    env.reset(seed=0)
    task = env.batch.task
    costs = []
    for speed in (4.0, 40.0):  # body-x speed, the nose along the command: error |speed - V_cmd| ...
        env.reset(seed=0)
        env.batch.sim.state[0, 3:6] = [speed, 0.0, 0.0]
        env.batch.sim.update_derived()
        _, reward, terminated, _, info = env.step(np.zeros(4, dtype=np.float32))
        assert not terminated
        error = np.linalg.norm(task.air_velocity_error()[0])
        costs.append((error, info["reward_airspeed"]))
        assert reward > -env.batch.weights["crash"]
    (small, small_cost), (large, large_cost) = costs
    assert small < 10.0 < large
    assert small_cost == pytest.approx(-0.5 * small)
    assert large_cost == pytest.approx(-0.5 * 10.0)


def test_waypoint_progress_loss_is_capped_per_step():
    """At 10 Hz, flying away from the course at 20 m/s loses 2 m per step: the progress
    term charges 0.5 m (-5), not 2 m (-20); at 100 Hz the same flight is charged in full."""
    for control_hz, expected in ((10.0, -5.0), (100.0, None)):
        env = gym.make("multirotor_gym/Waypoint-v0", control_hz=control_hz).unwrapped
        env.reset(seed=0)
        task, sim = env.batch.task, env.batch.sim
        away = -task.position_error()[0] / np.linalg.norm(task.position_error()[0])
        sim.state[0, 3:6] = 20.0 * (sim.rotation[0].T @ away)  # body velocity of 20 m/s away from the waypoint
        sim.update_derived()
        before = task.course_left.copy()
        _, reward, terminated, _, info = env.step(np.zeros(4, dtype=np.float32))
        lost = float(task.course_left[0] - before[0])
        assert not terminated and lost > 0.15
        if expected is None:
            assert info["reward_progress"] == pytest.approx(-10.0 * lost)
        else:
            assert lost > 1.0 and info["reward_progress"] == pytest.approx(expected)
        assert reward > -env.batch.weights["crash"]


def test_waypoint_approach_loss_is_capped_per_step():
    """0.4 m from the waypoint, flying away at 20 m/s: the approach potential exp(-d / 0.5 m)
    falls by more than 0.25 in a 10 Hz step and is charged 0.25 (-5); in a 100 Hz step it
    falls by less and is charged in full (-20 x the fall)."""
    for control_hz, capped in ((10.0, True), (100.0, False)):
        env = gym.make("multirotor_gym/Waypoint-v0", control_hz=control_hz).unwrapped
        env.reset(seed=0)
        task, sim = env.batch.task, env.batch.sim
        sim.state[0, 0:3] = task.target[0] + [0.4, 0.0, 0.0]
        sim.state[0, 3:6] = 0.0
        sim.update_derived()
        env.step(np.zeros(4, dtype=np.float32))  # the potential now is that of this position
        d0 = np.linalg.norm(task.position_error()[0])
        sim.state[0, 3:6] = sim.rotation[0].T @ [20.0, 0.0, 0.0]  # 20 m/s away from the waypoint
        sim.update_derived()
        _, reward, terminated, _, info = env.step(np.zeros(4, dtype=np.float32))
        fall = np.exp(-d0 / 0.5) - np.exp(-np.linalg.norm(task.position_error()[0]) / 0.5)
        assert not terminated and task.current[0] == 0
        if capped:
            assert fall > 0.25 and info["reward_approach"] == pytest.approx(-5.0)
        else:
            assert 0.0 < fall < 0.25 and info["reward_approach"] == pytest.approx(-20.0 * fall)
        assert reward > -env.batch.weights["crash"]


# --------------------------------------------------------------------------- bounded fuzz


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
def test_fuzz_every_vehicle_everything_hard(env_id):
    """~3 s per id: every preset, the two configurations of scripts/fuzz.py alternating,
    every action mode; no exception, observations finite and inside the space, rewards finite."""
    stats = fuzz.Stats()
    configs = list(fuzz.CONFIGS.values())
    for k, vehicle in enumerate(list_vehicles()):
        stats.add(fuzz.fuzz_vector(env_id, vehicle, 120, seed=100 + k, envs_per_mode=1, **configs[k % 2]))
        stats.add(fuzz.fuzz_single(env_id, vehicle, 50, seed=200 + k, **configs[(k + 1) % 2]))
    assert not stats.exceptions, "\n".join(stats.exceptions)
    assert stats.nonfinite_obs == 0 and stats.out_of_space == 0 and stats.nonfinite_reward == 0, stats.line()
    assert stats.crashes > 0 and math.isfinite(stats.min_surviving), stats.line()


def test_sb3_adapter_rejects_bad_actions_and_seeds_without_changes():
    """SB3VecEnv passes actions it cannot cast faithfully (bools, strings, ragged) to the
    env's check instead of casting them, and checks seeds when given, not at reset."""
    from multirotor_gym.sb3 import SB3VecEnv

    envs = [SB3VecEnv("multirotor_gym/Hover-v0", num_envs=2, seed=4, obs_noise=0.05, wind="moderate") for _ in range(2)]
    for env in envs:
        env.reset()
    env, twin = envs
    for bad, message in (
        (np.ones((2, 4), dtype=bool), "real numeric array"),
        ([["a"] * 4] * 2, "real numeric"),
        ([[0.0], [1.0, 2.0]], "real numeric array"),
        (np.full((2, 4), np.nan), "NaN or inf"),
    ):
        with pytest.raises(ValueError, match=message):
            env.step(bad)
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        env.seed(-1)
    with pytest.raises(ValueError, match="seed must be an integer >= 0"):
        SB3VecEnv("multirotor_gym/Hover-v0", num_envs=2, seed=1.5)
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-0.3, 0.3, (2, 4)).astype(np.float32)
        o1, r1, *_ = env.step(a)
        o2, r2, *_ = twin.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
