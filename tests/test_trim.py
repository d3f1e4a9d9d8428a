"""Trim: hover against the analytic thrust balance, forward flight against the
paper's description of Fig. 9 (thrust loss with airspeed)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from multirotor_gym import get_vehicle
from multirotor_gym.physics import compact_regressors, hover_speed_estimate, step, trim
from multirotor_gym.vehicles import RotorRig


def test_quad_x_hover_matches_paper_numbers():
    spec = get_vehicle("quad_x")
    result = trim(spec)
    assert result.success and result.feasible
    # Errata note: hover Omega = 381.5 rad/s for Table 9 with m = 2.79 kg.
    np.testing.assert_allclose(result.rotor_speed, 381.5, rtol=5e-3)
    # Thrust balance computed here from Eq. 15c at rest, T_i = rho pi R^2 (CT0 R^2 W^2 - CTmu0 R nu0 W).
    c, rho, R = spec.coefficients, spec.air_density, spec.rotor_radius
    om = result.rotor_speed
    thrust = rho * math.pi * R**2 * (c.CT0 * R**2 * om**2 - c.CTmu0 * R * spec.nu0 * om)
    assert thrust.sum() == pytest.approx(spec.mass * spec.gravity, rel=1e-9)
    np.testing.assert_allclose(result.thrust, thrust.sum(), rtol=1e-9)
    # Hover torque 0.130 N m per rotor and 7.5-8.5 V (vehicles.md check line).
    np.testing.assert_allclose(-result.rotor_torque, 0.130, rtol=0.01)
    assert np.all((result.voltage > 7.5) & (result.voltage < 8.5))
    assert result.roll == pytest.approx(0, abs=1e-10) and result.pitch == pytest.approx(0, abs=1e-10)
    # Momentum theory: figure of merit T nu0 / (Q Omega) per rotor below 1 (the errata
    # note: the identified C_Qmu0 would push it above 1, so the preset zeroes it).
    merit = (thrust * spec.nu0) / (-result.rotor_torque * om)
    assert np.all((merit > 0.6) & (merit < 0.8)), merit


@pytest.mark.parametrize("name", ["quad_x", "quad_plus", "hex", "quad_x_10in"])
def test_hover_trim_is_the_analytic_balance(name):
    """Hover rotor speeds are all equal (the spread penalty picks the even solution
    for N > 4) and equal the closed-form root of Eq. 15c at rest."""
    spec = get_vehicle(name)
    result = trim(spec)
    assert result.success and result.feasible
    np.testing.assert_allclose(result.rotor_speed, hover_speed_estimate(spec), rtol=1e-8)


def test_hover_check_agrees_with_trim():
    """VehicleSpec's hover check (T/W at voltage_max > 1) and trim agree on where
    hover stops being feasible: just above the threshold voltage trim is feasible,
    just below it (a RotorRig, which skips the check) trim needs more than V_max."""
    spec = get_vehicle("quad_x")
    hover_voltage = float(trim(spec).voltage.max())
    above = spec.replace(voltage_max=hover_voltage * 1.001)
    assert 1.0 < above.thrust_to_weight < 1.01
    assert trim(above).feasible
    with pytest.raises(ValueError, match="cannot hover"):
        spec.replace(voltage_max=hover_voltage * 0.999)
    rig = RotorRig.from_spec(spec)
    below = rig.replace(voltage_max=hover_voltage * 0.999)
    assert 0.99 < below.thrust_to_weight < 1.0
    assert not trim(below).feasible


@pytest.mark.parametrize("name", ["quad_x", "quad_plus", "hex", "quad_x_10in"])
def test_trim_is_an_equilibrium(name):
    """Integrating the full dynamics from a trim with its voltages stays put."""
    spec = get_vehicle(name)
    for airspeed in (0.0, 12.0):
        result = trim(spec, airspeed, yaw=0.4)
        assert result.success and result.feasible
        x = result.state
        for _ in range(100):  # 1 s
            x = step(spec, x, result.voltage, 0.002, substeps=5)
        np.testing.assert_allclose(x[3:6], result.body_velocity, atol=1e-6)
        np.testing.assert_allclose(x[10:13], 0.0, atol=1e-6)
        np.testing.assert_allclose(x[13:], result.rotor_speed, rtol=1e-7)
        assert abs(x[2] - result.state[2]) < 1e-6  # level flight


def test_forward_flight_thrust_loss():
    """Fig. 9: the C_Tmuz (N w dt - Delta_nu_Z) term grows in magnitude with airspeed
    and reduces thrust, so level flight needs more rotor speed at high speed."""
    spec = get_vehicle("quad_x")
    speeds = [0.0, 4.0, 8.0, 12.0, 15.0, 18.0]
    results = [trim(spec, v) for v in speeds]
    assert all(r.success and r.feasible for r in results)
    col = 8  # CTmuz in COEFFICIENT_NAMES
    ctmuz_thrust = []
    for r in results:
        H = compact_regressors(spec, r.body_velocity, np.zeros(3), r.rotor_speed)
        ctmuz_thrust.append(H[2, col] * spec.coefficients.CTmuz)  # F_z part (down positive)
    ctmuz_thrust = np.array(ctmuz_thrust)
    assert np.all(np.diff(ctmuz_thrust) > 0)  # more and more downward (thrust lost)
    assert ctmuz_thrust[-1] > 0.1 * spec.weight
    mean_speed = np.array([r.rotor_speed.mean() for r in results])
    assert mean_speed[-1] > 1.05 * mean_speed[0]
    pitch = np.array([r.pitch for r in results])
    assert np.all(np.diff(pitch) < 0)  # nose down more and more (NED: negative pitch)


def test_trim_rejects_airspeed_outside_envelope():
    spec = get_vehicle("quad_x")
    with pytest.raises(ValueError, match="airspeed must be in"):
        trim(spec, 25.0)
    with pytest.raises(ValueError, match="airspeed must be in"):
        trim(spec, float("nan"))
    with pytest.raises(ValueError, match="unknown model"):
        trim(spec, 1.0, model="model9")
