"""Checks behind `VehicleSpec` construction: types, ranges, layout, inertia, hover.

Every check raises on its first failure with one line that names the field, the
allowed range (with units) and what was given. ``TypeError`` for a value of the
wrong kind (a string or a bool where a number belongs), ``ValueError`` for a
value out of range.

This module imports nothing from `multirotor_gym.physics` (physics imports the
vehicles package, not the other way round). The hover check therefore evaluates
the rotor and motor models itself, in closed form at zero airspeed; the tests
(tests/test_vehicles.py) hold these numbers against the simulator's kernels.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

# Hubs closer than this are "the same point"; arms shorter than this are zero [m].
POSITION_TOL = 1e-9
# Relative slack of the inertia triangle inequality (a planar body sits on it).
TRIANGLE_RTOL = 1e-9


def is_real(value: Any) -> bool:
    """A real number: int, float or a numpy integer/float; not bool, str, None."""
    return isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, (bool, np.bool_))


def _describe(value: Any) -> str:
    text = repr(value)
    if len(text) > 80:
        text = text[:77] + "..."
    return f"{text} ({type(value).__name__})"


def real(name: str, value: Any, unit: str, *, positive: bool = False, nonneg: bool = False) -> float:
    """``value`` as a finite float; ``positive`` / ``nonneg`` bound it below by 0."""
    bound = " > 0" if positive else " >= 0" if nonneg else ""
    units = f" [{unit}]" if unit else ""
    if not is_real(value):
        raise TypeError(f"{name} must be a real number{bound}{units}, got {_describe(value)}")
    out = float(value)
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite{bound}{units}, got {value!r}")
    if positive and out <= 0.0:
        raise ValueError(f"{name} must be > 0{units}, got {out!r}")
    if nonneg and out < 0.0:
        raise ValueError(f"{name} must be >= 0{units}, got {out!r}")
    return out


def integer(name: str, value: Any, minimum: int) -> int:
    """An integer >= ``minimum`` (an integral float such as 2.0 is accepted)."""
    ok = is_real(value) and math.isfinite(float(value)) and float(value).is_integer()
    if not ok:
        kind = TypeError if not is_real(value) else ValueError
        raise kind(f"{name} must be an integer >= {minimum}, got {_describe(value)}")
    if int(value) < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {int(value)}")
    return int(value)


def text(name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{name} must be a string, got {_describe(value)}")
    return value


def _first_non_real(value: Any) -> tuple[bool, Any]:
    """(True, element) for the first element of a nested list/tuple/array that is not
    a real number; (False, None) if every element is one."""
    if isinstance(value, np.ndarray):
        if value.dtype.kind in "iuf":
            return False, None
        if value.dtype.kind != "O":
            return True, value.flat[0] if value.size else value
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        for item in value:
            bad, what = _first_non_real(item)
            if bad:
                return True, what
        return False, None
    return (not is_real(value)), value


def real_array(name: str, value: Any, shape: tuple[int | None, ...], unit: str) -> np.ndarray:
    """A read-only float64 copy of ``value`` of the given shape (None: any length)."""
    want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
    units = f" [{unit}]" if unit else ""
    bad, what = _first_non_real(value)
    if bad:
        raise TypeError(f"{name} must be an array {want} of real numbers{units}, got element {_describe(what)}")
    try:
        arr = np.array(value, dtype=np.float64)
    except ValueError:
        raise ValueError(f"{name} must have shape {want}, got a ragged nested list") from None
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite everywhere{units}, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _triangle(moments: np.ndarray, labels: tuple[str, str, str], what: str) -> None:
    slack = TRIANGLE_RTOL * float(moments.sum())
    for k in range(3):
        i, j = [m for m in range(3) if m != k]
        if moments[i] + moments[j] < moments[k] - slack:
            raise ValueError(
                f"inertia violates the triangle inequality ({what}): {labels[i]} + {labels[j]} = "
                f"{moments[i] + moments[j]:.6g} < {labels[k]} = {moments[k]:.6g} kg m^2 (each moment must be "
                f"<= the sum of the other two: Ixx + Iyy - Izz = 2 * integral of z^2 dm >= 0)"
            )


def check_inertia(inertia: np.ndarray) -> None:
    """Symmetric, positive diagonal, triangle inequality on the diagonal, positive
    definite, and (for a full tensor) the triangle inequality on the principal moments."""
    if not np.allclose(inertia, inertia.T, rtol=1e-9, atol=1e-12):
        raise ValueError(f"inertia must be symmetric [kg m^2], got {inertia.tolist()}")
    diag = np.diag(inertia).copy()
    if np.any(diag <= 0):
        raise ValueError(f"inertia diagonal must be > 0 [kg m^2], got {diag.tolist()}")
    _triangle(diag, ("Ixx", "Iyy", "Izz"), "diagonal")
    eig = np.linalg.eigvalsh(0.5 * (inertia + inertia.T))
    if eig.min() <= 0:
        raise ValueError(f"inertia must be positive definite [kg m^2], eigenvalues {eig.tolist()}")
    if np.any(inertia != np.diag(diag)):
        _triangle(eig, ("I1", "I2", "I3"), "principal moments")


def check_rotor_arrays(positions: np.ndarray, sigma: np.ndarray) -> None:
    """At least one rotor, one spin direction each, each -1 or +1 (also for a RotorRig)."""
    n = positions.shape[0]
    if n < 1:
        raise ValueError("rotor_positions must hold at least one rotor, got 0 rows")
    if sigma.shape[0] != n:
        raise ValueError(f"spin_directions has {sigma.shape[0]} entries but rotor_positions has {n} rotors")
    if not np.all(np.isin(sigma, (-1.0, 1.0))):
        raise ValueError(f"spin_directions must each be -1 or +1 (+1: clockwise seen from above), got {sigma.tolist()}")


def check_layout(positions: np.ndarray, sigma: np.ndarray) -> None:
    """A flyable multirotor: even N >= 4, balanced spins, distinct hubs around the CG."""
    n = positions.shape[0]
    if n < 4 or n % 2:
        raise ValueError(
            f"rotor_positions must hold an even number of rotors N >= 4 (quad + or x: 4, hexarotor: 6, ...), "
            f"got N = {n}"
        )
    n_cw = int(np.sum(sigma > 0))
    if n_cw * 2 != n:
        raise ValueError(
            f"spin_directions must be balanced, N/2 = {n // 2} rotors +1 (clockwise from above) and {n // 2} "
            f"rotors -1, so that the rotor torques cancel at hover (sum of sigma_i = 0); got {n_cw} x +1 and "
            f"{n - n_cw} x -1"
        )
    d = np.linalg.norm(positions[:, None, :] - positions[None, :, :], axis=-1)
    d[np.diag_indices(n)] = np.inf
    if d.min() <= POSITION_TOL:
        i, j = sorted(np.unravel_index(np.argmin(d), d.shape))
        raise ValueError(
            f"rotor_positions must be distinct: rotors {i} and {j} share the hub position {positions[i].tolist()} m"
        )
    arm = np.hypot(positions[:, 0], positions[:, 1])
    if arm.max() <= POSITION_TOL:
        raise ValueError(
            "rotor_positions: every hub lies on the b3 axis through the CG (arm length 0 m); rotors need "
            "arms > 0 m in the b1-b2 plane to give roll and pitch moments"
        )
    # The CG must lie strictly inside the hubs' footprint (their convex hull in the
    # b1-b2 plane): otherwise no set of positive thrusts balances roll and pitch.
    on_arm = arm > POSITION_TOL * max(1.0, arm.max())
    angles = np.sort(np.arctan2(positions[on_arm, 1], positions[on_arm, 0]))
    gaps = np.diff(np.concatenate([angles, angles[:1] + 2.0 * math.pi]))
    if gaps.max() >= math.pi - 1e-9:
        raise ValueError(
            f"rotor_positions must surround the CG in the b1-b2 plane (so that positive thrusts can balance roll "
            f"and pitch at hover): the hubs leave a {math.degrees(gaps.max()):.1f} deg sector around the CG empty "
            f"(must be < 180 deg)"
        )


def hover_inflow(weight, air_density, disk_area):
    """Hover induced inflow nu0 = sqrt(W / (2 rho A)) [m/s] (Eq. 9), W = m g the weight
    [N], rho the air density [kg/m^3] and A the total disk area [m^2]; numbers or arrays
    (broadcast). The one implementation: `VehicleSpec.nu0` and the packed (and
    randomized) parameter rows use it."""
    return np.sqrt(weight / (2.0 * air_density * disk_area))


def steady_rotor_speed(
    voltage: float,
    *,
    k_v: float,
    k_t: float,
    R_m: float,
    rho: float,
    R: float,
    nu0: float,
    CQ0: float,
    CQmu0: float,
    CQmu02: float,
) -> float:
    """Rotor speed [rad/s] at which a motor held at ``voltage`` balances the rotor's
    aerodynamic torque at zero airspeed (hover inflow nu0, no climb, no rates).

    Motor (Eq. 17, dOmega/dt = 0): 0 = -(k_t k_v / R_m) Omega + (k_t / R_m) v + Q.
    Torque (Eq. 15f at rest, as in `multirotor_gym.physics.kernels.rotor_aero`):
    Q = -rho pi R^3 (CQ0 R^2 Omega^2 + CQmu0 R nu0 Omega - CQmu02 nu0^2).
    So a Omega^2 + b Omega - c = 0 with a = rho pi R^5 CQ0,
    b = k_t k_v / R_m + rho pi R^4 nu0 CQmu0, c = k_t v / R_m + rho pi R^3 nu0^2 CQmu02.
    Spinning up from rest (the motor holds a rotor at zero rather than reversing
    it), the rotor settles at the smallest positive root; 0 if it does not start.
    Returns inf if nothing limits the speed (no torque and no back-EMF growth).
    """
    k3 = rho * math.pi * R**3
    a = k3 * R * R * CQ0
    b = k_t * k_v / R_m + k3 * R * nu0 * CQmu0
    c = k_t * voltage / R_m + k3 * nu0 * nu0 * CQmu02
    if c <= 0.0:
        return 0.0
    if a > 0.0:
        return 2.0 * c / (b + math.sqrt(b * b + 4.0 * a * c))  # the positive root, cancellation-free
    return c / b if b > 0.0 else math.inf


def static_thrust(rotor_speed: float, *, rho: float, R: float, nu0: float, CT0: float, CTmu0: float) -> float:
    """Thrust of one rotor at zero airspeed [N] (Eq. 15c at rest):
    T = rho pi R^2 (CT0 R^2 Omega^2 - CTmu0 R nu0 Omega)."""
    return rho * math.pi * R**2 * (CT0 * R * R * rotor_speed**2 - CTmu0 * R * nu0 * rotor_speed)
