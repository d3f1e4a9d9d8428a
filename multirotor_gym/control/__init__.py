"""Control building blocks shared by the action wrappers and the baseline controllers:
control allocation (thrust + moments -> rotor speeds) and the rotor-speed loop
(rotor speeds -> voltages)."""

from multirotor_gym.control.allocation import (
    AllocationResult,
    ControlAllocator,
    RotorSpeedController,
    model_coefficients,
)

__all__ = ["AllocationResult", "ControlAllocator", "RotorSpeedController", "model_coefficients"]
