"""Domain randomization of a vehicle's physical parameters, per episode and env.

Each factor is drawn uniformly in [1 - f, 1 + f] for the stated fraction f and
applied to the packed parameter row (`multirotor_gym.physics.params`), so the
simulator needs no second code path. nu0 is recomputed from the randomized mass
(Eq. 9) and the inverse inertia from the randomized inertia.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from multirotor_gym.physics.params import PARAMETERS, rotors_of
from multirotor_gym.vehicles.validation import hover_inflow


@dataclass(frozen=True)
class Randomization:
    """Fractions (each in [0, 0.5)) by which parameters vary between episodes.

    mass: total mass; inertia: each principal moment (independently);
    coefficients: every rotor coefficient (one common factor per coefficient,
    shared by all rotors of the vehicle); motor: k_v = k_t, R_m and J_z
    (independently); battery: the maximum voltage (state of charge).
    """

    mass: float = 0.0
    inertia: float = 0.0
    coefficients: float = 0.0
    motor: float = 0.0
    battery: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not (
                isinstance(value, (int, float)) and math.isfinite(value) and 0.0 <= value < 0.5
            ):
                raise ValueError(f"randomize.{f.name} must be a fraction in [0, 0.5), got {value!r}")

    @property
    def active(self) -> bool:
        return any(getattr(self, f.name) > 0 for f in fields(self))

    @classmethod
    def from_arg(cls, arg) -> Randomization:
        """None/False -> none; True -> `DEFAULT_RANDOMIZATION`; a float -> that fraction on
        every group; a dict -> per-group fractions; a Randomization -> itself."""
        if arg is None or arg is False:
            return cls()
        if arg is True:
            return DEFAULT_RANDOMIZATION
        if isinstance(arg, Randomization):
            return arg
        if isinstance(arg, (int, float)) and not isinstance(arg, bool):
            return cls(**{f.name: float(arg) for f in fields(cls)})
        if isinstance(arg, dict):
            unknown = sorted(set(arg) - {f.name for f in fields(cls)})
            if unknown:
                raise ValueError(f"unknown randomize key(s) {unknown}; valid: {[f.name for f in fields(cls)]}")
            return cls(**arg)
        raise TypeError(f"randomize must be None, a bool, a float, a dict or a Randomization, got {arg!r}")

    def apply(self, row: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """A randomized copy of parameter row ``row``."""
        out = row.copy()
        if not self.active:
            return out

        def factor(frac: float, size: int | None = None):
            return rng.uniform(1.0 - frac, 1.0 + frac, size)

        layout = PARAMETERS.sized(N=rotors_of(len(out)))
        mass, inertia_, inv_inertia = layout.slice("mass"), layout.slice("inertia"), layout.slice("inv_inertia")
        out[mass] *= factor(self.mass)
        inertia = out[inertia_].reshape(3, 3)
        scale = np.sqrt(factor(self.inertia, 3))
        inertia = inertia * np.outer(scale, scale)  # stays symmetric positive definite
        out[inertia_] = inertia.ravel()
        out[inv_inertia] = np.linalg.inv(inertia).ravel()
        out[layout.slice("coefficients")] *= factor(self.coefficients, layout.field("coefficients").size)
        kv = factor(self.motor)
        out[layout.slice("k_v")] *= kv
        out[layout.slice("k_t")] *= kv  # k_t = k_v in SI
        out[layout.slice("R_m")] *= factor(self.motor)
        out[layout.slice("spin_inertia")] *= factor(self.motor)
        vmin, vmax = layout.start("voltage_min"), layout.start("voltage_max")
        out[vmax] = max(out[vmax] * factor(self.battery), out[vmin] + 1e-3)
        n = layout.field("rotor_x").size
        out[layout.start("nu0")] = hover_inflow(
            out[layout.start("mass")] * out[layout.start("gravity")],
            out[layout.start("air_density")],
            n * math.pi * out[layout.start("rotor_radius")] ** 2,
        )
        return out


DEFAULT_RANDOMIZATION = Randomization(mass=0.1, inertia=0.15, coefficients=0.1, motor=0.1, battery=0.1)
