"""Gymnasium environments: API checkers, seeding, single/vector agreement, bad input."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest

import multirotor_gym
from multirotor_gym.envs import ENV_IDS
from multirotor_gym.physics.state import quat_multiply

IDS = list(ENV_IDS)
VEHICLES = ["quad_x", "quad_plus", "hex"]


def make(env_id, **kwargs):
    return gym.make(env_id, **kwargs)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_gymnasium_and_sb3_checkers(env_id, vehicle):
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # any checker warning fails the test
        env = make(env_id, vehicle=vehicle)
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
        # The passive checker (in gym.make's wrappers) on reset and a few steps.
        env.reset(seed=1)
        for _ in range(5):
            env.step(env.action_space.sample())
        env.close()


def test_ids_registered_on_import_and_by_module_path():
    for env_id in IDS:
        assert env_id in gym.registry
    env = gym.make("multirotor_gym:multirotor_gym/Hover-v0")
    assert env.unwrapped.vehicle.name == "quad_x"


def test_user_vehicle_spec_and_toml(tmp_path):
    spec = multirotor_gym.get_vehicle("quad_x").replace(mass=2.5, name="mine")
    path = spec.to_toml(tmp_path / "mine.toml")
    for vehicle in (spec, str(path)):
        env = gym.make("multirotor_gym/Hover-v0", vehicle=vehicle)
        obs, _ = env.reset(seed=0)
        assert env.unwrapped.vehicle.mass == 2.5
        assert obs.shape == env.observation_space.shape


def rollout(env, seed, actions):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for a in actions:
        obs, _r, term, trunc, _ = env.step(a)
        out.append(obs)
        if term or trunc:
            break
    return np.array(out)


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_trajectory_different_seed_differs(env_id):
    env = make(env_id, randomize=True, obs_noise=0.01)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.2, 0.2, (60, env.action_space.shape[0])).astype(np.float32)
    a = rollout(env, 3, actions)
    b = rollout(env, 3, actions)
    c = rollout(env, 4, actions)
    np.testing.assert_array_equal(a, b)
    assert a.shape != c.shape or not np.array_equal(a, c)


@pytest.mark.parametrize("obs_noise", [0.01, (0.0, 0.02)])
@pytest.mark.parametrize("env_id", IDS)
def test_single_and_vector_envs_agree(env_id, obs_noise):
    _assert_single_and_vector_agree(env_id, randomize=True, obs_noise=obs_noise, episode_seconds=0.5)


def test_single_and_vector_envs_agree_under_a_wind_scale_range():
    """The per-episode wind factor is drawn from each env's own stream, at reset and autoreset."""
    _assert_single_and_vector_agree("multirotor_gym/WindHover-v0", wind_scale=(0.0, 1.5), episode_seconds=0.5)


