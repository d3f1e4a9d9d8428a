"""Named vehicle presets (data only) and rotor layout helpers.

Confidence marks follow ``shared/notes/vehicles.md``: [H] read from the paper or a
public model file, [M] derived from cited numbers, [L] engineering estimate.
"""

from __future__ import annotations

import difflib
import math
import os
from collections.abc import Callable

import numpy as np

from multirotor_gym.vehicles import validation as V
from multirotor_gym.vehicles.coefficients import RotorCoefficients
from multirotor_gym.vehicles.spec import SEA_LEVEL_AIR_DENSITY, STANDARD_GRAVITY, RotorRig, VehicleSpec

# Linear inflow slopes fitted to Eq. 10 over the Table 2 domain with the
# intercept fixed at nu0 (vehicles.md) [M].
TABLE9_C_NUX = 0.153
TABLE9_C_NUZ = 0.143


def regular_layout(
    num_rotors: int,
    arm_length: float,
    height: float,
    first_angle_deg: float,
    first_spin: int = 1,
) -> tuple[np.ndarray, np.ndarray]:
    """Hub positions and spin directions of a regular, alternating layout (Assumption 4).

    Rotors are numbered clockwise seen from above (increasing arm angle
    theta_i from b1 towards b2), starting at ``first_angle_deg``; spins alternate
    starting with ``first_spin``. Hubs sit ``height`` above the CG (z_i = -h).
    """
    if not isinstance(num_rotors, (int, np.integer)) or isinstance(num_rotors, bool):
        raise TypeError(f"num_rotors must be an even integer >= 4, got {num_rotors!r} ({type(num_rotors).__name__})")
    if num_rotors < 4 or num_rotors % 2:
        raise ValueError(f"num_rotors must be an even number >= 4, got {num_rotors}")
    arm_length = V.real("arm_length", arm_length, "m", positive=True)
    height = V.real("height", height, "m")
    first_angle_deg = V.real("first_angle_deg", first_angle_deg, "deg")
    if isinstance(first_spin, bool) or first_spin not in (-1, 1):
        raise ValueError(f"first_spin must be -1 or +1, got {first_spin!r}")
    theta = np.deg2rad(first_angle_deg) + 2 * np.pi * np.arange(num_rotors) / num_rotors
    positions = np.stack([arm_length * np.cos(theta), arm_length * np.sin(theta), np.full(num_rotors, -height)], axis=1)
    sigma = first_spin * (-1.0) ** np.arange(num_rotors)
    return positions, sigma


def table9_coefficients() -> RotorCoefficients:
    """Rotor coefficients of the paper's 14-inch rotor: Table 9 plus derived Model 1 terms.

    [H] from Table 9 (Model 3 MMR estimates): CHmux, CHmu0mux, CHmuxmuz, CT0,
    CTmu0, CTmux2 (printed "C_Tmuz^2", errata 9), CTmuz, CRmux, CQ0, CQmuz, CQmuz2.
    CQmuz and CQmuz2 are not statistically significant (P > 0.5) but are the
    published estimates and are kept.

    Set to zero: CQmu0 (identified -5.12e-3, not significant; with it the rotor's
    figure of merit exceeds 1, errata note). Table 9's CQ0 therefore carries the
    whole hover torque (0.130 N m per rotor at 381.5 rad/s); for the same reason
    the other hover-inflow torque terms CQmu02, CQmu0mux, CQmu0muz are zero.

    [M] derived from Eq. 13 with the linear inflow slopes C_nux = 0.153,
    C_nuz = 0.143 and C_sigma = 2 CTmu0 (Eq. 13b), each as the ratio of the
    missing coefficient to an identified sibling with the same blade factor:
      CHmux2   = CHmu0mux C_nux              (13a: C_sigma C_theta2 C_nux)
      CTmux    = CTmu0 C_nux                 (13b: C_sigma C_nux / 2)
      CRmu0mux = C_sigma / 4                 (13c)
      CRmux2   = CRmu0mux C_nux              (13c)
      CRmuxmuz = CRmu0mux (C_nuz - 1)        (13c)
      CQmux    = CT0 C_nux                   (13d: C_sigma C_theta1 C_nux, C_sigma C_theta1 = CT0)
      CQmux2   = CQ0 - C_sigma C_nux^2 / 2   (13d, CQ0 = C_sigma cbar_d / (4 a))
      CQmuxmuz = C_sigma C_nux (C_nuz - 1)   (13d)
    """
    ch_mu0mux, ct0, ct_mu0, cq0 = 6.65e-2, 1.48e-2, 3.29e-2, 1.31e-3
    c_sigma = 2.0 * ct_mu0
    cnx, cnz = TABLE9_C_NUX, TABLE9_C_NUZ
    cr_mu0mux = 0.25 * c_sigma
    return RotorCoefficients(
        CHmux=6.38e-3,
        CHmu0mux=ch_mu0mux,
        CHmux2=ch_mu0mux * cnx,
        CHmuxmuz=-1.05e-2,
        CT0=ct0,
        CTmu0=ct_mu0,
        CTmux=ct_mu0 * cnx,
        CTmux2=4.57e-2,
        CTmuz=-7.05e-2,
        CRmux=1.14e-2,
        CRmu0mux=cr_mu0mux,
        CRmux2=cr_mu0mux * cnx,
        CRmuxmuz=cr_mu0mux * (cnz - 1.0),
        CQ0=cq0,
        CQmu0=0.0,
        CQmux=ct0 * cnx,
        CQmuz=-3.49e-4,
        CQmu02=0.0,
        CQmux2=cq0 - 0.5 * c_sigma * cnx**2,
        CQmuz2=6.22e-2,
        CQmu0mux=0.0,
        CQmu0muz=0.0,
        CQmuxmuz=c_sigma * cnx * (cnz - 1.0),
    )


