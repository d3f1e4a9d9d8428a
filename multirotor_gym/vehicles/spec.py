"""`VehicleSpec`: everything the physics needs to know about one multirotor.

Frames and signs (the paper's, used everywhere in this package):
world frame NED (x north, y east, z down); body frame FRD (b1 forward, b2 right,
b3 down) at the centre of gravity. Rotor i sits at p_i = (x_i, y_i, z_i) in the
body frame (z_i < 0 above the CG) and spins about sigma_i * b3: sigma_i = +1 is
clockwise seen from above, -1 counter-clockwise (errata note, Eq. 18).

A spec is plain data: presets are instances of it, and a user's own vehicle is
a TOML file (`VehicleSpec.from_toml` / `VehicleSpec.to_toml`).
"""

from __future__ import annotations

import dataclasses
import math
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES, RotorCoefficients

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

STANDARD_GRAVITY = 9.80665  # m/s^2
SEA_LEVEL_AIR_DENSITY = 1.225  # kg/m^3, ISA


def _as_float(name: str, value: Any, *, positive: bool = False, nonneg: bool = False) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(out):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and out <= 0.0:
        raise ValueError(f"{name} must be > 0, got {out}")
    if nonneg and out < 0.0:
        raise ValueError(f"{name} must be >= 0, got {out}")
    return out


