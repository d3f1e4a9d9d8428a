"""multirotor_gym: multirotor flight dynamics (Hopwood et al., J. Aircraft 2025) for
control and reinforcement learning."""

from importlib import metadata as _metadata

from multirotor_gym.physics import (
    compact_wrench,
    make_state,
    rotor_torque,
    rotor_wrench,
    state_derivative,
    step,
    trim,
)
from multirotor_gym.vehicles import (
    COEFFICIENT_NAMES,
    RotorCoefficients,
    VehicleSpec,
    get_vehicle,
    list_vehicles,
)

try:  # the installed distribution's version (pyproject.toml's, through the package metadata)
    __version__ = _metadata.version("multirotor-gym")
except _metadata.PackageNotFoundError:  # a source tree on sys.path that was never installed
    __version__ = "0+unknown"

from multirotor_gym.envs import ENV_IDS, register_envs

register_envs()

__all__ = [
    "COEFFICIENT_NAMES",
    "ENV_IDS",
    "RotorCoefficients",
    "VehicleSpec",
    "__version__",
    "compact_wrench",
    "get_vehicle",
    "list_vehicles",
    "make_state",
    "rotor_torque",
    "rotor_wrench",
    "state_derivative",
    "step",
    "trim",
]