def _assert_single_and_vector_agree(env_id, **kwargs):
    n = 3
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    singles = [gym.make(env_id, **kwargs) for _ in range(n)]
    vobs, _ = venv.reset(seed=10)
    sobs = [e.reset(seed=10 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(vobs, np.array(sobs))
    rng = np.random.default_rng(1)
    for _ in range(80):  # crosses the 50-step episode end: autoreset must agree too
        actions = rng.uniform(-0.3, 0.3, (n, venv.single_action_space.shape[0])).astype(np.float32)
        vobs, vrew, vterm, vtrunc, vinfo = venv.step(actions)
        for i, e in enumerate(singles):
            obs, rew, term, trunc, _info = e.step(actions[i])
            assert rew == vrew[i] and term == vterm[i] and trunc == vtrunc[i]
            if term or trunc:
                np.testing.assert_array_equal(vinfo["final_obs"][i], obs)
                obs, _ = e.reset()
            np.testing.assert_array_equal(vobs[i], obs)


def test_vector_env_spaces_and_same_step_autoreset():
    venv = gym.make_vec(
        "multirotor_gym/Hover-v0", num_envs=4, vectorization_mode="vector_entry_point", episode_seconds=0.05
    )
    obs, info = venv.reset(seed=0)
    assert obs.shape == (4, venv.single_observation_space.shape[0]) and obs.dtype == np.float32
    assert venv.observation_space.contains(obs)
    for _ in range(5):
        obs, _rew, _term, trunc, info = venv.step(np.zeros((4, 4), dtype=np.float32))
    assert trunc.all() and "final_obs" in info and info["_final_obs"].all()
    assert venv.observation_space.contains(obs)


BAD_ACTIONS = [
    (np.zeros(3, dtype=np.float32), "action must have shape \\(4,\\)"),
    (np.zeros((1, 4), dtype=np.float32), "action must have shape \\(4,\\)"),
    (np.array([0.0, np.nan, 0.0, 0.0], dtype=np.float32), "NaN or inf"),
    (np.array([0.0, np.inf, 0.0, 0.0]), "NaN or inf"),
    (np.array(["a", "b", "c", "d"]), "real numeric array"),
    (np.array([0, 1, 0, 1], dtype=bool), "real numeric array"),
]


@pytest.mark.parametrize("action, message", BAD_ACTIONS)
def test_bad_actions_raise_and_leave_state_untouched(action, message):
    env = make("multirotor_gym/Hover-v0").unwrapped
    env.reset(seed=0)
    before = env.state
    time_before = env.batch.sim.time.copy()
    with pytest.raises(ValueError, match=message):
        env.step(action)
    np.testing.assert_array_equal(env.state, before)
    np.testing.assert_array_equal(env.batch.sim.time, time_before)
    env.step(np.zeros(4, dtype=np.float32))  # still usable


def test_out_of_range_actions_are_clipped():
    env = make("multirotor_gym/Hover-v0").unwrapped
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.full(4, 5.0))
    np.testing.assert_allclose(info["voltage"], env.vehicle.voltage_max)


BAD_KWARGS = [
    (dict(vehicle="octo"), ValueError, "unknown vehicle 'octo'"),
    (dict(model="model4"), ValueError, "unknown model 'model4'"),
    (dict(control_hz=-1), ValueError, r"control_hz must be a number in \[1, 1000\] Hz, got -1"),
    (dict(control_hz=0.001, physics_hz=1.0), ValueError, r"control_hz must be a number in \[1, 1000\] Hz"),
    (dict(control_hz=5000, physics_hz=5000), ValueError, r"control_hz must be a number in \[1, 1000\] Hz"),
    (dict(control_hz=True), ValueError, "control_hz must be a number .*got bool"),
    (dict(control_hz="100"), ValueError, "control_hz must be a number .*got str"),
    (dict(physics_hz=1e6), ValueError, r"physics_hz must be a number in \[50, 20000\] Hz"),
    (dict(physics_hz=10.0, control_hz=10.0), ValueError, r"physics_hz must be a number in \[50, 20000\] Hz"),
    (dict(control_hz=100, physics_hz=250), ValueError, "integer multiple"),
    (dict(control_hz=100, physics_hz=50), ValueError, "integer multiple"),
    (dict(episode_seconds=0), ValueError, r"episode_seconds must be a number in \[0.01, 3600\] s, got 0"),
    (dict(episode_seconds=True), ValueError, "episode_seconds must be a number .*got bool True"),
    (dict(episode_seconds=1e6), ValueError, r"episode_seconds must be a number in \[0.01, 3600\] s"),
    (dict(episode_seconds=float("nan")), ValueError, "episode_seconds must be a number in"),
    (dict(episode_seconds=0.001), ValueError, "episode_seconds must be a number in"),  # under one control step
    (dict(randomize={"mass": 0.7}), ValueError, "randomize.mass must be a fraction"),
    (dict(randomize={"mass": True}), ValueError, "randomize.mass must be a fraction"),
    (dict(randomize={"colour": 0.1}), ValueError, "unknown randomize key"),
    (dict(randomize="yes"), TypeError, "randomize must be None, a bool"),
    (dict(obs_noise=-0.1), ValueError, r"obs_noise must be a number in \[0, 1\]"),
    (dict(obs_noise=5.0), ValueError, r"obs_noise must be a number in \[0, 1\]"),
    (dict(obs_noise=True), ValueError, "obs_noise must be a number .*got bool"),
    (dict(obs_noise=(0.02, 0.01)), ValueError, r"obs_noise range must have low <= high, got \(0.02, 0.01\)"),
    (dict(obs_noise=[0.01]), ValueError, r"obs_noise as a range must be a pair \(low, high\)"),
    (dict(obs_noise=(0.0, 2.0)), ValueError, r"obs_noise must be a number in \[0, 1\]"),
    (dict(reward_weights={"speed": 1.0}), ValueError, "unknown reward weight 'speed'"),
    (dict(reward_weights=[1, 2]), ValueError, r"reward_weights must be a dict \{name: weight\}.*got list"),
    (dict(reward_weights={"crash": "10"}), ValueError, r"reward weight 'crash' must be a number in \[-1000, 1000\]"),
    (dict(reward_weights={"crash": True}), ValueError, "reward weight 'crash' must be a number"),
    (dict(reward_weights={"crash": 1e9}), ValueError, r"reward weight 'crash' must be a number in \[-1000, 1000\]"),
    (dict(render_mode="window"), ValueError, "render_mode must be one of"),
    (dict(camera="top"), ValueError, "camera must be one of"),
    (dict(render_size=0), ValueError, r"render_size must be an integer in \[16, 4096\]"),
    (dict(tilt_max_deg=120), ValueError, "tilt_max_deg must be in"),
    (dict(flavour=1), TypeError, "unknown option"),
    (dict(yaw_target="north"), ValueError, "yaw_target must be 'start' or a heading"),
    (dict(yaw_target=4.0), ValueError, "yaw_target must be 'start' or a heading"),
    (dict(error_integral=-1.0), ValueError, "error_integral must be"),
    (dict(error_integral=float("nan")), ValueError, "error_integral must be"),
    (dict(error_integral="1"), ValueError, "error_integral must be None"),
    (dict(error_integral=True), ValueError, "error_integral must be None"),
    (dict(error_integral=1e4), ValueError, r"error_integral must be a number in \[0, 100\] s"),
    (dict(wind=1000.0), ValueError, r"wind speed must be finite and in \[0, 40\]"),
    (dict(wind=-1.0), ValueError, "wind speed must be finite and in"),
    (dict(wind="gale"), ValueError, "unknown wind 'gale'"),
    (dict(wind=True), TypeError, "wind must be"),
    (dict(observation_frame="body"), ValueError, "observation_frame must be one of"),
]

#: Other ids' own options.
BAD_TASK_KWARGS = [
    ("multirotor_gym/ForwardFlight-v0", dict(min_airspeed="1"), r"min_airspeed must be a number in \[0, 18\] m/s"),
    ("multirotor_gym/ForwardFlight-v0", dict(max_airspeed="fast"), "max_airspeed must be a number"),
    ("multirotor_gym/ForwardFlight-v0", dict(max_airspeed=40.0), r"max_airspeed must be a number in \[0, 18\] m/s"),
    ("multirotor_gym/ForwardFlight-v0", dict(min_airspeed=10.0, max_airspeed=5.0), "must not exceed max_airspeed"),
    ("multirotor_gym/ForwardFlight-v0", dict(command_period=0), r"command_period must be a number in \(0, 3600\] s"),
    ("multirotor_gym/ForwardFlight-v0", dict(command_period="5"), "command_period must be a number"),
    ("multirotor_gym/Waypoint-v0", dict(num_waypoints=True), r"num_waypoints must be an integer in \[1, 50\]"),
    ("multirotor_gym/Waypoint-v0", dict(num_waypoints=0), r"num_waypoints must be an integer in \[1, 50\]"),
    ("multirotor_gym/Waypoint-v0", dict(lookahead=2.0), r"lookahead must be an integer in \[0, 10\]"),
    ("multirotor_gym/Waypoint-v0", dict(reach_radius="0.3"), r"reach_radius must be a number in \[0.05, 5\] m"),
    ("multirotor_gym/Waypoint-v0", dict(guidance_speed=0.0), r"guidance_speed must be a number in \[0.1, 10\] m/s"),
    ("multirotor_gym/WindHover-v0", dict(wind=100.0), "wind speed must be finite and in"),
]


@pytest.mark.parametrize("env_id, kwargs, message", BAD_TASK_KWARGS)
def test_bad_task_options_raise_clear_errors(env_id, kwargs, message):
    with pytest.raises(ValueError, match=message):
        make(env_id, **kwargs)


@pytest.mark.parametrize("num_envs", [0, -3, 2.0, True, "4", 10**9])
def test_bad_num_envs_raises_one_clear_line(num_envs):
    with pytest.raises(ValueError, match=r"num_envs must be an integer in \[1, \d+\], got"):
        gym.make_vec("multirotor_gym/Hover-v0", num_envs=num_envs, vectorization_mode="vector_entry_point")


@pytest.mark.parametrize("kwargs, error, message", BAD_KWARGS)
def test_bad_parameters_raise_clear_errors(kwargs, error, message):
    with pytest.raises(error, match=message):
        make("multirotor_gym/Hover-v0", **kwargs)


@pytest.mark.parametrize("yaw_target", ["start", 1.2, 0.0])
def test_hover_yaw_target(yaw_target):
    """Hover's heading reference: the start heading of each episode, or a fixed world heading."""
    venv = gym.make_vec(
        "multirotor_gym/Hover-v0", num_envs=8, vectorization_mode="vector_entry_point", yaw_target=yaw_target
    )
    venv.reset(seed=4)
    batch = venv.unwrapped.batch
    rot = batch.sim.rotation
    start_yaw = np.arctan2(rot[:, 1, 0], rot[:, 0, 0])  # from the rotation matrix, not the quaternion
    assert np.ptp(start_yaw) > 1.0  # random start headings
    expected = start_yaw if yaw_target == "start" else np.full(8, yaw_target)
    np.testing.assert_allclose(batch.task.yaw_ref, expected, atol=1e-12)
    _, _, _, _, info = venv.step(np.zeros((8, 4)))
    if yaw_target == "start":  # no heading penalty near the start heading (rates up to 1 rad/s for 0.01 s)
        np.testing.assert_array_less(-info["reward_heading"], 1e-4)  # 0.1 at 90 deg


def test_step_before_reset_raises():
    env = make("multirotor_gym/Hover-v0").unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(4, dtype=np.float32))


