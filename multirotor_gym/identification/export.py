"""Identified coefficients into a `VehicleSpec` and its TOML file (accepted by every env as ``vehicle=``).

Forces and moments identify only the coefficients with a column in H (`workflow.identifiable`);
the others (those that act only on rotor speeds through Eq. 34, and those a model switches
off) are taken from a base vehicle, or set to zero (``fill="zero"``: Model 2/3 as Model 1
with those terms off, Section III.D). The airframe, inertia and motor are the base vehicle's.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES, RotorCoefficients
from multirotor_gym.vehicles.spec import VehicleSpec


def identified_spec(
    base: VehicleSpec,
    coefficients: Mapping[str, float],
    *,
    fill: str = "base",
    name: str | None = None,
    description: str | None = None,
    airframe: bool = True,
) -> VehicleSpec:
    """A copy of ``base`` with the identified ``coefficients`` (name -> value).

    Args:
        fill: "base" (unidentified coefficients keep ``base``'s values) or "zero".
        airframe: keep ``base``'s airframe drag and rate damping (False: zero them, as for a
            Model 3 fit where the airframe is lumped into the rotors, Assumption 9).

    Raises ValueError naming the coefficient when a value is unknown, not finite, or out of
    its range (CT0 > 0, CQ0 >= 0), and the usual `VehicleSpec` errors (e.g. cannot hover).
    """
    if fill not in ("base", "zero"):
        raise ValueError(f"fill must be 'base' or 'zero', got {fill!r}")
    unknown = sorted(set(coefficients) - set(COEFFICIENT_NAMES))
    if unknown:
        raise ValueError(f"unknown coefficient(s) {unknown}; valid names: {list(COEFFICIENT_NAMES)}")
    values = base.coefficients.to_dict() if fill == "base" else dict.fromkeys(COEFFICIENT_NAMES, 0.0)
    values.update({k: float(v) for k, v in coefficients.items()})
    coeffs = RotorCoefficients.from_dict(values)
    changes = dict(
        coefficients=coeffs,
        name=name or f"{base.name}_identified",
        description=description or f"{base.name} with identified rotor coefficients {sorted(coefficients)}",
    )
    if not airframe:
        changes.update(drag_area=base.drag_area * 0.0, rate_damping=base.rate_damping * 0.0)
    return base.replace(**changes)


def write_vehicle_toml(
    path: str | Path,
    base: VehicleSpec,
    coefficients: Mapping[str, float],
    **options,
) -> Path:
    """`identified_spec` written with `VehicleSpec.to_toml`; reads back with `VehicleSpec.from_toml`."""
    spec = identified_spec(base, coefficients, **options)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    spec.to_toml(path)
    return path


__all__ = ["identified_spec", "write_vehicle_toml"]
