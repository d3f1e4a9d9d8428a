"""Classical model-based baseline controllers that fly the vehicles through the raw
per-rotor voltage interface of `multirotor_gym.physics.step`.

* `CascadedController`: position/velocity PID -> thrust vector -> geometric SO(3)
  attitude control (Lee, Leok & McClamroch 2010) -> allocation -> rotor-speed loop.
* `ControlAllocator`: collective thrust + body moments -> rotor speeds (pseudo-inverse,
  saturation with priority roll/pitch > thrust > yaw).
* `RotorSpeedController`: rotor speeds -> voltages (steady-state feed-forward + P).
* `GeometricAttitudeController`: moment command on SO(3).
* `PositionController`: thrust vector from position / velocity references.
* reference builders: `hover_reference`, `forward_flight_reference`,
  `airspeed_reference`, `circle_reference`.

Frames: world NED, body FRD, as everywhere in `multirotor_gym`.
"""

from multirotor_gym.agents.controllers.attitude import GeometricAttitudeController, attitude_error, rotor_gyro_moment
from multirotor_gym.agents.controllers.cascaded import CascadedController, desired_attitude
from multirotor_gym.agents.controllers.env_policy import ControllerPolicy
from multirotor_gym.agents.controllers.gains import CascadedGains
from multirotor_gym.agents.controllers.position import PositionController, aerodynamic_force_estimate
from multirotor_gym.agents.controllers.references import (
    airspeed_reference,
    circle_reference,
    forward_flight_reference,
    hover_reference,
)
from multirotor_gym.control.allocation import AllocationResult, ControlAllocator, RotorSpeedController

__all__ = [
    "AllocationResult",
    "CascadedController",
    "CascadedGains",
    "ControlAllocator",
    "ControllerPolicy",
    "GeometricAttitudeController",
    "PositionController",
    "RotorSpeedController",
    "aerodynamic_force_estimate",
    "airspeed_reference",
    "attitude_error",
    "circle_reference",
    "desired_attitude",
    "forward_flight_reference",
    "hover_reference",
    "rotor_gyro_moment",
]
