"""Eq. 8 (and through it Eqs. 12-15) against an independent blade-element integration.

The reference below integrates the loads of blade elements numerically over span
(Gauss-Legendre) and azimuth (uniform, exact for the low harmonics present),
with the assumptions the paper states for Eq. 8: rigid linearly twisted blades
(Assumption 2), uniform inflow, small inflow angles, constant profile drag, no
radial-flow drag and no reverse-flow correction. It shares no code with the
package: the package's path is blade geometry -> Eq. 13 coefficients ->
Eq. 15 loads (-> Eq. 14 frame change), evaluated by `rotor_wrench`.

Geometry of the reference: rotor frame r1 along the rotor-plane airspeed, r3 up
(= -b3). The paper's isolated rotor turns counter-clockwise seen from above
(about +r3), i.e. sigma = -1 in the body frame; blade azimuth psi from r1 towards r2.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from multirotor_gym import RotorCoefficients
from multirotor_gym.physics import rotor_torque, rotor_wrench
from multirotor_gym.vehicles import RotorRig

RHO = 1.225
R = 0.1778
N_B = 2
CHORD = 0.032
A_LIFT = 5.7
THETA_0 = 0.26
THETA_TW = -0.12
CD = 0.011
C_NUX = 0.153
C_NUZ = 0.143
NU0 = 5.0


def blade_element_loads(omega, v_x, v_z, nu):
    """Rotor-frame force (H, S, T) and hub moment (Rr, P, Q) by numerical integration."""
    r_nodes, r_weights = np.polynomial.legendre.leggauss(24)
    r = 0.5 * R * (r_nodes + 1.0)
    wr = 0.5 * R * r_weights
    psi = np.linspace(0.0, 2.0 * math.pi, 96, endpoint=False)
    rr, pp = np.meshgrid(r, psi, indexing="ij")
    theta = THETA_0 + THETA_TW * rr / R
    # Relative air velocity at the element: still air with the induced flow -nu r3,
    # minus the hub velocity (v_x, 0, v_z) and the blade velocity Omega r e_psi.
    e_psi = np.stack([-np.sin(pp), np.cos(pp), np.zeros_like(pp)], axis=-1)
    e_r = np.stack([np.cos(pp), np.sin(pp), np.zeros_like(pp)], axis=-1)
    rel = np.array([0.0, 0.0, -nu]) - np.array([v_x, 0.0, v_z]) - omega * rr[..., None] * e_psi
    u_t = -(rel * e_psi).sum(-1)  # flow against the blade's motion
    u_p = -rel[..., 2]  # flow down through the disk
    q_dyn = 0.5 * RHO * CHORD
    lift = q_dyn * A_LIFT * (theta * u_t**2 - u_p * u_t)  # per unit span, small angles
    # In-plane force opposing the blade motion: induced (lift tilted by phi = U_P/U_T) + profile drag.
    in_plane = q_dyn * A_LIFT * (theta * u_t * u_p - u_p**2) + q_dyn * CD * u_t**2
    r3 = np.array([0.0, 0.0, 1.0])
    df = lift[..., None] * r3 - in_plane[..., None] * e_psi
    dm = np.cross(rr[..., None] * e_r, df)
    weights = (wr[:, None] * np.ones_like(pp))[..., None] / psi.size * N_B
    force = (df * weights).sum(axis=(0, 1))
    moment = (dm * weights).sum(axis=(0, 1))
    return force, moment


def single_rotor_spec():
    c_sigma = N_B * CHORD * A_LIFT / (2 * math.pi * R)
    coeffs = RotorCoefficients.from_blade_geometry(
        C_sigma=c_sigma, theta_0=THETA_0, theta_tw=THETA_TW, C_nux=C_NUX, C_nuz=C_NUZ, cbar_d=CD, a=A_LIFT
    )
    g = 9.80665
    mass = NU0**2 * 2 * RHO * math.pi * R**2 / g  # Eq. 9 inverted so that nu0 = NU0
    return RotorRig(
        mass=mass,
        inertia=np.eye(3) * 0.01,
        rotor_positions=[[0.0, 0.0, 0.0]],
        spin_directions=[-1],
        rotor_radius=R,
        coefficients=coeffs,
        k_v=0.02,
        k_t=0.02,
        R_m=0.1,
        spin_inertia=1e-4,
        voltage_min=0.0,
        voltage_max=20.0,
        air_density=RHO,
        gravity=g,
        blade_count=N_B,
    )


CASES = [
    # omega [rad/s], v_x [m/s], v_z (ascent) [m/s], beta_f [rad]
    (400.0, 0.0, 0.0, 0.0),
    (400.0, 6.0, 0.0, 0.0),
    (520.0, 12.0, -2.0, 0.7),
    (300.0, 15.0, 1.5, -2.1),
    (650.0, 3.0, -4.0, 2.9),
    (450.0, 0.0, 2.0, 0.0),
]


@pytest.mark.parametrize("omega, v_x, v_z, beta", CASES)
def test_eq15_matches_blade_element_integration(omega, v_x, v_z, beta):
    spec = single_rotor_spec()
    assert spec.nu0 == pytest.approx(NU0, rel=1e-12)
    nu = NU0 - C_NUX * v_x - C_NUZ * v_z  # Eq. 11
    force_r, moment_r = blade_element_loads(omega, v_x, v_z, nu)
    H, S, T = force_r
    Rr, P, Q = moment_r
    scale_f = abs(T)
    scale_m = abs(Q) + abs(Rr)
    # Assumption 2a/2d: no side force and no pitching moment in the rotor frame.
    assert abs(S) < 1e-12 * scale_f and abs(P) < 1e-12 * scale_m

    # Body-axis hub velocity of Eq. 2 and loads of Eq. 14 (with errata 1, w = -v_z).
    u, v, w = v_x * math.cos(beta), -v_x * math.sin(beta), -v_z
    force, moment = rotor_wrench(spec, [u, v, w], [0.0, 0.0, 0.0], [omega], [0.0])
    expected_force = [H * math.cos(beta), -H * math.sin(beta), -T]
    # sigma = -1: M_r = -sigma [L_r, M_r, N_r] = [R cos b, -R sin b, -Q] (Eqs. 14, 19).
    expected_moment = [Rr * math.cos(beta), -Rr * math.sin(beta), -Q]
    np.testing.assert_allclose(force, expected_force, rtol=0, atol=1e-10 * scale_f)
    np.testing.assert_allclose(moment, expected_moment, rtol=0, atol=1e-10 * scale_m)
    assert rotor_torque(spec, [u, v, w], [0.0, 0.0, 0.0], [omega])[0] == pytest.approx(Q, rel=1e-10)


def test_blade_element_signs_are_physical():
    """Independent of the package: drag opposes motion, thrust is up, torque brakes."""
    force, moment = blade_element_loads(400.0, 8.0, 0.0, NU0)
    H, _, T = force
    _, _, Q = moment
    assert T > 0 and H < 0 and Q < 0
