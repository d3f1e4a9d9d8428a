"""Conservation laws of the rigid body + rotor model, checked from first principles.

"Vacuum" = every aerodynamic coefficient and the airframe drag set to zero in the
packed parameters, so only gravity, motor torques and rotor reactions remain.
"""

from __future__ import annotations

import numpy as np
import pytest

from multirotor_gym import get_vehicle
from multirotor_gym.physics import make_state, pack_params, quat_to_rotation, rotor_torque, step
from multirotor_gym.physics.motor import electrical_power, motor_current
from multirotor_gym.physics.params import COEF, DRAG_AREA, RATE_DAMPING, ROTORS
from multirotor_gym.physics.state import POSITION, QUATERNION, RATES, ROTOR_SPEED, VELOCITY


def vacuum_params(spec):
    prm = pack_params(spec).copy()
    prm[COEF:ROTORS] = 0.0
    prm[DRAG_AREA : DRAG_AREA + 3] = 0.0
    prm[RATE_DAMPING : RATE_DAMPING + 3] = 0.0
    return prm


def angular_momentum_world(spec, state):
    """H = R (I omega + J_z sum_i sigma_i Omega_i b3): body plus rotor spin."""
    rot = quat_to_rotation(state[..., QUATERNION])
    h_body = state[..., RATES] @ spec.inertia.T
    h_body[..., 2] += spec.spin_inertia * (state[..., ROTOR_SPEED] * spec.spin_directions).sum(-1)
    return np.einsum("...ij,...j->...i", rot, h_body)


@pytest.mark.parametrize("name", ["quad_x", "quad_plus", "hex"])
def test_free_fall_with_rotors_stopped(name):
    spec = get_vehicle(name)
    prm = vacuum_params(spec)
    rng = np.random.default_rng(0)
    q0 = rng.normal(size=4)
    v_body = np.array([1.0, -2.0, 0.5])
    x0 = make_state(
        spec.num_rotors, position=[3.0, -1.0, -50.0], velocity=v_body, quaternion=q0, rates=[0.3, -0.2, 0.5]
    )
    v_world0 = quat_to_rotation(x0[QUATERNION]) @ v_body
    x = x0
    dt, t_end = 0.002, 2.0
    for _ in range(int(round(t_end / dt))):
        x = step(spec, x, np.zeros(spec.num_rotors), dt, params=prm)
    g = np.array([0.0, 0.0, spec.gravity])
    expected_pos = x0[POSITION] + v_world0 * t_end + 0.5 * g * t_end**2
    np.testing.assert_allclose(x[POSITION], expected_pos, atol=1e-9)
    v_world = quat_to_rotation(x[QUATERNION]) @ x[VELOCITY]
    np.testing.assert_allclose(v_world, v_world0 + g * t_end, atol=1e-9)
    np.testing.assert_array_equal(x[ROTOR_SPEED], 0.0)


@pytest.mark.parametrize("name", ["quad_x", "quad_x_px4", "hex"])
def test_angular_momentum_conserved_in_vacuum_while_motors_spin(name):
    """Differential spin-up and spin-down moves angular momentum between rotors
    and airframe; the total (Eq. 25 reaction terms) must stay constant."""
    spec = get_vehicle(name)
    prm = vacuum_params(spec)
    n = spec.num_rotors
    x = make_state(n, quaternion=[0.9, 0.1, -0.3, 0.2], rates=[1.0, -0.7, 2.0], rotor_speed=np.linspace(200, 500, n))
    h0 = angular_momentum_world(spec, x)
    spin_before = (x[ROTOR_SPEED] * spec.spin_directions).sum()
    dt = 0.001
    phase = np.arange(n)
    for k in range(2000):
        t = k * dt
        volts = 8.0 + 7.0 * np.sin(2 * np.pi * 1.3 * t + phase)  # large differential voltages
        x = step(spec, x, volts, dt, params=prm)
    h1 = angular_momentum_world(spec, x)
    spin_after = (x[ROTOR_SPEED] * spec.spin_directions).sum()
    assert abs(spin_after - spin_before) > 100.0  # the rotors really did exchange momentum
    np.testing.assert_allclose(h1, h0, rtol=0, atol=1e-9 * np.linalg.norm(h0))


def test_torque_free_tumbling_keeps_rotational_energy():
    """Rotors stopped, vacuum: Euler's equations conserve 1/2 w.I w and |H|."""
    spec = get_vehicle("quad_x").replace(
        inertia=np.array([[0.06, 0.004, 0.0], [0.004, 0.09, 0.001], [0.0, 0.001, 0.13]])
    )
    prm = vacuum_params(spec)
    x = make_state(4, rates=[2.0, 0.05, 1.0])  # near the intermediate axis: strongly non-trivial motion

    def energy(s):
        return 0.5 * s[RATES] @ spec.inertia @ s[RATES]

    e0, h0 = energy(x), np.linalg.norm(angular_momentum_world(spec, x))
    w0 = x[RATES].copy()
    for _ in range(3000):
        x = step(spec, x, np.zeros(4), 0.001, params=prm)
    assert np.linalg.norm(x[RATES] - w0) > 0.5  # the rates did change a lot
    assert energy(x) == pytest.approx(e0, rel=1e-9)
    assert np.linalg.norm(angular_momentum_world(spec, x)) == pytest.approx(h0, rel=1e-9)


def test_motor_energy_bookkeeping():
    """Electrical energy in = copper loss + rotor kinetic energy gained + aerodynamic
    work done by the rotors (Eq. 16a-b with k_t = k_v), over a throttle transient."""
    spec = get_vehicle("quad_x")
    assert spec.k_t == spec.k_v
    from multirotor_gym.physics import trim

    x = trim(spec).state
    dt = 1e-4
    e_in = e_loss = e_aero = 0.0
    ke0 = 0.5 * spec.spin_inertia * (x[ROTOR_SPEED] ** 2).sum()

    def powers(state, volts):
        omega_r = state[ROTOR_SPEED]
        v_air = state[VELOCITY]
        q_aero = rotor_torque(spec, v_air, state[RATES], omega_r)
        i = motor_current(spec, omega_r, volts)
        return electrical_power(spec, omega_r, volts).sum(), (i**2 * spec.R_m).sum(), -(q_aero * omega_r).sum()

    volts = np.array([11.0, 6.0, 10.0, 7.0])
    p_prev = powers(x, volts)
    for _ in range(3000):  # 0.3 s, trapezoidal quadrature of the powers
        x = step(spec, x, volts, dt)
        p_now = powers(x, volts)
        e_in += 0.5 * dt * (p_prev[0] + p_now[0])
        e_loss += 0.5 * dt * (p_prev[1] + p_now[1])
        e_aero += 0.5 * dt * (p_prev[2] + p_now[2])
        p_prev = p_now
    ke1 = 0.5 * spec.spin_inertia * (x[ROTOR_SPEED] ** 2).sum()
    assert abs(ke1 - ke0) > 1.0
    # Exact for Eq. 17 up to the trapezoidal quadrature error.
    assert e_in == pytest.approx(e_loss + (ke1 - ke0) + e_aero, rel=1e-6)
