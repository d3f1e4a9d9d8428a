"""Rotor effectiveness (a weakened rotor) and mid-flight parameter changes
(`BatchedSimulation.set_parameter`), checked against independent properties."""

import math

import numpy as np
import pytest

from multirotor_gym.envs.simulation import BatchedSimulation
from multirotor_gym.physics.params import PARAMETERS, pack_params
from multirotor_gym.physics.rotor import rotor_torque, rotor_wrench
from multirotor_gym.vehicles import get_vehicle


def _rows(spec, effectiveness):
    layout = PARAMETERS.sized(N=spec.num_rotors)
    rows = np.tile(pack_params(spec, "model3"), (len(effectiveness), 1))  # no airframe terms
    rows[:, layout.slice("rotor_effectiveness")] = effectiveness
    return rows


@pytest.mark.parametrize("vehicle", ["quad_x", "hex"])
def test_loads_are_linear_in_each_rotors_effectiveness(vehicle):
    spec = get_vehicle(vehicle)
    n = spec.num_rotors
    rng = np.random.default_rng(1)
    v_air, omega = rng.normal(0, 3, 3), rng.normal(0, 0.5, 3)
    speed = rng.uniform(300, 700, n)
    zero_accel = np.zeros(n)
    # One rotor at a time (one-hot effectiveness), then any combination is their weighted sum.
    single = _rows(spec, np.eye(n))
    args = (np.tile(v_air, (n, 1)), np.tile(omega, (n, 1)), np.tile(speed, (n, 1)), np.zeros((n, n)))
    f_one, m_one = rotor_wrench(spec, *args, model="model3", params=single)
    # With every rotor at 0 what is left is not aerodynamic: the rotors' gyroscopic moment (Eq. 25).
    f_off, m_off = rotor_wrench(
        spec, v_air, omega, speed, zero_accel, model="model3", params=_rows(spec, [0 * speed])[0]
    )
    np.testing.assert_allclose(f_off, 0.0, atol=1e-12)
    e = rng.uniform(0.0, 1.0, n)
    f, m = rotor_wrench(spec, v_air, omega, speed, zero_accel, model="model3", params=_rows(spec, [e])[0])
    np.testing.assert_allclose(f, e @ f_one, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(m - m_off, e @ (m_one - m_off), rtol=1e-10, atol=1e-12)
    assert np.abs(e @ f_one - f_one.sum(0)).max() > 1e-3  # the factors matter
    # The drag torque on each rotor scales with its own factor only.
    q = rotor_torque(spec, v_air, omega, speed, model="model3", params=_rows(spec, [e])[0])
    np.testing.assert_allclose(q, e * rotor_torque(spec, v_air, omega, speed, model="model3"), rtol=1e-12)


def test_set_parameter_changes_the_flight_until_the_next_reset():
    sim = BatchedSimulation("quad_x", num_envs=2)
    layout = PARAMETERS.sized(N=4)
    start = np.zeros((2, sim.state.shape[1]))
    start[:, 2], start[:, 6], start[:, 13:] = -10.0, 1.0, sim.hover_speed
    sim.reset_envs(np.arange(2), start)
    base = sim.params.copy()
    sim.set_parameter(1, "mass", 2 * sim.spec.mass)
    assert sim.params[1, layout.start("mass")] == 2 * sim.spec.mass
    area = 4 * math.pi * sim.spec.rotor_radius**2
    assert sim.params[1, layout.start("nu0")] == pytest.approx(
        math.sqrt(2 * sim.spec.mass * sim.spec.gravity / (2 * sim.spec.air_density * area))
    )  # Eq. 9 with the new mass
    np.testing.assert_array_equal(sim.params[0], base[0])  # the other env is untouched
    volts = np.tile(sim.spec.voltage_max * 0.0 + 0.0, (2, 4))
    for _ in range(20):  # the same (hover-trim) voltage: the doubled mass sinks faster
        sim.step(volts + _hover_voltage(sim))
    assert sim.state[1, 2] > sim.state[0, 2] + 0.05  # NED: larger z is lower
    sim.set_parameter([0, 1], "rotor_effectiveness", [0.7, 1.0, 1.0, 1.0])
    np.testing.assert_array_equal(sim.params[:, layout.slice("rotor_effectiveness")][:, 0], [0.7, 0.7])
    sim.reset_envs(np.arange(2), start)
    np.testing.assert_array_equal(sim.params, base)  # a reset draws the parameters afresh


def _hover_voltage(sim):
    from multirotor_gym.physics.trim import trim

    return trim(sim.spec).voltage


@pytest.mark.parametrize(
    "name, value, message",
    [
        ("masss", 1.0, "unknown parameter 'masss'"),
        ("nu0", 5.0, "derived from 'mass'"),
        ("rotor_effectiveness", [1.0, 1.0], "4 values"),
        ("rotor_effectiveness", 1.5, r"in \[0, 1\]"),
        ("mass", -1.0, "mass must be"),
        ("mass", math.nan, "finite"),
        ("voltage_min", 20.0, "below voltage_max"),
        ("inertia", [1, 2, 3, 4, 5, 6, 7, 8, 9], "symmetric positive definite"),
    ],
)
def test_set_parameter_rejects_bad_values_and_changes_nothing(name, value, message):
    sim = BatchedSimulation("quad_x", num_envs=2)
    before = sim.params.copy()
    with pytest.raises(ValueError, match=message):
        sim.set_parameter([0, 1], name, value)
    np.testing.assert_array_equal(sim.params, before)
    with pytest.raises(ValueError, match=r"env indices in \[0, 2\)"):
        sim.set_parameter(2, "mass", 1.0)


def test_env_option_weakens_a_rotor_in_every_episode():
    import gymnasium as gym

    import multirotor_gym  # noqa: F401

    weak = gym.make("multirotor_gym/Hover-v0", rotor_effectiveness=[0.7, 1.0, 1.0, 1.0], randomize=0.1).unwrapped
    healthy = gym.make("multirotor_gym/Hover-v0", randomize=0.1).unwrapped
    layout = PARAMETERS.sized(N=4)
    for seed in (0, 1):
        for env in (weak, healthy):
            env.reset(seed=seed)
        np.testing.assert_array_equal(weak.batch.sim.params[0, layout.slice("rotor_effectiveness")], [0.7, 1, 1, 1])
        # Everything else is the same draw of the randomized parameters.
        other = np.ones(layout.size, dtype=bool)
        other[layout.slice("rotor_effectiveness")] = False
        np.testing.assert_array_equal(weak.batch.sim.params[0, other], healthy.batch.sim.params[0, other])
    action = np.zeros(4)
    for _ in range(20):  # the same commands: the weak rotor's side drops, a body rate builds up
        weak.step(action)
        healthy.step(action)
    assert np.linalg.norm(weak.batch.sim.rates[0] - healthy.batch.sim.rates[0]) > 0.1
    with pytest.raises(ValueError, match=r"rotor_effectiveness must be finite and in \[0, 1\]"):
        gym.make("multirotor_gym/Hover-v0", rotor_effectiveness=1.2)
    with pytest.raises(ValueError, match="rotor_effectiveness must be a number or 4 values"):
        gym.make("multirotor_gym/Hover-v0", rotor_effectiveness=[1.0, 1.0])
