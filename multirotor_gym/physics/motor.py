"""DC motor relations (Eqs. 16-17 with the electrical dynamics at steady state).

Armature current i_m = (v_m - k_v Omega) / R_m (Eq. 16a with L_m di/dt = 0);
motor torque k_t i_m; electrical power v_m i_m. The rotor-speed dynamics
themselves are integrated in `multirotor_gym.physics.kernels.motor_accel`.
"""

from __future__ import annotations

import numpy as np

from multirotor_gym.vehicles.spec import VehicleSpec


def motor_current(spec: VehicleSpec, rotor_speed, voltage) -> np.ndarray:
    """Armature current [A] per motor, (v_m - k_v Omega) / R_m (Eq. 16a, steady)."""
    v = np.clip(np.asarray(voltage, dtype=np.float64), spec.voltage_min, spec.voltage_max)
    return (v - spec.k_v * np.asarray(rotor_speed, dtype=np.float64)) / spec.R_m


def electrical_power(spec: VehicleSpec, rotor_speed, voltage) -> np.ndarray:
    """Electrical power drawn by each motor, v_m i_m [W] (negative when regenerating)."""
    v = np.clip(np.asarray(voltage, dtype=np.float64), spec.voltage_min, spec.voltage_max)
    return v * motor_current(spec, rotor_speed, v)


def steady_voltage(spec: VehicleSpec, rotor_speed, torque) -> np.ndarray:
    """Voltage that holds ``rotor_speed`` against aerodynamic torque Q (Eq. 17 with
    dOmega/dt = 0): v_m = k_v Omega - R_m Q / k_t. Not clipped to the limits."""
    return spec.k_v * np.asarray(rotor_speed, dtype=np.float64) - spec.R_m * np.asarray(torque) / spec.k_t