def _diag(ixx: float, iyy: float, izz: float) -> np.ndarray:
    return np.diag([ixx, iyy, izz])


# Motor of the 14-inch vehicles [L]: 540 rpm/V -> k_v = k_t = 60 / (2 pi 540) V s/rad.
_KV_540 = 60.0 / (2.0 * math.pi * 540.0)
_KV_920 = 60.0 / (2.0 * math.pi * 920.0)
_4S_FULL = 16.8  # V, 4S LiPo fully charged [L]


def quad_x(spin: str = "paper") -> VehicleSpec:
    """The paper's 14-inch quadrotor (SUI Endurance class) in X layout. Default preset.

    Estimates [L]: arm 0.34 m, rotor height 0.05 m, inertia (0.060, 0.060,
    0.110) kg m^2, J_z = 2.0e-4 kg m^2, motor 540 rpm/V with R_m = 0.15 ohm, 4S
    battery (0 to 16.8 V), airframe C_D A = 0.025 m^2 per axis, layout X [H/L].
    Derived [M]: mass 2.79 kg from nu0 = 5.30 m/s (Table 2 and Eq. 9), two blades,
    the Model 1 coefficients listed in `table9_coefficients`.
    From the paper [H]: R = 0.1778 m (14 in) and the Table 9 coefficients.

    ``spin="paper"``: front-right and rear-left rotors clockwise from above (the
    paper's Delta_nu rows, s = +1); ``spin="px4"``: front-right counter-clockwise
    (PX4/ArduPilot, s = -1). Rotor 0 is front-right, numbering clockwise.
    """
    first_spin = {"paper": 1, "px4": -1}.get(spin)
    if first_spin is None:
        raise ValueError(f"spin must be 'paper' or 'px4', got {spin!r}")
    positions, sigma = regular_layout(4, 0.34, 0.05, 45.0, first_spin)
    return VehicleSpec(
        name="quad_x" if spin == "paper" else "quad_x_px4",
        description="Paper's 14-inch quad (Table 9 rotor), X layout; estimates: see docstring of presets.quad_x",
        mass=2.79,
        inertia=_diag(0.060, 0.060, 0.110),
        rotor_positions=positions,
        spin_directions=sigma,
        rotor_radius=0.1778,
        blade_count=2,
        coefficients=table9_coefficients(),
        air_density=SEA_LEVEL_AIR_DENSITY,
        gravity=STANDARD_GRAVITY,
        k_v=_KV_540,
        k_t=_KV_540,
        R_m=0.15,
        spin_inertia=2.0e-4,
        voltage_min=0.0,
        voltage_max=_4S_FULL,
        drag_area=np.full(3, 0.025),
        rate_damping=np.zeros(3),
    )


