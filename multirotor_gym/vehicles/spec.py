"""`VehicleSpec`: everything the physics needs to know about one multirotor.

Frames and signs (the paper's, used everywhere in this package):
world frame NED (x north, y east, z down); body frame FRD (b1 forward, b2 right,
b3 down) at the centre of gravity. Rotor i sits at p_i = (x_i, y_i, z_i) in the
body frame (z_i < 0 above the CG) and spins about sigma_i * b3: sigma_i = +1 is
clockwise seen from above, -1 counter-clockwise (errata note, Eq. 18).

A spec is plain data: presets are instances of it, and a user's own vehicle is
a TOML file (`VehicleSpec.from_toml` / `VehicleSpec.to_toml`).

Construction validates (`multirotor_gym.vehicles.validation`), one line per
failure naming the field and its allowed range:
* every field: its type (a real number, not a string or a bool) and its
  physical range (mass, radius, motor constants, densities > 0, ...);
* inertia: symmetric, positive definite, triangle inequality (on the diagonal
  and on the principal moments);
* layout: an even number N >= 4 of distinct hubs surrounding the CG, spins
  balanced (sum of sigma_i = 0, N/2 each way, so that rotor torques cancel at
  hover);
* hover: thrust at ``voltage_max`` and zero airspeed exceeds the weight
  (`VehicleSpec.thrust_to_weight` > 1).
`RotorRig` keeps the per-field checks and drops the last two, for an isolated
rotor on a test stand or a deliberately unflyable fixture.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from multirotor_gym.vehicles import validation as V
from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES, RotorCoefficients

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

STANDARD_GRAVITY = 9.80665  # m/s^2
SEA_LEVEL_AIR_DENSITY = 1.225  # kg/m^3, ISA


@dataclass(frozen=True, eq=False)
class VehicleSpec:
    """Physical description of a multirotor (SI units throughout).

    Attributes:
        mass: total mass m [kg], > 0.
        inertia: 3x3 inertia matrix about the CG in body axes [kg m^2]; symmetric
            positive definite, its moments obeying the triangle inequality
            (Ixx + Iyy >= Izz and permutations, also for the principal moments).
            It includes the rotors as rigid bodies; rotor spin relative to the
            body is carried separately by `spin_inertia`.
        rotor_positions: (N, 3) hub positions p_i in the body frame [m] (Eq. 26).
        spin_directions: (N,) sigma_i in {-1, +1}; +1 spins about +b3 (clockwise
            seen from above). N even, >= 4, half of each sign; hubs distinct and
            surrounding the CG in the b1-b2 plane.
        rotor_radius: blade radius R [m], > 0.
        blade_count: number of blades N_b per rotor, an integer >= 1
            (informational: the lumped coefficients already contain it through C_sigma).
        coefficients: the 23 nondimensional coefficients of Eq. 13 (all required).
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

    Raises TypeError (wrong kind of value) or ValueError (out of range, see the
    module docstring), including "cannot hover: thrust at V_max ... N < weight
    ... N (T/W ...)" when ``voltage_max`` cannot spin the rotors fast enough.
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
        self._check_parameters()
        self._check_vehicle()
        self._warn_overlap()

    def _check_parameters(self) -> None:
        """Types and physical ranges of every field (a `RotorRig` checks these too)."""
        s = object.__setattr__
        s(self, "mass", V.real("mass", self.mass, "kg", positive=True))
        inertia = V.real_array("inertia", self.inertia, (3, 3), "kg m^2")
        V.check_inertia(inertia)
        s(self, "inertia", inertia)
        positions = V.real_array("rotor_positions", self.rotor_positions, (None, 3), "m")
        sigma = V.real_array("spin_directions", self.spin_directions, (None,), "")
        V.check_rotor_arrays(positions, sigma)
        s(self, "rotor_positions", positions)
        s(self, "spin_directions", sigma)
        s(self, "rotor_radius", V.real("rotor_radius", self.rotor_radius, "m", positive=True))
        s(self, "blade_count", V.integer("blade_count", self.blade_count, 1))
        if not isinstance(self.coefficients, RotorCoefficients):
            raise TypeError(
                f"coefficients must be a RotorCoefficients (all 23 of Eq. 13), got {type(self.coefficients).__name__}"
            )
        for name, unit in (
            ("air_density", "kg/m^3"),
            ("gravity", "m/s^2"),
            ("k_v", "V s/rad"),
            ("k_t", "N m/A"),
            ("R_m", "ohm"),
            ("spin_inertia", "kg m^2"),
        ):
            s(self, name, V.real(name, getattr(self, name), unit, positive=True))
        s(self, "voltage_min", V.real("voltage_min", self.voltage_min, "V", nonneg=True))
        s(self, "voltage_max", V.real("voltage_max", self.voltage_max, "V", positive=True))
        if self.voltage_max <= self.voltage_min:
            raise ValueError(
                f"voltage limits inverted: voltage_min={self.voltage_min} V must be < voltage_max={self.voltage_max} V"
            )
        for name, unit in (("drag_area", "m^2"), ("rate_damping", "N m s/rad")):
            arr = V.real_array(name, getattr(self, name), (3,), unit)
            if np.any(arr < 0):
                raise ValueError(f"{name} must be >= 0 on every axis [{unit}], got {arr.tolist()}")
            s(self, name, arr)
        s(self, "name", V.text("name", self.name))
        s(self, "description", V.text("description", self.description))

    def _warn_overlap(self) -> None:
        # Rotor disks that overlap in the b1-b2 plane interact aerodynamically in a
        # way the model does not represent (Assumption 6 only lumps it in).
        positions = self.rotor_positions
        n = positions.shape[0]
        if n > 1:
            d = np.linalg.norm(positions[:, None, :2] - positions[None, :, :2], axis=-1)
            d[np.diag_indices(n)] = np.inf
            if d.min() < 2 * self.rotor_radius:
                i, j = np.unravel_index(np.argmin(d), d.shape)
                warnings.warn(
                    f"rotor disks {i} and {j} overlap: hub distance {d.min():.4f} m < 2 R = "
                    f"{2 * self.rotor_radius:.4f} m (rotor_positions / rotor_radius)",
                    UserWarning,
                    stacklevel=4,
                )

    def _check_vehicle(self) -> None:
        """What makes the parameters a flyable multirotor: rotor count and layout,
        spin balance, and enough thrust at the maximum voltage to hover."""
        V.check_layout(self.rotor_positions, self.spin_directions)
        tw = self.thrust_to_weight
        if not tw > 1.0:
            raise ValueError(
                f"cannot hover: thrust at V_max {self.max_thrust:.4g} N < weight {self.weight:.4g} N (T/W {tw:.3g}, "
                f"must be > 1): voltage_max = {self.voltage_max:g} V spins each rotor to "
                f"{self.max_rotor_speed:.4g} rad/s at zero airspeed (mass {self.mass:g} kg, "
                f"{self.num_rotors} rotors of radius {self.rotor_radius:g} m)"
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
        return float(V.hover_inflow(self.mass * self.gravity, self.air_density, self.disk_area))

    @property
    def weight(self) -> float:
        return self.mass * self.gravity

    @property
    def max_rotor_speed(self) -> float:
        """Steady rotor speed at ``voltage_max`` and zero airspeed [rad/s]: the motor
        model (Eq. 17) against the rotor torque at rest (Eq. 15f with nu0)."""
        c = self.coefficients
        return V.steady_rotor_speed(
            self.voltage_max,
            k_v=self.k_v,
            k_t=self.k_t,
            R_m=self.R_m,
            rho=self.air_density,
            R=self.rotor_radius,
            nu0=self.nu0,
            CQ0=c.CQ0,
            CQmu0=c.CQmu0,
            CQmu02=c.CQmu02,
        )

    @property
    def max_thrust(self) -> float:
        """Total thrust of all rotors at `max_rotor_speed`, zero airspeed [N] (Eq. 15c)."""
        c = self.coefficients
        return self.num_rotors * V.static_thrust(
            self.max_rotor_speed, rho=self.air_density, R=self.rotor_radius, nu0=self.nu0, CT0=c.CT0, CTmu0=c.CTmu0
        )

    @property
    def thrust_to_weight(self) -> float:
        """Hover margin `max_thrust` / `weight` [-]; a `VehicleSpec` has it > 1.
        The same in Models 1-3 (they differ only in airspeed-dependent terms)."""
        return self.max_thrust / self.weight

    # -- copying, comparison, serialisation ----------------------------------
    def replace(self, **changes: Any) -> VehicleSpec:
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
    def from_dict(cls, data: Mapping[str, Any]) -> VehicleSpec:
        """Build a spec from the nested layout of `to_dict`. Unknown and missing keys
        are errors (optional: blade_count, air_density, gravity, [airframe], name,
        description); so is any of the 23 rotor coefficients missing."""
        if not isinstance(data, Mapping):
            raise TypeError(f"vehicle data must be a table (mapping), got {type(data).__name__}")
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
            coefficients=_coefficients_from_table(need(rotor, "coefficients", "rotor")),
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
        path.write_text(tomli_w.dumps(self.to_dict()), encoding="utf-8")
        return path

    @classmethod
    def from_toml(cls, path: str | Path) -> VehicleSpec:
        """Read a spec written by `to_toml` (or by hand in the same layout; UTF-8).

        Every error names the file: not found, not UTF-8, not TOML, or (prefixed
        with the path) whatever `from_dict` and construction reject."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"vehicle file not found: {path}")
        raw = path.read_bytes()
        try:
            text = raw.decode("utf-8-sig")
        except UnicodeDecodeError as exc:
            raise ValueError(
                f"{path} is not UTF-8 text (byte 0x{raw[exc.start]:02x} at offset {exc.start}); "
                f"a vehicle file must be UTF-8 TOML"
            ) from None
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"{path} is not valid TOML: {exc}") from None
        try:
            return cls.from_dict(data)
        except (TypeError, ValueError) as exc:
            kind = TypeError if isinstance(exc, TypeError) else ValueError
            raise kind(f"{path}: {exc}") from None

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, VehicleSpec):
            return NotImplemented
        return type(self) is type(other) and self.to_dict() == other.to_dict()

    __hash__ = None  # type: ignore[assignment]  # mutable-looking arrays: not hashable


def _coefficients_from_table(table: Any) -> RotorCoefficients:
    if not isinstance(table, Mapping):
        raise ValueError(f"[rotor.coefficients] must be a table, got {type(table).__name__}")
    try:
        return RotorCoefficients.from_dict(table)
    except (TypeError, ValueError) as exc:
        kind = TypeError if isinstance(exc, TypeError) else ValueError
        raise kind(f"[rotor.coefficients]: {exc}") from None


@dataclass(frozen=True, eq=False)
class RotorRig(VehicleSpec):
    """A `VehicleSpec` that is not a flyable vehicle: a rotor test stand.

    Same fields and the same per-field checks (types, ranges, inertia), but any
    rotor count >= 1, any spin directions, any hub positions and no hover check:
    for an isolated rotor against blade-element theory, or a deliberately
    unbalanced fixture (all rotors one way round). The physics functions accept
    it; `multirotor_gym.vehicles.get_vehicle`, and so every env, refuses it.
    """

    def _check_vehicle(self) -> None:
        pass

    @classmethod
    def from_spec(cls, spec: VehicleSpec, **changes: Any) -> RotorRig:
        """A rig with ``spec``'s fields, some changed (e.g. ``spin_directions``)."""
        values = {f.name: getattr(spec, f.name) for f in dataclasses.fields(VehicleSpec)}
        return cls(**{**values, **changes})


__all__ = ["COEFFICIENT_NAMES", "SEA_LEVEL_AIR_DENSITY", "STANDARD_GRAVITY", "RotorRig", "VehicleSpec"]