def test_divergence_ends_episode_with_reason_and_finite_obs():
    env = make("multirotor_gym/Hover-v0").unwrapped
    env.reset(seed=0)
    env.batch.sim.state[0, 10:13] = 1e200  # force a blow-up inside the next step
    obs, reward, terminated, _truncated, info = env.step(np.zeros(4, dtype=np.float32))
    assert terminated and info["termination"] == "diverged"
    assert np.all(np.isfinite(obs)) and env.observation_space.contains(obs)
    assert np.isfinite(reward)


def test_ground_contact_terminates():
    env = make("multirotor_gym/Hover-v0").unwrapped
    env.reset(seed=0)
    for _ in range(1000):  # motors off: it falls 10 m
        _obs, _reward, terminated, _truncated, info = env.step(np.full(4, -1.0, dtype=np.float32))
        if terminated:
            break
    assert terminated and info["termination"] == "ground_contact"
    assert info["reward_crash"] < 0


def test_info_contents():
    env = make("multirotor_gym/ForwardFlight-v0")
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
    for key in (
        "position_error",
        "airspeed",
        "voltage",
        "current",
        "power",
        "termination",
        "vortex_ring_risk",
        "rotor_stopped",
        "reward_position",
        "reward_energy",
        "reward_airspeed",
        "success",
        "is_success",
    ):
        assert key in info, key
    assert info["voltage"].shape == (4,)
    np.testing.assert_allclose(info["power"], (info["voltage"] * info["current"]).sum())


