"""Truth model of `multirotor_gym.identification.truth` against Model 1 and momentum theory."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from multirotor_gym.identification.truth import (
    blade_element_wrench,
    fit_linear_inflow,
    paper_quad_blade,
    solve_inflow_eq10,
)
from multirotor_gym.physics.compact import compact_regressors
from multirotor_gym.vehicles import presets


def _states(rng, n):
    # Table 2 ranges in SI: u, v in +-18.3 m/s, w in [-18.3, +2.65] m/s, rates +-2 pi rad/s.
    v_air = rng.uniform([-18.3, -18.3, -18.3], [18.3, 18.3, 2.65], (n, 3))
    omega = rng.uniform(-2 * math.pi, 2 * math.pi, (n, 3))
    speeds = rng.uniform(193.0, 711.0, (n, 4))
    return v_air, omega, speeds


def test_eq10_solution_satisfies_eq10_and_momentum_limits():
    rng = np.random.default_rng(1)
    nu0 = 5.3
    v_x = rng.uniform(0, 20, 500)
    v_z = rng.uniform(-nu0 / 2, 20, 500)
    nu = solve_inflow_eq10(nu0, v_x, v_z)
    assert np.all(nu > 0)
    np.testing.assert_allclose(nu * np.sqrt(v_x**2 + (nu + v_z) ** 2), nu0**2, rtol=1e-10)
    # Closed forms: hover nu = nu0; axial climb nu = -v_z/2 + sqrt(v_z^2/4 + nu0^2).
    assert solve_inflow_eq10(nu0, 0.0, 0.0) == pytest.approx(nu0, rel=1e-12)
    climb = np.array([1.0, 5.0, 15.0])
    np.testing.assert_allclose(
        solve_inflow_eq10(nu0, 0.0, climb), -climb / 2 + np.sqrt(climb**2 / 4 + nu0**2), rtol=1e-10
    )
    # Fast forward flight: nu -> nu0^2 / v_x (Glauert's high-speed limit).
    assert solve_inflow_eq10(nu0, 200.0, 0.0) == pytest.approx(nu0**2 / 200.0, rel=1e-3)


@pytest.mark.parametrize("preset", ["quad_x", "quad_x_px4", "quad_plus"])
def test_linear_inflow_reproduces_model1_exactly(preset):
    """With Model 1's own approximations (Eq. 11 inflow, Eq. 27 hub velocity, Eq. 8 small
    angles) the numerical integration equals Model 1 built from the same blade (Eq. 13)."""
    spec = presets.get_vehicle(preset)
    blade = paper_quad_blade()
    c_nux, c_nuz = 0.153, 0.143
    theta = blade.coefficients(spec.rotor_radius, c_nux, c_nuz).to_array()
    v_air, omega, speeds = _states(np.random.default_rng(2), 64)
    truth = blade_element_wrench(
        spec, blade, v_air, omega, speeds, inflow="linear", c_nux=c_nux, c_nuz=c_nuz, hub="eq27"
    )
    model1 = compact_regressors(spec, v_air, omega, speeds) @ theta
    scale = np.abs(model1).max(axis=0)
    np.testing.assert_allclose(truth, model1, rtol=0, atol=1e-10 * scale.max())


def test_eq10_truth_differs_from_model1_by_the_inflow_fit_error():
    """Small-angle Eq. 8 is linear in lambda: per rotor dT = rho pi R^3 Omega (C_sigma/2)
    (nu_lin - nu_eq10). So where the plane of Eq. 11 fits Eq. 10, truth and Model 1 agree
    to within that fit error, and the difference is exactly what the fit error implies."""
    spec = presets.quad_x()
    blade = paper_quad_blade()
    rng = np.random.default_rng(3)
    n = 200
    # Level flight at moderate speed, no rotation: the fit's region (nu0 - C_nux v_x > 0).
    v_air = np.stack([rng.uniform(-8, 8, n), rng.uniform(-8, 8, n), rng.uniform(-2, 2, n)], axis=1)
    omega = np.zeros((n, 3))
    speeds = rng.uniform(300, 600, (n, 4))
    v_x = np.hypot(v_air[:, 0], v_air[:, 1])
    c_nux, c_nuz = fit_linear_inflow(spec.nu0, v_x, -v_air[:, 2])
    assert 0 < c_nux < 1 and 0 < c_nuz < 1
    truth, nu = blade_element_wrench(spec, blade, v_air, omega, speeds, return_inflow=True)
    theta = blade.coefficients(spec.rotor_radius, c_nux, c_nuz).to_array()
    model1 = compact_regressors(spec, v_air, omega, speeds) @ theta
    nu_lin = spec.nu0 - c_nux * v_x - c_nuz * (-v_air[:, 2])
    R = spec.rotor_radius
    dT = spec.air_density * math.pi * R**3 * speeds * blade.c_sigma(R) / 2 * (nu_lin[:, None] - nu)
    # Thrust: F_z = -sum T_i.
    np.testing.assert_allclose(truth[:, 2] - model1[:, 2], -dT.sum(axis=1), rtol=1e-9, atol=1e-9)
    fit_err = np.max(np.abs(nu_lin[:, None] - nu)) / spec.nu0
    assert fit_err < 0.2
    rel = np.abs(truth[:, 2] - model1[:, 2]) / np.abs(model1[:, 2])
    assert rel.max() < fit_err  # thrust error below the relative inflow error


def test_hover_thrust_matches_momentum_theory():
    """At rest the inflow is nu0, and the rotor speed at which blade-element thrust carries
    the weight gives T_i = 2 rho (pi R^2) nu0^2 (momentum theory, Eq. 9 per rotor); the
    speed agrees with the closed-form root of Eq. 8b."""
    spec = presets.quad_x()
    blade = paper_quad_blade()
    zero = np.zeros(3)

    def thrust(omega_r):
        return -blade_element_wrench(spec, blade, zero, zero, np.full(4, omega_r))[2]

    omega_h = brentq(lambda om: thrust(om) - spec.weight, 100.0, 1000.0, xtol=1e-10)
    _, nu = blade_element_wrench(spec, blade, zero, zero, np.full(4, omega_h), return_inflow=True)
    np.testing.assert_allclose(nu, spec.nu0, rtol=1e-12)
    t_rotor = thrust(omega_h) / 4
    assert t_rotor == pytest.approx(2 * spec.air_density * math.pi * spec.rotor_radius**2 * spec.nu0**2, rel=1e-9)
    # Eq. 8b at mu_x = 0: C_T = C_sigma (C_theta1 - lambda/2); quadratic in Omega.
    R, rho = spec.rotor_radius, spec.air_density
    cs = blade.c_sigma(R)
    ct1 = blade.theta_0 / 3 + blade.theta_tw / 4
    a2, a1, a0 = rho * math.pi * R**4 * cs * ct1, -rho * math.pi * R**3 * cs * spec.nu0 / 2, -t_rotor
    omega_closed = (-a1 + math.sqrt(a1**2 - 4 * a2 * a0)) / (2 * a2)
    assert omega_h == pytest.approx(omega_closed, rel=1e-9)
    assert 350 < omega_h < 420  # near Table 9's 381.5 rad/s (errata note)


def test_truth_is_batched_and_symmetric():
    spec = presets.quad_x()
    blade = paper_quad_blade()
    v_air, omega, speeds = _states(np.random.default_rng(4), 12)
    batch = blade_element_wrench(spec, blade, v_air.reshape(3, 4, 3), omega.reshape(3, 4, 3), speeds.reshape(3, 4, 4))
    single = np.stack([blade_element_wrench(spec, blade, v_air[k], omega[k], speeds[k]) for k in range(12)])
    np.testing.assert_allclose(batch.reshape(12, 6), single, rtol=1e-12, atol=1e-10)
    # Flying sideways at equal rotor speeds: the H-force opposes the airspeed.
    w = blade_element_wrench(spec, blade, [0.0, 6.0, 0.0], np.zeros(3), np.full(4, 400.0))
    assert w[1] < 0 and abs(w[0]) < 1e-9 * abs(w[1])
    with pytest.raises(ValueError, match="rotor_speed"):
        blade_element_wrench(spec, blade, np.zeros(3), np.zeros(3), [-1.0, 400, 400, 400])
