"""The declared layouts (parameter row, observation blocks, reward terms, info keys)
against what the code actually produces, checked from independent quantities."""

import gymnasium as gym
import numpy as np
import pytest

import multirotor_gym  # noqa: F401
from multirotor_gym.envs import ENV_IDS
from multirotor_gym.envs.layout import INFO, KERNEL_TERMS, REWARD_TERMS, markdown
from multirotor_gym.layout import Field, Layout
from multirotor_gym.physics import params as P
from multirotor_gym.physics.params import PARAMETERS, pack_params, param_size, refresh_stale_kernels
from multirotor_gym.vehicles import get_vehicle


def test_layout_offsets_are_contiguous_and_symbols_resolve():
    layout = Layout([Field("a", 2), Field("b", "3N"), Field("c", "N"), Field("d", 1)])
    assert layout.start("a") == 0 and layout.start("b") == 2 and layout.size is None
    with pytest.raises(KeyError, match="symbolic"):
        layout.start("c")
    sized = layout.sized(N=4)
    assert [sized.slice(n) for n in "abcd"] == [slice(0, 2), slice(2, 14), slice(14, 18), slice(18, 19)]
    assert sized.size == 19
    assert layout.sized(N=0).names == ("a", "d")  # empty blocks are dropped
    np.testing.assert_array_equal(
        sized.fill({"a": 1, "b": np.arange(12), "c": 2, "d": 3})[[0, 1, 2, 13, 14, 18]], [1, 1, 0, 11, 2, 3]
    )
    with pytest.raises(KeyError, match="missing"):
        sized.fill({"a": 1})
    with pytest.raises(ValueError, match="duplicate"):
        Layout([Field("a", 1), Field("a", 2)])


@pytest.mark.parametrize("vehicle", ["quad_x", "hex"])
def test_parameter_row_puts_each_field_where_the_layout_says(vehicle):
    spec = get_vehicle(vehicle)
    n = spec.num_rotors
    layout = PARAMETERS.sized(N=n)
    row = pack_params(spec, "model1")
    assert row.size == layout.size == param_size(n)
    expected = {
        "mass": spec.mass,
        "gravity": spec.gravity,
        "air_density": spec.air_density,
        "rotor_radius": spec.rotor_radius,
        "k_v": spec.k_v,
        "R_m": spec.R_m,
        "voltage_max": spec.voltage_max,
        "inertia": spec.inertia.ravel(),
        "drag_area": spec.drag_area,
        "rotor_x": spec.rotor_positions[:, 0],
        "rotor_y": spec.rotor_positions[:, 1],
        "rotor_z": spec.rotor_positions[:, 2],
        "spin": spec.spin_directions,
    }
    for name, value in expected.items():
        np.testing.assert_allclose(row[layout.slice(name)], value, err_msg=name)
    np.testing.assert_allclose(row[layout.slice("inv_inertia")].reshape(3, 3) @ spec.inertia, np.eye(3), atol=1e-12)
    # Eq. 9 from its inputs, not from the spec's own property.
    area = n * np.pi * spec.rotor_radius**2
    assert row[layout.start("nu0")] == pytest.approx(np.sqrt(spec.mass * spec.gravity / (2 * spec.air_density * area)))
    # The kernels' constants are the layout's offsets.
    assert tuple(layout.start(k) for k in ("mass", "k_v", "voltage_max", "inertia", "coefficients", "rotor_x")) == (
        P.MASS,
        P.KV,
        P.VMAX,
        P.INERTIA,
        P.COEF,
        P.ROTORS,
    )
    assert layout.start("rotor_y") == P.ROTORS + n and layout.start("spin") == P.ROTORS + 3 * n


def test_stale_kernel_cache_is_refreshed_only_when_offsets_differ():
    class Kernel:
        py_func = None
        calls = 0

        def recompile(self):
            Kernel.calls += 1

    namespace = {"a": Kernel(), "b": Kernel(), "constant": 3}
    assert not refresh_stale_kernels(namespace, lambda: (1, 2), (1, 2)) and Kernel.calls == 0
    assert refresh_stale_kernels(namespace, lambda: (1, 2), (1, 3)) and Kernel.calls == 2