def test_rgb_array_render_headless():
    env = make("multirotor_gym/Trajectory-v0", render_mode="rgb_array", render_size=200)
    env.reset(seed=0)
    env.step(np.zeros(4, dtype=np.float32))
    frame = env.render()
    assert frame.shape == (200, 200, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 10


@pytest.mark.slow
def test_record_video_writes_a_file(tmp_path):
    env = make("multirotor_gym/Hover-v0", render_mode="rgb_array", render_size=96, episode_seconds=0.3)
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "videos"), episode_trigger=lambda i: i == 0, disable_logger=True)
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(np.zeros(4, dtype=np.float32))
        done = terminated or truncated
    env.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_vector_env_seeding():
    def run(seed):
        venv = gym.make_vec("multirotor_gym/WindHover-v0", num_envs=3, vectorization_mode="vector_entry_point")
        obs, _ = venv.reset(seed=seed)
        out = [obs]
        for _ in range(30):
            out.append(venv.step(np.zeros((3, 4), dtype=np.float32))[0])
        return np.array(out)

    a, b, c = run(7), run(7), run(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert not np.array_equal(a[:, 0], a[:, 1])  # envs of one batch differ from each other


def test_success_bonus_is_paid_exactly_while_the_success_condition_holds():
    from multirotor_gym.physics import trim

    env = make("multirotor_gym/Hover-v0", reward_weights={"success": 2.0}).unwrapped
    env.reset(seed=0)
    hover = trim(env.vehicle)
    sim = env.batch.sim
    action = env.voltage_to_action(hover.voltage).astype(np.float32)
    for offset, expected in ((0.0, 2.0), (0.5, 0.0)):
        state = hover.state.copy()
        state[0:3] = env.batch.task.target[0] + [offset, 0.0, 0.0]
        sim.state[0] = state
        _, _, _, _, info = env.step(action)
        assert info["success"] == (expected > 0)
        assert info["reward_success"] == pytest.approx(expected)
    # Spinning at the target: the rate condition fails, no bonus.
    state = hover.state.copy()
    state[0:3] = env.batch.task.target[0]
    state[12] = 0.5
    sim.state[0] = state
    _, _, _, _, info = env.step(action)
    assert not info["success"] and info["reward_success"] == 0.0


def _rz(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


# Where the world vectors of each task block sit (start index, length 2 or 3).
TASK_BLOCK_VECTORS = {
    "multirotor_gym/Hover-v0": [],
    "multirotor_gym/WindHover-v0": [],
    "multirotor_gym/Waypoint-v0": [(0, 3), (3, 3)],
    "multirotor_gym/Trajectory-v0": [(0, 3), (3, 3), (6, 3), (9, 3)],
    "multirotor_gym/ForwardFlight-v0": [(0, 2), (2, 3)],
}


@pytest.mark.parametrize("env_id", IDS)
def test_heading_frame_observation_is_the_world_one_turned_by_the_yaw(env_id):
    """Same seed, same actions: the heading-frame observation equals the world-frame
    one with every world vector turned by -yaw and the attitude reduced to the tilt."""
    world = make(env_id).unwrapped
    heading = make(env_id, observation_frame="heading").unwrapped
    assert heading.observation_space.shape[0] == world.observation_space.shape[0] + 2
    ow, _ = world.reset(seed=3)
    oh, _ = heading.reset(seed=3)
    n = world.batch.num_rotors
    rng = np.random.default_rng(0)
    for _ in range(20):
        R = ow[6:15].reshape(3, 3).astype(np.float64)
        yaw = np.arctan2(R[1, 0], R[0, 0])
        turn = _rz(-yaw)
        expected = ow.astype(np.float64).copy()
        expected[0:3] = turn @ ow[0:3]
        expected[3:6] = turn @ ow[3:6]
        expected[6:15] = (turn @ R).ravel()
        start = 18 + 2 * n
        for offset, size in TASK_BLOCK_VECTORS[env_id]:
            v = np.zeros(3)
            v[:size] = ow[start + offset : start + offset + size]
            expected[start + offset : start + offset + size] = (turn @ v)[:size]
        yaw_error = yaw - heading.batch.task.yaw_ref[0]
        np.testing.assert_allclose(oh[:-2], expected, atol=2e-5)
        np.testing.assert_allclose(oh[-2:], [np.sin(yaw_error), np.cos(yaw_error)], atol=2e-5)
        assert abs((turn @ R)[1, 0]) < 1e-5  # the nose has no sideways component: tilt only
        action = rng.uniform(-0.3, 0.3, n).astype(np.float32)
        ow = world.step(action)[0]
        oh = heading.step(action)[0]


def test_error_integral_observation():
    """The appended entries follow I <- a I + (1 - a) tau e (a = exp(-dt / tau)) on the
    position error measured here from target and position, start at zero, restart
    at zero on reset, and are turned by the yaw in the heading frame."""
    tau = 0.5
    world = make("multirotor_gym/Hover-v0", error_integral=tau).unwrapped
    heading = make("multirotor_gym/Hover-v0", error_integral=tau, observation_frame="heading").unwrapped
    plain = make("multirotor_gym/Hover-v0").observation_space.shape[0]
    assert world.observation_space.shape[0] == plain + 3
    assert make("multirotor_gym/Hover-v0", error_integral=0).observation_space.shape[0] == plain  # 0: off
    rng = np.random.default_rng(2)
    for episode in range(2):
        ow, _ = world.reset(seed=episode)
        oh, _ = heading.reset(seed=episode)
        assert np.all(ow[-3:] == 0) and np.all(oh[-5:-2] == 0)
        a = np.exp(-world.batch.sim.control_dt / tau)
        integral = np.zeros(3)
        for _ in range(150):
            action = rng.uniform(-0.2, 0.2, 4).astype(np.float32)
            ow = world.step(action)[0]
            oh = heading.step(action)[0]
            error = world.batch.task.target[0] - world.state[0:3]
            integral = a * integral + (1 - a) * tau * error
            np.testing.assert_allclose(ow[-3:], integral, rtol=1e-5, atol=1e-7)
            R = ow[6:15].reshape(3, 3).astype(np.float64)
            np.testing.assert_allclose(oh[-5:-2], _rz(-np.arctan2(R[1, 0], R[0, 0])) @ ow[-3:], atol=1e-5)
        assert np.abs(integral).max() > 0.01  # the test saw a non-trivial integral


def test_error_integral_radius_integrates_only_near_the_target():
    """With error_integral_radius r the update takes in e only while |e| < r (the
    decay goes on): far from the target the integral stays zero; an episode that
    passes in and out of the radius follows the gated update step by step."""
    tau, radius = 0.5, 1.0
    env = make("multirotor_gym/Hover-v0", error_integral=tau, error_integral_radius=radius).unwrapped
    a = np.exp(-env.batch.sim.control_dt / tau)
    rng = np.random.default_rng(3)
    inside = outside = 0
    for seed in range(6):
        obs, _ = env.reset(seed=seed)
        integral = np.zeros(3)
        for _ in range(100):
            obs = env.step(rng.uniform(-0.2, 0.2, 4).astype(np.float32))[0]
            error = env.batch.task.target[0] - env.state[0:3]
            near = np.linalg.norm(error) < radius
            inside, outside = inside + near, outside + (not near)
            integral = a * integral + (1 - a) * tau * error * near
            np.testing.assert_allclose(obs[-3:], integral, rtol=1e-5, atol=1e-7)
    assert inside > 50 and outside > 50  # both branches ran
    with pytest.raises(ValueError, match=r"error_integral_radius must be a number in \(0, 100\] m, got 0"):
        make("multirotor_gym/Hover-v0", error_integral=tau, error_integral_radius=0)


def test_heading_frame_makes_hover_yaw_invariant():
    """Two flights that differ only by a turn of everything (vehicle about the target,
    yaw reference) about the vertical: the physics keeps them turned copies of each
    other, so heading-frame observations agree step by step; world-frame ones do not."""
    observations = {}
    for frame in ("world", "heading"):
        venv = gym.make_vec(
            "multirotor_gym/Hover-v0", num_envs=2, vectorization_mode="vector_entry_point", observation_frame=frame
        )
        venv.reset(seed=5)
        batch = venv.unwrapped.batch
        sim, task = batch.sim, batch.task
        angle = 2.0
        state = sim.state[0].copy()
        state[0:3] = task.target[0] + _rz(angle) @ (state[0:3] - task.target[0])
        yaw_quat = np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])
        state[6:10] = quat_multiply(yaw_quat, state[6:10])  # body velocity, rates, rotors unchanged
        sim.state[1] = state
        sim.update_derived()
        task.yaw_ref[1] = task.yaw_ref[0] + angle
        rng = np.random.default_rng(1)
        obs = [batch.observation()]
        for _ in range(100):
            action = np.tile(rng.uniform(-0.2, 0.2, (1, 4)), (2, 1)).astype(np.float32)
            obs.append(venv.step(action)[0])
        observations[frame] = np.array(obs)
        np.testing.assert_allclose(
            sim.position[1], task.target[1] + _rz(angle) @ (sim.position[0] - task.target[0]), atol=1e-9
        )
    heading, world = observations["heading"], observations["world"]
    np.testing.assert_allclose(heading[:, 1], heading[:, 0], atol=1e-5)
    assert np.abs(world[:, 1, 0:3] - world[:, 0, 0:3]).max() > 0.1


