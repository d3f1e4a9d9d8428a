"""Flight-dynamics core: pure, batched functions of arrays.

* `rotor_wrench` / `rotor_torque`: rotor-by-rotor aerodynamics (Eqs. 15, 19-27).
* `compact_wrench` / `compact_regressors`: virtual-actuator form (Eqs. 28-31, 37).
* `state_derivative` / `step`: 6-DOF rigid body with DC motors (Eqs. 17, 25), RK4.
* `trim`: hover and level forward flight.
"""

from multirotor_gym.physics.compact import (
    airframe_wrench,
    check_assumption4,
    compact_regressors,
    compact_wrench,
    mixer,
    virtual_actuators,
)
from multirotor_gym.physics.dynamics import DEFAULT_PHYSICS_HZ, state_derivative, step, step_inplace
from multirotor_gym.physics.models import DEFAULT_MODEL, MODELS, coefficient_mask
from multirotor_gym.physics.motor import electrical_power, motor_current, steady_voltage
from multirotor_gym.physics.params import pack_params, params_of
from multirotor_gym.physics.rotor import rotor_torque, rotor_wrench
from multirotor_gym.physics.state import (
    euler_to_quat,
    make_state,
    quat_to_euler,
    quat_to_rotation,
    state_size,
)
from multirotor_gym.physics.trim import TrimResult, hover_speed_estimate, trim

__all__ = [
    "DEFAULT_MODEL",
    "DEFAULT_PHYSICS_HZ",
    "MODELS",
    "TrimResult",
    "airframe_wrench",
    "check_assumption4",
    "coefficient_mask",
    "compact_regressors",
    "compact_wrench",
    "electrical_power",
    "euler_to_quat",
    "hover_speed_estimate",
    "make_state",
    "mixer",
    "motor_current",
    "pack_params",
    "params_of",
    "quat_to_euler",
    "quat_to_rotation",
    "rotor_torque",
    "rotor_wrench",
    "state_derivative",
    "state_size",
    "steady_voltage",
    "step",
    "step_inplace",
    "trim",
    "virtual_actuators",
]
