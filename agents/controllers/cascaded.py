"""`CascadedController`: position/velocity PID -> thrust vector -> geometric SO(3)
attitude control -> allocation -> rotor-speed loop -> per-rotor voltages.

All arithmetic is batched numpy over a leading axis B (no Python loop over vehicles).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from multirotor_gym.agents.controllers._math import as_batch_state, broadcast_rows, matvec, normalize, rmatvec, rotation
from multirotor_gym.agents.controllers.attitude import GeometricAttitudeController, attitude_error, rotor_gyro_moment
from multirotor_gym.agents.controllers.gains import CascadedGains
from multirotor_gym.agents.controllers.position import PositionController
from multirotor_gym.control.allocation import ControlAllocator, RotorSpeedController
from multirotor_gym.physics.models import DEFAULT_MODEL
from multirotor_gym.physics.state import POSITION, RATES, ROTOR_SPEED, VELOCITY
from multirotor_gym.vehicles import get_vehicle
from multirotor_gym.vehicles.spec import VehicleSpec

__all__ = ["CascadedController"]


def desired_attitude(force: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """R_d (B, 3, 3) whose -b3 axis is along the thrust vector ``force`` (world NED, N) and
    whose Z-Y-X (Euler) yaw is ``yaw`` (B,) [rad].

    b3_d = -F/|F|; b1_d = normalize(y_c x b3_d) with y_c = (-sin yaw, cos yaw, 0), the
    horizontal axis normal to the heading; b2_d = b3_d x b1_d. This keeps b1_d in the
    vertical plane of the heading, so the Euler yaw of R_d is the commanded one at any
    tilt. (Lee et al.'s b2_d = b3_d x b1_c with b1_c along the heading gives the same R_d
    when the tilt is along or across the heading, but otherwise a heading that differs
    from the Euler yaw by up to 19.5 deg at a 45 deg tilt.) Singular only for a 90 deg tilt
    about the heading axis, which the tilt limit excludes."""
    b3 = -normalize(force)
    y_c = np.stack([-np.sin(yaw), np.cos(yaw), np.zeros_like(yaw)], axis=-1)
    b1 = np.cross(y_c, b3)
    bad = np.linalg.norm(b1, axis=1) < 1e-6
    if np.any(bad):  # keep R_d defined even there: take the heading direction itself
        b1[bad] = np.cross(b3[bad], np.cross(np.stack([np.cos(yaw[bad]), np.sin(yaw[bad]), 0 * yaw[bad]], -1), b3[bad]))
    b1 = normalize(b1)
    b2 = np.cross(b3, b1)
    return np.stack([b1, b2, b3], axis=-1)


class CascadedController:
    """Classical model-based multirotor controller driving the raw per-rotor voltage input.

    Args:
        spec: the vehicle (a `VehicleSpec` or a preset name).
        gains: `CascadedGains`, a dict of overrides, or None for the defaults.
        control_hz: rate at which the controller is called [Hz] (integrators and the
            rotor-speed gain assume it).
        model: physics model whose coefficients the feed-forward terms use.

    Call ``controller(state, reference, wind=None) -> voltages``:

    * ``state``: (B, 13+N) state rows (or one unbatched row) as in
      `multirotor_gym.physics.state` (NED position, BODY velocity, quaternion, rates,
      rotor speeds).
    * ``reference``: dict, world NED, each entry (B, k) or broadcastable:
        - "position" (B, 3) [m]. A NaN entry means "do not track this axis": that axis
          runs in velocity mode (velocity PI on "velocity"). Forward flight at constant
          altitude is position [NaN, NaN, z] with velocity [v_n, v_e, 0]
          (`forward_flight_reference` builds it). If absent, all axes are in velocity mode.
        - "velocity" (B, 3) [m/s], default 0: feed-forward in position mode, set-point
          in velocity mode.
        - "acceleration" (B, 3) [m/s^2], default 0: feed-forward.
        - "yaw" (B,) [rad] heading; NaN or absent: hold the heading the vehicle had when
          the reference last switched to NaN (or at the first call).
        - "yaw_rate" (B,) [rad/s] optional feed-forward of the heading rate.
    * ``wind``: optional (B, 3) / (3,) world NED wind [m/s] known to the controller; it
      makes the drag and thrust-curve feed-forward use the true airspeed. Without it the
      controller assumes still air and the integrators absorb the wind.
    * returns voltages (B, N) [V] (or (N,) for an unbatched state), always within
      [voltage_min, voltage_max] and finite.

    After each call ``last`` holds diagnostics (desired force, attitude error, allocation
    result ...). `reset` clears the integrators (call it at the start of every episode).
    """

    def __init__(
        self,
        spec: VehicleSpec | str,
        gains: CascadedGains | Mapping[str, Any] | None = None,
        control_hz: float = 100.0,
        model: str = DEFAULT_MODEL,
    ) -> None:
        self.spec = get_vehicle(spec)
        self.gains = CascadedGains.from_any(gains)
        self.control_hz = float(control_hz)
        self.model = model
        g = self.gains
        self.position = PositionController(self.spec, g, self.control_hz, model)
        self.attitude = GeometricAttitudeController(self.spec, g.att_natural_frequency, g.att_damping)
        self.allocator = ControlAllocator(self.spec, g.idle_fraction, model)
        self.rotor_loop = RotorSpeedController(self.spec, self.control_hz, g.rotor_time_constant, model)
        # Rotor response time assumed by the yaw spin-up compensation (see CascadedGains).
        self._yaw_response_time = g.yaw_reaction_time_factor * (g.rotor_time_constant + 0.5 / self.control_hz)
        self._yaw_hold: np.ndarray | None = None  # latched heading for NaN yaw references
        self.last: dict[str, Any] = {}

    def reset(self) -> None:
        """Clear integrators, the latched heading and the diagnostics."""
        self.position.reset()
        self._yaw_hold = None
        self.last = {}

    def __call__(self, state, reference: Mapping[str, Any], wind=None) -> np.ndarray:
        spec = self.spec
        n = spec.num_rotors
        x, batch = as_batch_state(state, n)
        bsz = x.shape[0]
        R = rotation(x)
        v_body = x[:, VELOCITY]
        omega = x[:, RATES]
        speed = x[:, ROTOR_SPEED]
        vel = matvec(R, v_body)  # world NED velocity
        v_air = v_body if wind is None else v_body - rmatvec(R, broadcast_rows(wind, bsz, 3, "wind"))

        nan3 = np.full((bsz, 3), np.nan)
        ref_pos = broadcast_rows(reference.get("position", nan3), bsz, 3, "position")
        ref_vel = broadcast_rows(reference.get("velocity", 0.0), bsz, 3, "velocity")
        ref_acc = broadcast_rows(reference.get("acceleration", 0.0), bsz, 3, "acceleration")
        ref_vel = np.nan_to_num(ref_vel)
        ref_acc = np.nan_to_num(ref_acc)

        # 1. Outer loop: thrust vector in the world frame.
        force, pinfo = self.position(x[:, POSITION], vel, R, speed, v_air, ref_pos, ref_vel, ref_acc)

        # 2. Desired attitude from the thrust direction and the heading.
        yaw = broadcast_rows(reference.get("yaw", np.nan), bsz, None, "yaw")
        # NaN yaw: hold the heading the vehicle had when the reference stopped giving one.
        # (Re-reading the current heading every step would leave the yaw angle unheld, so
        # that any yaw disturbance would turn the vehicle for good.)
        current = np.arctan2(R[:, 1, 0], R[:, 0, 0])
        free = ~np.isfinite(yaw)
        if self._yaw_hold is None or self._yaw_hold.shape != (bsz,):
            self._yaw_hold = np.full(bsz, np.nan)
        self._yaw_hold = np.where(free, np.where(np.isfinite(self._yaw_hold), self._yaw_hold, current), np.nan)
        yaw = np.where(free, self._yaw_hold, yaw)
        R_d = desired_attitude(force, yaw)

        # 3. Attitude loop: moment command. Yaw-rate feed-forward is about world down,
        #    expressed in the desired body frame.
        yaw_rate = reference.get("yaw_rate")
        omega_d = None
        if yaw_rate is not None:
            yr = np.nan_to_num(broadcast_rows(yaw_rate, bsz, None, "yaw_rate"))
            omega_d = R_d[:, 2, :] * yr[:, None]  # R_d^T (0, 0, yr)
        moment = self.attitude(R, omega, R_d, omega_d)
        moment = moment - rotor_gyro_moment(spec, omega, speed)  # cancel the rotors' gyroscopic moment

        # 4. Collective = thrust vector projected on the current thrust axis (-b3):
        #    while the attitude is still turning, only the useful component is asked for.
        thrust = np.maximum(-np.einsum("bi,bi->b", force, R[:, :, 2]), 0.0)
        # Yaw acts through rotor drag *and* the reaction to spinning rotors up: the allocator
        # accounts for both, given the measured speeds and the rotor response time.
        alloc = self.allocator(thrust, moment, v_air, speed, self._yaw_response_time)

        # 5. Rotor speeds -> voltages.
        volt = self.rotor_loop(alloc.rotor_speed, speed, v_air, omega)

        sat = alloc.thrust_saturated | (alloc.roll_pitch_scale < 1.0)
        self.position.update_integral(pinfo, vel, ref_vel, sat)
        self.last = {
            "force": force,
            "thrust": thrust,
            "moment": moment,
            "desired_attitude": R_d,
            "attitude_error": attitude_error(R, R_d),
            "allocation": alloc,
            "velocity": vel,
            **pinfo,
        }
        volt = np.where(np.isfinite(volt), volt, spec.voltage_min)
        return volt.reshape(batch + (n,))