def test_waypoint_reward_does_not_drop_when_a_waypoint_is_reached():
    """Flying the course with the cascaded controller: the position bonus is on the
    course left, so it does not fall when the target moves on to the next waypoint
    (on the distance to the current waypoint it would fall from ~0.7 to ~0.02), and
    the progress term adds up to 10 per metre of course flown, the course measured
    here from the waypoints and the positions, and the approach term telescopes to 20 x
    the potential's rise, 4 waypoints + exp(-d_end / 0.5 m) - exp(-d_start / 0.5 m); the
    course bonus is the fraction flown, 1 - course left / course at the start, each step."""
    from multirotor_gym.agents.controllers import ControllerPolicy

    venv = gym.make_vec("multirotor_gym/Waypoint-v0", num_envs=4, vectorization_mode="vector_entry_point")
    obs, _ = venv.reset(seed=0)
    batch = venv.unwrapped.batch
    task = batch.task
    points = task.waypoints.copy()
    legs = np.linalg.norm(np.diff(points, axis=1), axis=2).sum(axis=1)
    start_distance = np.linalg.norm(points[:, 0] - batch.sim.position, axis=1)
    start_left = start_distance + legs
    policy = ControllerPolicy(batch.sim.spec)
    progress, approach, switches = np.zeros(4), np.zeros(4), 0
    previous_bonus, previous_current = None, task.current.copy()
    for _ in range(1999):
        obs, _, terminated, _truncated, info = venv.step(policy(obs, venv.unwrapped))
        assert not terminated.any()
        progress += info["reward_progress"]
        approach += info["reward_approach"]
        k = np.minimum(task.current, 3)
        left = np.linalg.norm(points[np.arange(4), k] - batch.sim.position, axis=1)
        left += [np.linalg.norm(np.diff(points[i, k[i] :], axis=0), axis=1).sum() for i in range(4)]
        np.testing.assert_allclose(info["reward_course"], np.clip(1.0 - left / start_left, 0.0, 1.0), atol=1e-12)
        moved = task.current != previous_current
        if previous_bonus is not None and moved.any():
            switches += moved.sum()
            assert np.all(info["reward_position"][moved] > previous_bonus[moved] - 0.05)
        previous_bonus, previous_current = info["reward_position"].copy(), task.current.copy()
    assert switches == 16 and np.all(task.current == 4)
    end_left = np.linalg.norm(points[:, -1] - batch.sim.position, axis=1)  # every waypoint reached
    np.testing.assert_allclose(progress, 10.0 * (start_left - end_left), rtol=1e-9)
    rise = 4.0 + np.exp(-end_left / 0.5) - np.exp(-start_distance / 0.5)
    np.testing.assert_allclose(approach, 20.0 * rise, rtol=1e-9)
    assert np.all(start_left > 11.0)  # 4 legs of 3-5 m, the first from a start within 1 m of its beginning