CASES = [
    ("multirotor_gym/Hover-v0", {}),
    ("multirotor_gym/Waypoint-v0", {"lookahead": 3, "vehicle": "hex"}),
    ("multirotor_gym/Trajectory-v0", {"observation_frame": "heading", "error_integral": 1.0}),
    ("multirotor_gym/ForwardFlight-v0", {"error_integral": 2.0}),
    ("multirotor_gym/WindHover-v0", {"observation_frame": "heading"}),
]


@pytest.mark.parametrize("env_id, kwargs", CASES)
def test_observation_blocks_hold_what_their_names_say(env_id, kwargs):
    env = gym.make(env_id, **kwargs)
    batch = env.unwrapped.batch
    layout = batch.observation_layout
    assert env.observation_space.shape == (layout.size,)
    assert ("heading_error" in layout) == (kwargs.get("observation_frame") == "heading")
    assert ("error_integral" in layout) == bool(kwargs.get("error_integral"))
    env.reset(seed=3)
    action = np.linspace(-0.2, 0.2, env.action_space.shape[0])
    for _ in range(5):
        obs, *_ = env.step(action)
    sim, task = batch.sim, batch.task
    state = sim.state[0]
    np.testing.assert_allclose(obs[layout.slice("body_rates")], state[10:13], rtol=1e-6)
    np.testing.assert_allclose(obs[layout.slice("rotor_speeds")], state[13:] / sim.hover_speed - 1, rtol=1e-5)
    np.testing.assert_allclose(obs[layout.slice("previous_action")], action, rtol=1e-6)
    if "heading_error" not in layout:  # world frame: the blocks are the world vectors themselves
        np.testing.assert_allclose(obs[layout.slice("position_error")], task.position_error()[0], rtol=1e-5)
        np.testing.assert_allclose(obs[layout.slice("attitude")], sim.rotation[0].ravel(), rtol=1e-5, atol=1e-7)
    else:
        psi = np.arctan2(sim.rotation[0, 1, 0], sim.rotation[0, 0, 0])
        np.testing.assert_allclose(
            obs[layout.slice("heading_error")],
            [np.sin(psi - task.yaw_ref[0]), np.cos(psi - task.yaw_ref[0])],
            atol=1e-6,
        )
    own = [f.name for f in task.observation_blocks]
    assert [f.name for f in layout][6 : 6 + len(own)] == own
    np.testing.assert_allclose(
        np.concatenate([obs[layout.slice(name)] for name in own] or [np.zeros(0)]),
        task.extra_obs()[0],
        rtol=1e-5,
        atol=1e-6,
    )
    for name in layout.names:  # every block's bounds are the space's
        assert np.all(env.observation_space.low[layout.slice(name)] <= env.observation_space.high[layout.slice(name)])


@pytest.mark.parametrize("frame", ["world", "heading"])
def test_observation_noise_spares_only_the_heading_frame_s_structural_zero(frame):
    # In the heading frame the body x axis has no sideways component: R_h[1, 0] = 0 by the
    # frame's definition, in the noise-free observation and (no noise there) in the noisy one.
    kwargs = {"observation_frame": frame, "episode_seconds": 0.2}
    clean, noisy = (gym.make("multirotor_gym/Hover-v0", obs_noise=s, **kwargs) for s in (0.0, 0.02))
    layout = clean.unwrapped.batch.observation_layout
    entry = layout.start("attitude") + 3
    a, _ = clean.reset(seed=4)
    b, _ = noisy.reset(seed=4)
    for _ in range(5):
        action = np.full(clean.action_space.shape, 0.1, dtype=np.float32)
        a, *_ = clean.step(action)
        b, *_ = noisy.step(action)
    diff = np.delete(b - a, entry)
    assert 0.005 < diff.std() < 0.04  # every other entry carries the 0.02 noise
    if frame == "heading":
        assert abs(a[entry]) < 1e-12 and abs(b[entry]) < 1e-12
    else:  # the world frame's R[1, 0] is a real quantity, noisy like the rest
        assert b[entry] != a[entry]