def _as_array(name: str, value: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of real numbers, got {value!r}") from None
    if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite everywhere, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class VehicleSpec:
    """Physical description of a multirotor (SI units throughout).

    Attributes:
        mass: total mass m [kg], > 0.
        inertia: 3x3 inertia matrix about the CG in body axes [kg m^2]; symmetric
            positive definite. It includes the rotors as rigid bodies; rotor spin
            relative to the body is carried separately by `spin_inertia`.
        rotor_positions: (N, 3) hub positions p_i in the body frame [m] (Eq. 26).
        spin_directions: (N,) sigma_i in {-1, +1}; +1 spins about +b3 (clockwise
            seen from above).
        rotor_radius: blade radius R [m], > 0.
        blade_count: number of blades N_b per rotor (informational: the lumped
            coefficients already contain it through C_sigma).
        coefficients: the 23 nondimensional coefficients of Eq. 13.
        air_density: rho [kg/m^3], > 0.
        gravity: g [m/s^2], > 0.
        k_v: motor back-EMF constant [V s/rad] (Eq. 16a), > 0.
        k_t: motor torque constant [N m/A] (Eq. 17); equals k_v in SI.
        R_m: armature resistance [ohm], > 0.
        spin_inertia: J_z, inertia of one rotor + motor rotor about its spin
            axis [kg m^2] (Eqs. 17, 20), > 0.
        voltage_min, voltage_max: limits of the per-motor voltage command v_m
            [V]; 0 <= voltage_min < voltage_max. ESCs do not reverse, so the
            minimum is >= 0.
        drag_area: airframe drag areas C_D A along b1, b2, b3 [m^2], >= 0.
            Airframe model (ours, Assumption 5): F_a = -1/2 rho |v_a| (C_D A) * v_a
            component-wise in body axes, v_a the body-axis airspeed.
        rate_damping: airframe rotational damping [N m s/rad] per body axis,
            >= 0 (ours, Assumption 5): M_a = -rate_damping * omega.
        name: short identifier; description: free text (what is estimated).
    """

    mass: float
    inertia: np.ndarray
    rotor_positions: np.ndarray
    spin_directions: np.ndarray
    rotor_radius: float
    coefficients: RotorCoefficients
    k_v: float
    k_t: float
    R_m: float
    spin_inertia: float
    voltage_min: float
    voltage_max: float
    blade_count: int = 2
    air_density: float = SEA_LEVEL_AIR_DENSITY
    gravity: float = STANDARD_GRAVITY
    drag_area: np.ndarray = field(default_factory=lambda: np.zeros(3))
    rate_damping: np.ndarray = field(default_factory=lambda: np.zeros(3))
    name: str = "custom"
    description: str = ""

    def __post_init__(self) -> None:
        s = object.__setattr__
        s(self, "mass", _as_float("mass", self.mass, positive=True))
        inertia = _as_array("inertia", self.inertia, (3, 3))
        if not np.allclose(inertia, inertia.T, rtol=1e-9, atol=1e-12):
            raise ValueError(f"inertia must be symmetric, got {inertia.tolist()}")
        if np.any(np.diag(inertia) <= 0):
            raise ValueError(f"inertia diagonal must be > 0, got {np.diag(inertia).tolist()}")
        eig = np.linalg.eigvalsh(inertia)
        if eig.min() <= 0:
            raise ValueError(f"inertia must be positive definite, eigenvalues {eig.tolist()}")
        s(self, "inertia", inertia)

        positions = _as_array("rotor_positions", self.rotor_positions, (None, 3))
        n = positions.shape[0]
        if n < 1:
            raise ValueError("rotor_positions must hold at least one rotor, got 0 rows")
        s(self, "rotor_positions", positions)
        sigma = _as_array("spin_directions", self.spin_directions, (None,))
        if sigma.shape[0] != n:
            raise ValueError(
                f"spin_directions has {sigma.shape[0]} entries but rotor_positions has {n} rotors"
            )
        if not np.all(np.isin(sigma, (-1.0, 1.0))):
            raise ValueError(f"spin_directions must each be -1 or +1, got {sigma.tolist()}")
        s(self, "spin_directions", sigma)

        s(self, "rotor_radius", _as_float("rotor_radius", self.rotor_radius, positive=True))
        if isinstance(self.blade_count, bool) or int(self.blade_count) != self.blade_count or self.blade_count < 1:
            raise ValueError(f"blade_count must be an integer >= 1, got {self.blade_count!r}")
        s(self, "blade_count", int(self.blade_count))
        if not isinstance(self.coefficients, RotorCoefficients):
            raise TypeError(f"coefficients must be a RotorCoefficients, got {type(self.coefficients).__name__}")
        for name in ("air_density", "gravity", "k_v", "k_t", "R_m", "spin_inertia"):
            s(self, name, _as_float(name, getattr(self, name), positive=True))
        s(self, "voltage_min", _as_float("voltage_min", self.voltage_min, nonneg=True))
        s(self, "voltage_max", _as_float("voltage_max", self.voltage_max, positive=True))
        if self.voltage_max <= self.voltage_min:
            raise ValueError(
                f"voltage limits inverted: voltage_min={self.voltage_min} must be < voltage_max={self.voltage_max}"
            )
        for name in ("drag_area", "rate_damping"):
            arr = _as_array(name, getattr(self, name), (3,))
            if np.any(arr < 0):
                raise ValueError(f"{name} must be >= 0 on every axis, got {arr.tolist()}")
            s(self, name, arr)
        s(self, "name", str(self.name))
        s(self, "description", str(self.description))

        # Rotor disks that overlap in the b1-b2 plane interact aerodynamically in a
        # way the model does not represent (Assumption 6 only lumps it in).
        if n > 1:
            d = np.linalg.norm(positions[:, None, :2] - positions[None, :, :2], axis=-1)
            d[np.diag_indices(n)] = np.inf
            if d.min() < 2 * self.rotor_radius:
                i, j = np.unravel_index(np.argmin(d), d.shape)
                warnings.warn(
                    f"rotor disks {i} and {j} overlap: hub distance {d.min():.4f} m < 2 R = "
                    f"{2 * self.rotor_radius:.4f} m (rotor_positions / rotor_radius)",
                    UserWarning,
                    stacklevel=3,
                )

    # -- derived quantities ------------------------------------------------
    @property
    def num_rotors(self) -> int:
        return int(self.rotor_positions.shape[0])

    @property
    def disk_area(self) -> float:
        """Total rotor disk area A_r = N pi R^2 [m^2] (Eq. 9)."""
        return self.num_rotors * math.pi * self.rotor_radius**2

    @property
    def nu0(self) -> float:
        """Hover induced inflow nu0 = sqrt(m g / (2 rho A_r)) [m/s] (Eq. 9)."""
        return math.sqrt(self.mass * self.gravity / (2.0 * self.air_density * self.disk_area))

    @property
    def weight(self) -> float:
        return self.mass * self.gravity

    # -- copying, comparison, serialisation ----------------------------------
    def replace(self, **changes: Any) -> "VehicleSpec":
        """A new, validated spec with some fields changed."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Nested plain-Python dict, the layout of the TOML file."""
        return {
            "name": self.name,
            "description": self.description,
            "mass": self.mass,
            "inertia": self.inertia.tolist(),
            "air_density": self.air_density,
            "gravity": self.gravity,
            "rotor": {
                "radius": self.rotor_radius,
                "blade_count": self.blade_count,
                "spin_inertia": self.spin_inertia,
                "positions": self.rotor_positions.tolist(),
                "spin_directions": [int(x) for x in self.spin_directions],
                "coefficients": self.coefficients.to_dict(),
            },
            "motor": {
                "k_v": self.k_v,
                "k_t": self.k_t,
                "R_m": self.R_m,
                "voltage_min": self.voltage_min,
                "voltage_max": self.voltage_max,
            },
            "airframe": {
                "drag_area": self.drag_area.tolist(),
                "rate_damping": self.rate_damping.tolist(),
            },
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "VehicleSpec":
        """Build a spec from the nested layout of `to_dict` (unknown keys are errors)."""
        layout = {
            "": {"name", "description", "mass", "inertia", "air_density", "gravity", "rotor", "motor", "airframe"},
            "rotor": {"radius", "blade_count", "spin_inertia", "positions", "spin_directions", "coefficients"},
            "motor": {"k_v", "k_t", "R_m", "voltage_min", "voltage_max"},
            "airframe": {"drag_area", "rate_damping"},
        }
        sections = {"": data, **{k: data.get(k, {}) for k in ("rotor", "motor", "airframe")}}
        for section, allowed in layout.items():
            table = sections[section]
            if not isinstance(table, Mapping):
                raise ValueError(f"[{section}] must be a table")
            unknown = sorted(set(table) - allowed)
            if unknown:
                where = f"[{section}]" if section else "top level"
                raise ValueError(f"unknown key(s) {unknown} at {where}; allowed: {sorted(allowed)}")
        rotor, motor, airframe = sections["rotor"], sections["motor"], sections["airframe"]

        def need(table: Mapping[str, Any], key: str, section: str) -> Any:
            if key not in table:
                where = f"[{section}]" if section else "top level"
                raise ValueError(f"missing required key '{key}' at {where}")
            return table[key]

        kwargs: dict[str, Any] = dict(
            mass=need(data, "mass", ""),
            inertia=need(data, "inertia", ""),
            rotor_positions=need(rotor, "positions", "rotor"),
            spin_directions=need(rotor, "spin_directions", "rotor"),
            rotor_radius=need(rotor, "radius", "rotor"),
            coefficients=RotorCoefficients.from_dict(need(rotor, "coefficients", "rotor")),
            spin_inertia=need(rotor, "spin_inertia", "rotor"),
            k_v=need(motor, "k_v", "motor"),
            k_t=need(motor, "k_t", "motor"),
            R_m=need(motor, "R_m", "motor"),
            voltage_min=need(motor, "voltage_min", "motor"),
            voltage_max=need(motor, "voltage_max", "motor"),
        )
        optional = {
            "blade_count": rotor.get("blade_count"),
            "air_density": data.get("air_density"),
            "gravity": data.get("gravity"),
            "drag_area": airframe.get("drag_area"),
            "rate_damping": airframe.get("rate_damping"),
            "name": data.get("name"),
            "description": data.get("description"),
        }
        kwargs.update({k: v for k, v in optional.items() if v is not None})
        return cls(**kwargs)

    def to_toml(self, path: str | Path) -> Path:
        """Write the spec to a TOML file; returns the path."""
        import tomli_w

        path = Path(path)
        path.write_text(tomli_w.dumps(self.to_dict()))
        return path

    @classmethod
    def from_toml(cls, path: str | Path) -> "VehicleSpec":
        """Read a spec written by `to_toml` (or by hand in the same layout)."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"vehicle file not found: {path}")
        with path.open("rb") as fh:
            try:
                data = tomllib.load(fh)
            except tomllib.TOMLDecodeError as exc:
                raise ValueError(f"{path} is not valid TOML: {exc}") from None
        return cls.from_dict(data)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, VehicleSpec):
            return NotImplemented
        return self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]  # mutable-looking arrays: not hashable


__all__ = ["VehicleSpec", "COEFFICIENT_NAMES", "STANDARD_GRAVITY", "SEA_LEVEL_AIR_DENSITY"]
