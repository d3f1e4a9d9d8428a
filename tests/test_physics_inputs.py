"""Bad input to the public physics functions gets a clear error; a diverging
state comes back non-finite instead of raising."""

from __future__ import annotations

import numpy as np
import pytest

from multirotor_gym import get_vehicle
from multirotor_gym.physics import compact_wrench, make_state, rotor_torque, rotor_wrench, state_derivative, step, trim


@pytest.fixture(scope="module")
def spec():
    return get_vehicle("quad_x")


def test_wrench_shape_and_value_errors(spec):
    ok = dict(v_air=np.zeros(3), omega=np.zeros(3), rotor_speed=np.full(4, 400.0), rotor_accel=np.zeros(4))
    for fn in (rotor_wrench, compact_wrench):
        with pytest.raises(ValueError, match="rotor_speed must have last axis of length 4"):
            fn(spec, ok["v_air"], ok["omega"], np.full(6, 400.0), ok["rotor_accel"])
        with pytest.raises(ValueError, match="v_air must have last axis of length 3"):
            fn(spec, np.zeros(2), ok["omega"], ok["rotor_speed"], ok["rotor_accel"])
        with pytest.raises(ValueError, match="omega contains NaN or inf"):
            fn(spec, ok["v_air"], [0.0, np.nan, 0.0], ok["rotor_speed"], ok["rotor_accel"])
        with pytest.raises(ValueError, match="unknown model 'model4'"):
            fn(spec, *ok.values(), model="model4")
    with pytest.raises(ValueError, match="leading \\(batch\\) axes do not broadcast"):
        rotor_wrench(spec, np.zeros((5, 3)), np.zeros((4, 3)), ok["rotor_speed"], ok["rotor_accel"])
    with pytest.raises(ValueError, match="rotor_speed must have last axis"):
        rotor_torque(spec, ok["v_air"], ok["omega"], np.full(3, 1.0))


def test_step_errors(spec):
    x = trim(spec).state
    with pytest.raises(ValueError, match="state must have last axis 17"):
        step(spec, x[:-1], np.zeros(4), 0.002)
    with pytest.raises(ValueError, match="voltage must have last axis of length 4"):
        step(spec, x, np.zeros(3), 0.002)
    with pytest.raises(ValueError, match="voltage contains NaN or inf"):
        step(spec, x, [8.0, np.inf, 8.0, 8.0], 0.002)
    with pytest.raises(ValueError, match="dt must be finite and > 0"):
        step(spec, x, np.zeros(4), 0.0)
    with pytest.raises(ValueError, match="substeps must be an integer >= 1"):
        step(spec, x, np.zeros(4), 0.002, substeps=0)
    with pytest.raises(ValueError, match="wind must have last axis of length 3"):
        step(spec, x, np.zeros(4), 0.002, wind=np.zeros(2))
    with pytest.raises(ValueError, match="quaternion must be non-zero"):
        make_state(4, quaternion=[0, 0, 0, 0])


def test_step_does_not_modify_its_input(spec):
    x = trim(spec).state
    before = x.copy()
    out = step(spec, x, np.full(4, 12.0), 0.002, substeps=5)
    np.testing.assert_array_equal(x, before)
    # 12 V is above every rotor's hover voltage (about 7.85 V): the step really ran.
    assert np.all(trim(spec).voltage < 12.0)
    assert np.all(out[13:] > before[13:] + 1.0)


def test_voltage_is_clipped_and_rotors_do_not_reverse(spec):
    x = trim(spec).state
    high = step(spec, x, np.full(4, 100.0), 0.002, substeps=10)
    at_limit = step(spec, x, np.full(4, spec.voltage_max), 0.002, substeps=10)
    np.testing.assert_array_equal(high, at_limit)
    low = x
    for _ in range(100):  # 2 s at zero volts while falling: rotors spin down, never below 0
        low = step(spec, low, np.zeros(4), 0.002, substeps=10)
        assert np.all(low[13:] >= 0.0)
    assert low[5] > 10.0  # falling (body w, down) ...
    assert np.all(low[13:] < 0.5 * x[13:])  # ... with the rotors well below hover speed (windmilling)


def test_divergence_returns_non_finite_not_an_exception(spec):
    x = trim(spec).state.copy()
    x[10:13] = 1e200  # absurd rates overflow during the step
    out = step(spec, x, np.full(4, 8.0), 0.002)
    assert not np.all(np.isfinite(out))
    # The same state at its trim voltages is an equilibrium: every derivative ~ 0.
    hover = trim(spec)
    d = state_derivative(spec, hover.state, hover.voltage)
    assert d.shape == (17,)
    np.testing.assert_allclose(d, 0.0, atol=1e-9)