@pytest.mark.parametrize("env_id", list(ENV_IDS))
def test_reward_terms_and_info_keys_are_the_declared_ones(env_id):
    env = gym.make(env_id)
    task = env.unwrapped.batch.task
    env.reset(seed=0)
    _, reward, _, _, info = env.step(np.zeros(env.action_space.shape))
    own = {f.name for f in task.task_reward_terms}
    assert set(task.reward_terms()) == own
    terms = {k[len("reward_") :] for k in info if k.startswith("reward_")}
    assert terms == set(REWARD_TERMS.names) | own
    assert sum(info[f"reward_{t}"] for t in terms) == pytest.approx(reward)
    assert {k for k in info if not k.startswith("reward_")} == set(INFO.names) | {"time"}
    assert set(KERNEL_TERMS) == set(REWARD_TERMS.names) - {"success"}


@pytest.mark.parametrize("kind", ["observation", "reward", "info", "parameters"])
def test_documentation_tables_list_every_declared_field(kind):
    declared = {"reward": REWARD_TERMS, "info": INFO, "parameters": PARAMETERS}.get(kind)
    table = markdown(kind)
    for name in declared.names if declared is not None else ("position_error", "rotor_speeds", "heading_error"):
        assert f"`{name}`" in table
    waypoint = markdown(kind, "multirotor_gym/Waypoint-v0") if kind in ("observation", "reward") else table
    if kind == "observation":
        assert "`waypoints_ahead`" in waypoint and "3L" in waypoint
    if kind == "reward":
        assert "`progress`" in waypoint and "| -10 |" in waypoint
    with pytest.raises(ValueError, match="kind must be one of"):
        markdown("rewards")


def test_observation_noise_spares_forward_flight_s_altitude_only_position_error():
    # ForwardFlight's position error (and its integral) hold the altitude alone: north and
    # east are 0 by the task's definition, and stay 0 under noise; the altitude entry is noisy.
    kwargs = {"observation_frame": "heading", "error_integral": 2.0}
    noisy = gym.make("multirotor_gym/ForwardFlight-v0", obs_noise=0.05, **kwargs)
    layout = noisy.unwrapped.batch.observation_layout
    obs = [noisy.reset(seed=2)[0]]
    for _ in range(20):
        obs.append(noisy.step(np.zeros(noisy.action_space.shape, dtype=np.float32))[0])
    obs = np.array(obs)
    for block in ("position_error", "error_integral"):
        entries = obs[:, layout.slice(block)]
        assert np.all(entries[:, :2] == 0.0), block
    assert obs[:, layout.slice("position_error")][:, 2].std() > 0.02  # the altitude error carries the noise


def test_observation_noise_range_draws_one_std_per_episode():
    # obs_noise=(low, high): each episode's noise has one std, drawn in [low, high]; the
    # dynamics are untouched (the same actions fly the same states), so noisy minus clean
    # observations are the noise alone.
    kwargs = {"observation_frame": "heading", "episode_seconds": 0.6}
    clean = gym.make("multirotor_gym/Hover-v0", obs_noise=0.0, **kwargs)
    noisy = gym.make("multirotor_gym/Hover-v0", obs_noise=(0.005, 0.05), **kwargs)
    entry = clean.unwrapped.batch.observation_layout.start("attitude") + 3
    action = np.full(clean.action_space.shape, 0.05, dtype=np.float32)
    stds = []
    for seed in range(8):
        a, _ = clean.reset(seed=seed)
        b, _ = noisy.reset(seed=seed)
        diffs = [np.delete(b - a, entry)]
        for _ in range(50):
            a, *_ = clean.step(action)
            b, *_ = noisy.step(action)
            diffs.append(np.delete(b - a, entry))
        diffs = np.array(diffs)
        first, second = diffs[:25].std(), diffs[25:].std()
        assert abs(first - second) < 0.15 * first  # one std for the whole episode
        stds.append(diffs.std())
    assert min(stds) > 0.005 * 0.9 and max(stds) < 0.05 * 1.1
    assert max(stds) > 2 * min(stds)  # the std differs from episode to episode