def test_rate_precision_bonus_follows_the_body_rates():
    env = make("multirotor_gym/Hover-v0", reward_weights={"rate_precision": 1.5}).unwrapped
    env.reset(seed=0)
    assert make("multirotor_gym/Hover-v0").unwrapped.batch.weights["rate_precision"] == 0.0  # off by default
    for rate in (0.0, 0.05, 0.3):
        env.batch.sim.state[0, 10:13] = [0.0, 0.0, rate]
        _, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
        omega = np.linalg.norm(env.batch.sim.rates[0])  # after the step, as the reward sees it
        assert info["reward_rate_precision"] == pytest.approx(1.5 * np.exp(-omega / 0.1))


def test_yaw_rate_penalty_charges_the_yaw_rate_alone():
    """-w min(|r|, 5 rad/s) on the body yaw rate r: the roll and pitch rates cost nothing
    in it (the "rate" term charges all three), and a spin past 5 rad/s costs no more."""
    env = make("multirotor_gym/Hover-v0", reward_weights={"yaw_rate": 0.4}).unwrapped
    env.reset(seed=0)
    assert make("multirotor_gym/Hover-v0").unwrapped.batch.weights["yaw_rate"] == 0.0  # off by default
    for rates in ([0.0, 0.0, 0.0], [2.0, -1.5, 0.0], [0.0, 0.0, -0.7], [0.5, 0.5, 9.0]):
        env.batch.sim.state[0, 10:13] = rates
        _, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
        r = env.batch.sim.rates[0, 2]  # after the step, as the reward sees it
        assert info["reward_yaw_rate"] == pytest.approx(-0.4 * min(abs(r), 5.0))
        if rates[2] == 0.0:
            assert abs(info["reward_yaw_rate"]) < 0.4 * 0.1  # roll and pitch alone barely couple into r


