"""Nondimensional rotor coefficients of Eq. 13 and their blade-element origin.

The 23 lumped coefficients below are the parameters of the isolated-rotor model
(Eq. 15) and, superposed, of Models 1-3 (Eqs. 31 and 37). They are dimensionless
(Remark 1), so a coefficient set identified on one rotor carries over to a
geometrically similar rotor of another size.

Signs follow Eq. 13 as printed: each name is the *magnitude* that appears in
front of its regressor, and the sign of the regressor is fixed by Eq. 13/15.
With mu_0 = nu0/(Omega R), mu_x = v_x/(Omega R), mu_z = v_z/(Omega R) (v_z is the
rotor ascent speed, v_z = -w):

    C_H = -CHmux mu_x - CHmu0mux mu_x mu_0 + CHmux2 mu_x^2 + CHmuxmuz mu_x mu_z      (13a)
    C_T =  CT0 - CTmu0 mu_0 + CTmux mu_x + CTmux2 mu_x^2 + CTmuz mu_z                (13b)
    C_R = -CRmux mu_x + CRmu0mux mu_x mu_0 - CRmux2 mu_x^2 - CRmuxmuz mu_x mu_z      (13c)
    C_Q = -CQ0 - CQmu0 mu_0 + CQmux mu_x + CQmuz mu_z + CQmu02 mu_0^2
          - CQmux2 mu_x^2 + CQmuz2 mu_z^2 - CQmu0mux mu_0 mu_x - CQmu0muz mu_0 mu_z
          + CQmuxmuz mu_x mu_z                                                      (13d)

`RotorCoefficients.from_blade_geometry` evaluates the underbraced expressions of
Eq. 13 from the base parameters of Eqs. 8 and 11 (derivation in its docstring).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

#: Coefficient names in the order used by every packed array in this package.
COEFFICIENT_NAMES: tuple[str, ...] = (
    "CHmux",
    "CHmu0mux",
    "CHmux2",
    "CHmuxmuz",
    "CT0",
    "CTmu0",
    "CTmux",
    "CTmux2",
    "CTmuz",
    "CRmux",
    "CRmu0mux",
    "CRmux2",
    "CRmuxmuz",
    "CQ0",
    "CQmu0",
    "CQmux",
    "CQmuz",
    "CQmu02",
    "CQmux2",
    "CQmuz2",
    "CQmu0mux",
    "CQmu0muz",
    "CQmuxmuz",
)


_REQUIRED: Any = None  # no default: a coefficient left out is an error, not 0


@dataclass(frozen=True)
class RotorCoefficients:
    """The 23 nondimensional rotor coefficients of Eq. 13 (all floats).

    H-force (in-plane drag, Eq. 13a): ``CHmux`` (profile drag), ``CHmu0mux``
    (induced, hover inflow), ``CHmux2`` (inflow change with v_x), ``CHmuxmuz``
    (inflow change with v_z).
    Thrust (Eq. 13b): ``CT0`` (static), ``CTmu0`` (hover inflow), ``CTmux``
    (translational lift from the inflow slope C_nux), ``CTmux2`` (advance ratio
    squared; Table 9 prints it as "C_Tmuz^2", errata 9), ``CTmuz`` (climb).
    Rolling moment (Eq. 13c): ``CRmux``, ``CRmu0mux``, ``CRmux2``, ``CRmuxmuz``.
    Torque (Eq. 13d): ``CQ0`` (profile), ``CQmu0``, ``CQmux``, ``CQmuz`` (first
    order), ``CQmu02``, ``CQmux2``, ``CQmuz2``, ``CQmu0mux``, ``CQmu0muz``,
    ``CQmuxmuz`` (second order).

    All 23 are required (keyword arguments; 0.0 for a term a rotor does not have):
    a coefficient left out raises instead of silently becoming 0. Each must be a
    finite real number (not a bool or a string); ``CT0`` > 0 (a rotor at rest
    in still air makes thrust) and ``CQ0`` >= 0 (profile torque brakes the rotor).
    """

    CHmux: float = _REQUIRED
    CHmu0mux: float = _REQUIRED
    CHmux2: float = _REQUIRED
    CHmuxmuz: float = _REQUIRED
    CT0: float = _REQUIRED
    CTmu0: float = _REQUIRED
    CTmux: float = _REQUIRED
    CTmux2: float = _REQUIRED
    CTmuz: float = _REQUIRED
    CRmux: float = _REQUIRED
    CRmu0mux: float = _REQUIRED
    CRmux2: float = _REQUIRED
    CRmuxmuz: float = _REQUIRED
    CQ0: float = _REQUIRED
    CQmu0: float = _REQUIRED
    CQmux: float = _REQUIRED
    CQmuz: float = _REQUIRED
    CQmu02: float = _REQUIRED
    CQmux2: float = _REQUIRED
    CQmuz2: float = _REQUIRED
    CQmu0mux: float = _REQUIRED
    CQmu0muz: float = _REQUIRED
    CQmuxmuz: float = _REQUIRED

    def __post_init__(self) -> None:
        missing = [name for name in COEFFICIENT_NAMES if getattr(self, name) is _REQUIRED]
        if missing:
            raise ValueError(
                f"missing rotor coefficient(s) {missing}: all {len(COEFFICIENT_NAMES)} of Eq. 13 are required "
                f"(write 0.0 for a term the rotor does not have)"
            )
        for name in COEFFICIENT_NAMES:
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise TypeError(
                    f"rotor coefficient {name} must be a real number, got {value!r} ({type(value).__name__})"
                )
            if not math.isfinite(float(value)):
                raise ValueError(f"rotor coefficient {name} must be finite, got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.CT0 <= 0.0:
            raise ValueError(f"rotor coefficient CT0 must be > 0 (static thrust), got {self.CT0}")
        if self.CQ0 < 0.0:
            raise ValueError(f"rotor coefficient CQ0 must be >= 0 (profile torque brakes the rotor), got {self.CQ0}")

    # -- conversions -----------------------------------------------------
    def to_array(self) -> np.ndarray:
        """Coefficients as a float64 array in `COEFFICIENT_NAMES` order."""
        return np.array([getattr(self, n) for n in COEFFICIENT_NAMES], dtype=np.float64)

    def to_dict(self) -> dict[str, float]:
        return {n: getattr(self, n) for n in COEFFICIENT_NAMES}

    @classmethod
    def from_array(cls, values: np.ndarray) -> RotorCoefficients:
        values = np.asarray(values, dtype=np.float64)
        if values.shape != (len(COEFFICIENT_NAMES),):
            raise ValueError(f"coefficient array must have shape ({len(COEFFICIENT_NAMES)},), got {values.shape}")
        return cls(**dict(zip(COEFFICIENT_NAMES, values.tolist())))

    @classmethod
    def from_dict(cls, values: Mapping[str, float]) -> RotorCoefficients:
        """From a name -> value mapping holding exactly the 23 names."""
        if not isinstance(values, Mapping):
            raise TypeError(f"rotor coefficients must be a mapping of name -> value, got {type(values).__name__}")
        unknown = sorted(set(values) - set(COEFFICIENT_NAMES))
        if unknown:
            raise ValueError(f"unknown rotor coefficient(s) {unknown}; valid names: {list(COEFFICIENT_NAMES)}")
        return cls(**dict(values))

    def replace(self, **changes: float) -> RotorCoefficients:
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_blade_geometry(
        cls,
        *,
        C_sigma: float,
        theta_0: float,
        theta_tw: float,
        C_nux: float,
        C_nuz: float,
        cbar_d: float,
        a: float,
    ) -> RotorCoefficients:
        """Coefficients from blade geometry and inflow base parameters (Eq. 13).

        Derivation. Blade-element theory for a rigid, linearly twisted blade
        (Assumption 2, theta(tau) = theta_0 + theta_tw tau) in uniform inflow gives
        Eq. 8 in the total inflow ratio lambda = (nu + v_z)/(Omega R) (Eq. 6).
        The linear inflow model nu = nu0 - C_nux v_x - C_nuz v_z (Eq. 11,
        Assumption 3) turns lambda into lambda = mu_0 - C_nux mu_x - (C_nuz - 1) mu_z
        (Eq. 12). Substituting Eq. 12 into Eq. 8 and collecting powers of
        (mu_0, mu_x, mu_z) gives the second-order polynomials of Eq. 13 with
        C_theta1 = theta_0/3 + theta_tw/4 and C_theta2 = theta_0/2 + theta_tw/4.

        Args:
            C_sigma: N_b cbar a / (2 pi R), blade loading factor (Eq. 13).
            theta_0: root pitch [rad].
            theta_tw: linear twist, tip minus root [rad].
            C_nux, C_nuz: slopes of the linear inflow model, Eq. 11 [-].
            cbar_d: mean profile drag coefficient at tau = sqrt(2)/2 [-].
            a: lift-curve slope [1/rad].
        """
        args = dict(C_sigma=C_sigma, theta_0=theta_0, theta_tw=theta_tw, C_nux=C_nux, C_nuz=C_nuz, cbar_d=cbar_d, a=a)
        for name, value in args.items():
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.floating, np.integer)):
                raise TypeError(f"{name} must be a real number, got {value!r} ({type(value).__name__})")
        for name, value in (("C_sigma", C_sigma), ("a", a)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value}")
        if not (math.isfinite(cbar_d) and cbar_d >= 0):
            raise ValueError(f"cbar_d must be finite and >= 0 (profile drag), got {cbar_d}")
        for name, value in (("theta_0", theta_0), ("theta_tw", theta_tw), ("C_nux", C_nux), ("C_nuz", C_nuz)):
            if not math.isfinite(value):
                raise ValueError(f"{name} must be finite, got {value}")
        Ct1 = theta_0 / 3.0 + theta_tw / 4.0
        Ct2 = theta_0 / 2.0 + theta_tw / 4.0
        Cs = C_sigma
        k = C_nuz - 1.0
        return cls(
            CHmux=Cs * cbar_d / (2.0 * a),
            CHmu0mux=Cs * Ct2,
            CHmux2=Cs * Ct2 * C_nux,
            CHmuxmuz=Cs * Ct2 * k,
            CT0=Cs * Ct1,
            CTmu0=0.5 * Cs,
            CTmux=0.5 * Cs * C_nux,
            CTmux2=Cs * Ct2,
            CTmuz=0.5 * Cs * k,
            CRmux=Cs * Ct1,
            CRmu0mux=0.25 * Cs,
            CRmux2=0.25 * Cs * C_nux,
            CRmuxmuz=0.25 * Cs * k,
            CQ0=Cs * cbar_d / (4.0 * a),
            CQmu0=Cs * Ct1,
            CQmux=Cs * Ct1 * C_nux,
            CQmuz=Cs * Ct1 * k,
            CQmu02=0.5 * Cs,
            CQmux2=Cs * (cbar_d / (4.0 * a) - 0.5 * C_nux**2),
            CQmuz2=0.5 * Cs * k**2,
            CQmu0mux=Cs * C_nux,
            CQmu0muz=Cs * k,
            CQmuxmuz=Cs * C_nux * k,
        )
