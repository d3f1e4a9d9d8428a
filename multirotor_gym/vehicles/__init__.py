"""Vehicle descriptions: `VehicleSpec`, rotor coefficients (Eq. 13) and presets."""

from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES, RotorCoefficients
from multirotor_gym.vehicles.presets import (
    DEFAULT_VEHICLE,
    get_vehicle,
    list_vehicles,
    regular_layout,
    table9_coefficients,
)
from multirotor_gym.vehicles.spec import RotorRig, VehicleSpec

__all__ = [
    "COEFFICIENT_NAMES",
    "DEFAULT_VEHICLE",
    "RotorCoefficients",
    "RotorRig",
    "VehicleSpec",
    "get_vehicle",
    "list_vehicles",
    "regular_layout",
    "table9_coefficients",
]