def test_heading_precision_bonus_is_sharp_at_the_reference_and_wraps():
    """exp(-|yaw - yaw_ref| / 0.1 rad) on the wrapped angle: 1 at the reference, the same
    for +-d, and a yaw just short of +pi from a reference just past -pi is close to it."""
    env = make("multirotor_gym/Hover-v0", reward_weights={"heading_precision": 2.0}).unwrapped
    env.reset(seed=0)
    assert make("multirotor_gym/Hover-v0").unwrapped.batch.weights["heading_precision"] == 0.0  # off by default
    for yaw_ref, yaw in ((0.0, 0.0), (0.0, 0.05), (0.0, -0.05), (0.3, 0.0), (-3.1, 3.1)):
        env.batch.task.yaw_ref[:] = yaw_ref
        env.batch.sim.state[0, 6:10] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        env.batch.sim.state[0, 10:13] = 0.0
        _, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
        rot = env.batch.sim.rotation[0]
        gap = abs(np.angle(np.exp(1j * (np.arctan2(rot[1, 0], rot[0, 0]) - yaw_ref))))  # after the step
        assert gap == pytest.approx(abs(np.angle(np.exp(1j * (yaw - yaw_ref)))), abs=0.01)  # one step hardly turns it
        assert info["reward_heading_precision"] == pytest.approx(2.0 * np.exp(-gap / 0.1))
    assert info["reward_heading_precision"] > 2.0 * np.exp(-1.0)  # 2 pi - 6.2 = 0.083 rad apart, not 6.2


def test_waypoint_final_heading_bonuses_pay_only_once_the_course_is_flown():
    """Waypoint's final heading bonuses: 0 while a waypoint is left (whatever the heading), then
    (1 + cos(yaw - yaw_ref)) / 2 and exp(-|yaw - yaw_ref| / 0.1 rad) on the wrapped angle, the
    yaw read here from the rotation matrix after the step; both off at the default weights."""
    assert make("multirotor_gym/Waypoint-v0").unwrapped.batch.weights["final_heading"] == 0.0
    assert make("multirotor_gym/Waypoint-v0").unwrapped.batch.weights["final_heading_precision"] == 0.0
    env = make(
        "multirotor_gym/Waypoint-v0", reward_weights={"final_heading": -2.0, "final_heading_precision": -3.0}
    ).unwrapped
    env.reset(seed=0)
    task, sim = env.batch.task, env.batch.sim
    for done, yaw_ref, yaw in (
        (False, 0.0, 1.5),
        (True, 0.0, 0.0),
        (True, 0.0, 1.5),
        (True, 0.4, -0.4),
        (True, -3.1, 3.1),
    ):
        task.current[:] = task.num_waypoints if done else task.num_waypoints - 1
        task.yaw_ref[:] = yaw_ref
        # Far from the last waypoint, so that no step reaches one and changes `current`.
        sim.state[0, 0:3] = task.waypoints[0, -1] + [2.0, 0.0, 0.0]
        sim.state[0, 6:10] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]
        sim.state[0, 10:13] = 0.0
        sim.update_derived()
        _, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
        rot = sim.rotation[0]
        gap = np.angle(np.exp(1j * (np.arctan2(rot[1, 0], rot[0, 0]) - yaw_ref)))
        assert info["reward_final_heading"] == pytest.approx(2.0 * done * (1.0 + np.cos(gap)) / 2.0)
        assert info["reward_final_heading_precision"] == pytest.approx(3.0 * done * np.exp(-abs(gap) / 0.1))
    assert info["reward_final_heading_precision"] > 3.0 * np.exp(-1.0)  # 0.083 rad apart across +-pi, not 6.2