def quad_plus() -> VehicleSpec:
    """The `quad_x` vehicle with its arms in + layout (same estimates as `quad_x`).

    Rotor 0 is the front arm, numbering clockwise; front and rear rotors spin
    clockwise seen from above (the paper's quadrotor+ rows, c = +1).
    """
    positions, sigma = regular_layout(4, 0.34, 0.05, 0.0, 1)
    return quad_x().replace(
        name="quad_plus",
        description="Paper's 14-inch quad in + layout; estimates as quad_x",
        rotor_positions=positions,
        spin_directions=sigma,
    )


def hex_x() -> VehicleSpec:
    """A 14-inch hexarotor with the `quad_x` rotor and motor (all airframe numbers [L]).

    Estimates [L]: mass 3.6 kg, arm 0.42 m (adjacent hubs 0.42 m apart > 2R),
    inertia (0.12, 0.12, 0.23) kg m^2, rotor height 0.05 m, C_D A = 0.035 m^2.
    Rotor coefficients reuse Table 9 (geometrically similar rotor) [M].
    Rotor 0 at +30 deg (front-right), numbering clockwise, spins alternating from
    clockwise.
    """
    positions, sigma = regular_layout(6, 0.42, 0.05, 30.0, 1)
    return quad_x().replace(
        name="hex",
        description="14-inch hexarotor; airframe estimates [L], rotor from Table 9",
        mass=3.6,
        inertia=_diag(0.12, 0.12, 0.23),
        rotor_positions=positions,
        spin_directions=sigma,
        drag_area=np.full(3, 0.035),
    )


def quad_x_10in() -> VehicleSpec:
    """A 10-inch quad X of the PX4 Iris class.

    [H] inertia (0.029125, 0.029125, 0.055225) kg m^2 (Iris model file).
    [M] J_z = 2.7e-5 kg m^2; Table 9 rotor coefficients reused for a geometrically
    similar 10-inch rotor. [L] mass 1.5 kg, arm 0.25 m, R = 0.127 m, height
    0.04 m, motor 920 rpm/V (k_v = 0.0104 V s/rad), R_m = 0.11 ohm, 4S battery,
    C_D A = 0.012 m^2.
    """
    positions, sigma = regular_layout(4, 0.25, 0.04, 45.0, 1)
    return quad_x().replace(
        name="quad_x_10in",
        description="10-inch quad X (Iris class); see docstring of presets.quad_x_10in",
        mass=1.5,
        inertia=_diag(0.029125, 0.029125, 0.055225),
        rotor_positions=positions,
        spin_directions=sigma,
        rotor_radius=0.127,
        k_v=_KV_920,
        k_t=_KV_920,
        R_m=0.11,
        spin_inertia=2.7e-5,
        drag_area=np.full(3, 0.012),
    )


_PRESETS: dict[str, Callable[[], VehicleSpec]] = {
    "quad_x": quad_x,
    "quad_x_px4": lambda: quad_x(spin="px4"),
    "quad_plus": quad_plus,
    "hex": hex_x,
    "quad_x_10in": quad_x_10in,
}

DEFAULT_VEHICLE = "quad_x"


def list_vehicles() -> list[str]:
    """Names accepted by `get_vehicle`."""
    return list(_PRESETS)


def get_vehicle(name: str | os.PathLike | VehicleSpec = DEFAULT_VEHICLE) -> VehicleSpec:
    """A preset by name, a spec passed through, or a spec loaded from a ``.toml`` path.

    A `RotorRig` (test stand) is refused: it is not a flyable vehicle."""
    if isinstance(name, RotorRig):
        raise TypeError(
            f"vehicle must be a flyable VehicleSpec, got a RotorRig ({name.name!r}, a test stand without the "
            f"layout, spin-balance and hover checks)"
        )
    if isinstance(name, VehicleSpec):
        return name
    if isinstance(name, os.PathLike):
        name = os.fspath(name)
    if not isinstance(name, str):
        raise TypeError(
            f"vehicle must be a preset name, a VehicleSpec or a TOML path, got {type(name).__name__} {name!r}"
        )
    if name in _PRESETS:
        return _PRESETS[name]()
    if name.lower().endswith(".toml"):
        return VehicleSpec.from_toml(name)
    close = difflib.get_close_matches(name, list_vehicles(), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ValueError(f"unknown vehicle {name!r}{hint}; valid presets: {list_vehicles()} (or a path to a .toml file)")
