"""Robustness panel (`multirotor_gym.training.panel`, ``evaluate RUN --panel``) and the
noisy state-estimate path of the baseline (`ControllerPolicy(state_noise=...)`)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

from multirotor_gym import get_vehicle, list_vehicles
from multirotor_gym.agents.controllers import CascadedController, ControllerPolicy
from multirotor_gym.training.panel import (
    Condition,
    fixed_conditions,
    format_panel,
    nominal_kwargs,
    panel_conditions,
    panel_json,
    run_panel,
)

HOVER = "multirotor_gym/Hover-v0"


def zero_policy(obs, venv):
    return np.zeros((obs.shape[0], venv.unwrapped.batch.num_rotors), dtype=np.float32)


def test_conditions_are_the_documented_set():
    names = [c.name for c in panel_conditions(HOVER, {"vehicle": "quad_x", "episode_seconds": 4.0})]
    assert names[0] == "nominal" and len(set(names)) == len(names)
    for level in ("0.1", "0.2"):
        assert f"randomize={level}" in names
        for group in ("mass", "inertia", "coefficients", "motor", "battery"):
            assert f"randomize={level} {group}" in names
    for name in (
        "obs_noise=0.01",
        "obs_noise=0.05",
        "wind=light",
        "wind=moderate",
        "model=model2",
        "model=model3",
        "episodes 3x (12 s)",
    ):
        assert name in names
    # every other preset, not the run's own
    assert [n for n in names if n.startswith("vehicle=")] == [f"vehicle={v}" for v in list_vehicles() if v != "quad_x"]
    # the nominal row drops randomize, obs_noise, wind and wind_scale and keeps the rest
    kwargs = {
        "vehicle": "hex",
        "randomize": 0.1,
        "obs_noise": 0.01,
        "wind": "light",
        "wind_scale": [0.5, 1.5],
        "observation_frame": "heading",
    }
    assert nominal_kwargs(kwargs) == {"vehicle": "hex", "observation_frame": "heading"}


@pytest.mark.slow
def test_panel_of_a_tiny_trained_run_from_the_command_line(tmp_path, capsys):
    from multirotor_gym.cli import evaluate_main
    from multirotor_gym.training.config import TrainConfig
    from multirotor_gym.training.train import train

    config = TrainConfig.build(
        "PPO",
        HOVER,
        [
            "n_envs=4",
            "total_timesteps=1024",
            "n_steps=256",
            "batch_size=256",
            "n_epochs=1",
            "eval_freq=100000",
            "eval_episodes=2",
            "checkpoint_freq=100000",
            "env_kwargs.episode_seconds=0.3",
            "policy_kwargs={net_arch=[8]}",
        ],
        seed=1,
        output=str(tmp_path / "run"),
    )
    run = train(config, progress_bar=False)
    path = tmp_path / "panel.json"
    assert evaluate_main([str(run), "--panel", "--episodes", "2", "--seed", "7", "--panel-json", str(path)]) == 0
    out = capsys.readouterr().out
    data = json.loads(path.read_text())
    rows = data["rows"]
    expected = [c.name for c in panel_conditions(HOVER, config.env_kwargs)]
    assert [r["name"] for r in rows] == expected
    assert data["env_id"] == HOVER and data["episodes"] == 2 and data["seed"] == 7
    # one progress line per condition, then the table with every row
    assert sum(line.startswith("[") for line in out.splitlines()) == len(expected)
    for name in expected:
        assert name in out.split("condition", 1)[1]
    by_name = {r["name"]: r for r in rows}
    assert all(r["status"] in ("ran", "skipped") for r in rows), [r["reason"] for r in rows]
    for r in rows:
        if r["status"] == "ran":
            assert r["policy"]["episodes"] == 2 and r["baseline"]["episodes"] == 2
    assert by_name["model=model1"]["status"] == "skipped" and "same as nominal" in by_name["model=model1"]["reason"]
    assert by_name["vehicle=hex"]["status"] == "skipped" and "rotors" in by_name["vehicle=hex"]["reason"]
    assert by_name["vehicle=quad_x_px4"]["status"] == "skipped" and "spin" in by_name["vehicle=quad_x_px4"]["reason"]
    assert by_name["vehicle=quad_plus"]["status"] == "ran"
    # Plain evaluate: a vehicle the policy cannot fly is skipped with the reason; a
    # bad setting is one line on stderr and exit 2, before any evaluation runs.
    assert evaluate_main([str(run), "--episodes", "2", "--vehicle", "hex", "--vehicle", "quad_plus"]) == 0
    out = capsys.readouterr().out
    assert "vehicle=hex: skipped: 6 rotors, the run's vehicle has 4" in out
    assert any(line.startswith("vehicle=quad_plus ") for line in out.splitlines())
    for bad, field in (
        (["--wind", "999"], "wind"),
        (["--model", "model9"], "model"),
        (["--vehicle", "nosuch"], "nosuch"),
    ):
        assert evaluate_main([str(run), "--episodes", "2", *bad]) == 2
        captured = capsys.readouterr()
        assert captured.out == "" and len(captured.err.strip().splitlines()) == 1 and field in captured.err
    assert by_name["episodes 3x (0.9 s)"]["env_kwargs"]["episode_seconds"] == pytest.approx(0.9)
    assert by_name["randomize=0.2 battery"]["env_kwargs"]["randomize"] == {"battery": 0.2}


def test_hex_run_skips_the_quad_presets_instead_of_raising():
    progress = []
    rows = run_panel(
        HOVER, zero_policy, {"vehicle": "hex", "episode_seconds": 0.2}, episodes=2, seed=3, progress=progress.append
    )
    assert len(progress) == len(rows)
    vehicles = [r for r in rows if r.group == "vehicle"]
    assert vehicles and all(r.status == "skipped" and "4 rotors" in r.reason for r in vehicles)
    assert all(r.status != "failed" for r in rows)
    table = format_panel(rows)
    assert "vehicle=quad_x " in table and "skipped: 4 rotors, the run's vehicle has 6" in table
    json.loads(panel_json(rows, env_id=HOVER))


def test_training_condition_and_wind_task_defaults():
    conditions = [c for c in fixed_conditions() if c.name in ("nominal", "randomize=0.1", "wind=moderate")]
    # A run trained with randomize=0.1: nominal drops it, the randomize=0.1 row is the training condition.
    rows = run_panel(
        HOVER, zero_policy, {"randomize": 0.1, "episode_seconds": 0.1}, episodes=2, baseline=None, conditions=conditions
    )
    assert [r.status for r in rows] == ["ran", "ran", "ran"]
    assert "randomize" not in rows[0].env_kwargs and rows[1].note == "training condition"
    assert rows[0].baseline is None
    # WindHover's own default wind is moderate: that row is the nominal one.
    rows = run_panel(
        "multirotor_gym/WindHover-v0",
        zero_policy,
        {"episode_seconds": 0.1},
        episodes=2,
        baseline=None,
        conditions=conditions,
    )
    assert rows[2].status == "skipped" and rows[2].reason.startswith("same as nominal")


def test_rotor_speed_run_gets_a_baseline_that_drives_voltages():
    """A policy commanding rotor speeds is compared with the cascaded baseline, which
    outputs voltages: the baseline row runs on the same condition with the voltage action."""
    nominal = [Condition("nominal", {}, "nominal")]
    rows = run_panel(
        HOVER, zero_policy, {"action": "rotor_speed", "episode_seconds": 0.5}, episodes=2, conditions=nominal
    )
    assert rows[0].status == "ran", rows[0].reason
    assert rows[0].baseline["crash_rate"] == 0.0  # the baseline flew, it was not fed speed commands


def test_failed_row_is_reported_not_raised():
    bad = [Condition("nominal", {}, "nominal"), Condition("bad model", {"model": "model9"}, "model")]
    rows = run_panel(HOVER, zero_policy, {"episode_seconds": 0.1}, episodes=1, conditions=bad)
    assert rows[0].status == "ran" and rows[1].status == "failed" and "model9" in rows[1].reason


# -- the noisy state-estimate path of the baseline --------------------------------------
def _venv(num_envs=4, **kwargs):
    venv = gym.make_vec(HOVER, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    venv.reset(seed=11)
    return venv


def _rotvec_between(q0, q):
    """Rotation vectors (B, 3) of q0^-1 * q (small angles)."""
    w0, v0 = q0[..., :1], q0[..., 1:]
    w, v = q[..., :1], q[..., 1:]
    rel_w = w0 * w + np.sum(v0 * v, axis=-1, keepdims=True)
    rel_v = w0 * v - w * v0 - np.cross(v0, v)
    rel_v *= np.sign(rel_w)
    return (
        2.0
        * np.arcsin(np.clip(np.linalg.norm(rel_v, axis=-1, keepdims=True), 0, 1))
        * rel_v
        / np.maximum(np.linalg.norm(rel_v, axis=-1, keepdims=True), 1e-15)
    )


@pytest.mark.parametrize("sigma", [0.01, 0.05])
def test_state_noise_has_the_requested_std(sigma):
    venv = _venv()
    hover = venv.unwrapped.batch.sim.hover_speed
    state = venv.unwrapped.states[0]
    n = 20_000
    states = np.tile(state, (n, 1))
    policy = ControllerPolicy(get_vehicle("quad_x"), state_noise=sigma, noise_seed=5)
    noisy = policy.perturb(states, hover)
    assert np.array_equal(states, np.tile(state, (n, 1)))  # input untouched
    tol = 0.03 * sigma  # 20 000 draws: the sample std is within 1 % (1 sigma) of the true one
    np.testing.assert_allclose(np.std(noisy[:, 0:3] - states[:, 0:3], axis=0), sigma, atol=tol)  # m
    np.testing.assert_allclose(np.std(noisy[:, 3:6] - states[:, 3:6], axis=0), sigma, atol=tol)  # m/s
    np.testing.assert_allclose(np.std(noisy[:, 10:13] - states[:, 10:13], axis=0), sigma, atol=tol)  # rad/s
    np.testing.assert_allclose(np.std((noisy[:, 13:] - states[:, 13:]) / hover, axis=0), sigma, atol=tol)
    np.testing.assert_allclose(np.linalg.norm(noisy[:, 6:10], axis=1), 1.0, atol=1e-12)
    angle = _rotvec_between(states[:, 6:10], noisy[:, 6:10])
    np.testing.assert_allclose(np.std(angle, axis=0), sigma, atol=tol)  # rad per axis
    np.testing.assert_allclose(np.mean(angle, axis=0), 0.0, atol=tol)
    # the attitude error can have its own std
    other = ControllerPolicy(get_vehicle("quad_x"), state_noise=sigma, attitude_noise=sigma / 2, noise_seed=5)
    tilted = other.perturb(states, hover)
    np.testing.assert_allclose(
        np.std(_rotvec_between(states[:, 6:10], tilted[:, 6:10]), axis=0), sigma / 2, atol=tol / 2
    )
    np.testing.assert_allclose(np.std(tilted[:, 0:3] - states[:, 0:3], axis=0), sigma, atol=tol)
    # the same seed draws the same noise; reset restarts it
    again = ControllerPolicy(get_vehicle("quad_x"), state_noise=sigma, noise_seed=5)
    np.testing.assert_array_equal(again.perturb(states, hover), noisy)
    policy.reset()
    np.testing.assert_array_equal(policy.perturb(states, hover), noisy)
    venv.close()


def test_zero_noise_gives_the_controllers_actions_exactly_and_noise_changes_them():
    spec = get_vehicle("quad_x")
    venv = _venv()
    plain = CascadedController(spec)
    zero = ControllerPolicy(spec, state_noise=0.0, noise_seed=3)
    noisy = ControllerPolicy(spec, state_noise=0.01, noise_seed=3)
    base = venv.unwrapped
    differs = False
    obs = None
    for _ in range(30):
        expected = base.voltage_to_action(plain(base.states, base.reference()))
        action = zero(obs, venv)
        np.testing.assert_array_equal(action, expected)
        differs |= not np.array_equal(noisy(obs, venv), expected)
        obs, *_ = venv.step(action)
    assert differs
    venv.close()
    # the single env goes through the same path
    env = gym.make(HOVER)
    env.reset(seed=2)
    single = CascadedController(spec)
    u = env.unwrapped
    np.testing.assert_array_equal(
        ControllerPolicy(spec)(None, env), u.voltage_to_action(single(u.state, u.reference()))
    )
    assert ControllerPolicy(spec, state_noise=0.05)(None, env).shape == (4,)
    env.close()


def test_state_noise_rejects_bad_values():
    with pytest.raises(ValueError):
        ControllerPolicy(get_vehicle("quad_x"), state_noise=-0.1)