def test_waypoint_guidance_charges_the_gap_to_a_velocity_at_the_current_waypoint():
    """Waypoint's guidance term: min(|v - v_g|, 5 m/s), v_g toward the current waypoint at
    ``guidance_speed``, times min(1, course left / 1 m); the course left (distance to the
    current waypoint and the legs after it) recomputed here from the waypoints. Off by default."""
    assert make("multirotor_gym/Waypoint-v0").unwrapped.batch.weights["guidance"] == 0.0
    env = make("multirotor_gym/Waypoint-v0", guidance_speed=2.0, reward_weights={"guidance": 0.5}).unwrapped
    env.reset(seed=0)
    task, sim = env.batch.task, env.batch.sim
    points = task.waypoints[0]
    gaps = []
    # (waypoint index, position offset from it, velocity as a multiple of the unit vector to it
    # and of one across it)
    for index, offset, along, across in (
        (0, 2.0, 2.0, 0.0),  # flying at it at the guidance speed: ~0
        (1, 2.0, 0.0, 2.0),  # circling at 2 m/s: |v - v_g| = 2 sqrt 2
        (3, 0.6, 0.0, 0.0),  # parked 0.6 m from the last: v_g slowed to 1.2 m/s
        (3, 0.2, 0.2, 0.0),  # closing the last 0.2 m at 0.2 m/s: v_g 0.4 m/s, 0.2 short
        (2, 3.0, -6.0, 0.0),  # flying away at 6 m/s: capped at 5
    ):
        task.current[:] = index
        task.target[0] = points[index]
        task.reach_radius = 0.1  # so that no step here reaches a waypoint
        away = np.cross(points[index] - points[index - 1] if index else [1.0, 0.0, 0.0], [0.0, 0.0, 1.0])
        away /= np.linalg.norm(away)
        side = np.cross(away, [0.0, 0.0, 1.0])
        sim.state[0, 0:3] = points[index] + offset * away
        sim.state[0, 3:6] = along * -away + across * side  # body = world at zero attitude
        sim.state[0, 6:10] = [1.0, 0.0, 0.0, 0.0]
        sim.state[0, 10:13] = 0.0
        sim.update_derived()
        _, _, terminated, _, info = env.step(np.zeros(4, dtype=np.float32))
        assert not terminated and task.current[0] == index
        error = points[index] - sim.position[0]
        left = np.linalg.norm(error) + np.linalg.norm(np.diff(points[index:], axis=0), axis=1).sum()
        guide = 2.0 * min(1.0, left) * error / np.linalg.norm(error)
        expected = min(np.linalg.norm(sim.velocity_world[0] - guide), 5.0)
        assert info["reward_guidance"] == pytest.approx(-0.5 * expected)
        gaps.append(expected)
    assert gaps[0] < 0.1 and gaps[1] == pytest.approx(2.0 * np.sqrt(2.0), abs=0.1)
    assert gaps[2] == pytest.approx(1.2, abs=0.05) and gaps[3] == pytest.approx(0.2, abs=0.05) and gaps[4] == 5.0


@pytest.mark.parametrize("randomize", [None, {"motor": 0.3, "battery": 0.3}])
def test_rotor_speed_action_holds_the_commanded_speeds(randomize):
    """action="rotor_speed": a constant command a -> Omega* = (a + 1)/2 Omega_max, held by
    the ESC speed loop designed on the nominal motor: every rotor settles within 1 % of
    its command in 0.3 s, and within 5 % when the motor and battery differ by up to 30 %
    (a P loop keeps a small steady error; the same voltage would miss by up to about 30 %)."""
    from multirotor_gym.control import ControlAllocator

    venv = gym.make_vec(
        "multirotor_gym/Hover-v0",
        num_envs=16,
        vectorization_mode="vector_entry_point",
        action="rotor_speed",
        randomize=randomize,
    )
    venv.reset(seed=4)
    batch = venv.unwrapped.batch
    omega_max = ControlAllocator(batch.sim.spec).max_speed
    command = np.tile(np.array([-0.1, 0.0, 0.05, -0.05], dtype=np.float32), (16, 1))
    for _ in range(30):
        venv.step(command)
    target = 0.5 * (command + 1.0) * omega_max
    assert batch.sim.rotor_speed == pytest.approx(target, rel=0.05 if randomize else 0.01)
    assert np.all(batch.steps == 30)  # no episode ended (nothing restarted the rotors)
    venv.close()


def test_action_option_errors_name_the_field():
    with pytest.raises(ValueError, match=r"action must be one of \['voltage', 'rotor_speed'\], got 'rpm'"):
        make("multirotor_gym/Hover-v0", action="rpm")
    env = make("multirotor_gym/Hover-v0", action="rotor_speed").unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match='voltage_to_action needs action="voltage"'):
        env.voltage_to_action(np.full(4, 10.0))
