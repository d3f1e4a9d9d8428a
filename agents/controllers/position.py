"""Outer loop: position / velocity PID -> desired thrust vector (world NED), batched.

Per axis (world NED), with e_p = p_ref - p and e_v-based velocity set-point:

* position mode (finite reference position on that axis):
  a = a_ff + k_v (v_ref + clip(k_p / k_v e_p) - v) + a_I,   da_I/dt = k_i e_p
* velocity mode (reference position NaN on that axis: "do not track it"):
  a = a_ff + k_v (v_ref - v) + a_I,                          da_I/dt = k_i,vel (v_ref - v)

The integral is kept as an acceleration bias a_I [m/s^2], so that switching an axis
between modes is bumpless (the bias it learnt - drag, wind, thrust-model error -
carries over). It is clamped and it pauses (conditional integration) while the
thrust vector is tilt-limited, the collective saturates, or the error is a large
transient, which keeps it from winding up.

The thrust the rotors must give is F = m (a - g e3) - F_aero, with F_aero the
model's estimate of the aerodynamic force on the vehicle other than rotor thrust
(rotor H-forces of Eq. 15a-b and the airframe drag, rotated to the world frame):
feed-forward that spares the integral most of the forward-flight drag. The vertical
part of F is kept upward (at least ``min_thrust_fraction`` of the weight) and its
horizontal part is scaled so that the tilt of F from the vertical stays below
``max_tilt_deg``: altitude keeps priority over horizontal motion.
"""

from __future__ import annotations

import math

import numpy as np

from multirotor_gym.agents.controllers._math import matvec
from multirotor_gym.agents.controllers.gains import CascadedGains
from multirotor_gym.control.allocation import model_coefficients
from multirotor_gym.physics.models import DEFAULT_MODEL, airframe_active
from multirotor_gym.vehicles.spec import VehicleSpec

__all__ = ["PositionController", "aerodynamic_force_estimate"]


def aerodynamic_force_estimate(
    spec: VehicleSpec, v_air: np.ndarray, rotor_speed: np.ndarray, model: str = DEFAULT_MODEL
) -> np.ndarray:
    """Body-axis (B, 3) force [N] other than rotor thrust: rotor H-forces summed over the
    rotors (Eq. 15a-b at the CG velocity, i.e. ignoring the p, q parts of Eq. 27) plus the
    airframe drag of the spec (Assumption 5, zero in model3)."""
    c = model_coefficients(spec, model)
    R = spec.rotor_radius
    k2 = spec.air_density * math.pi * R**2
    n = spec.num_rotors
    u, v, w = v_air[:, 0], v_air[:, 1], v_air[:, 2]
    vx = np.hypot(u, v)
    hub = -c["CHmux"] * R * rotor_speed.sum(axis=1) + n * (
        -c["CHmu0mux"] * spec.nu0 + c["CHmux2"] * vx - c["CHmuxmuz"] * w
    )
    force = np.stack([k2 * u * hub, k2 * v * hub, np.zeros_like(u)], axis=-1)
    if airframe_active(model):
        speed = np.linalg.norm(v_air, axis=-1, keepdims=True)
        force = force - 0.5 * spec.air_density * speed * spec.drag_area * v_air
    return force


class PositionController:
    """Desired rotor thrust vector (world NED, N) from position / velocity references.

    Holds the integral state (B, 3); `reset` clears it. The batch size is fixed by the
    first call after a reset (a call with another batch size resets it).
    """

    def __init__(
        self, spec: VehicleSpec, gains: CascadedGains, control_hz: float = 100.0, model: str = DEFAULT_MODEL
    ) -> None:
        self.spec = spec
        self.gains = gains
        self.model = model
        self.dt = 1.0 / float(control_hz)
        self.kp, self.kv = gains.axis("kp"), gains.axis("kv")
        self.ki, self.ki_vel = gains.axis("ki"), gains.axis("ki_vel")
        self.integral_limit = gains.axis("integral_limit")
        self.tan_tilt = math.tan(math.radians(gains.max_tilt_deg))
        self.integral: np.ndarray | None = None  # a_I, (B, 3) [m/s^2]

    def reset(self) -> None:
        self.integral = None

    def __call__(self, position, velocity, R, rotor_speed, v_air, ref_pos, ref_vel, ref_acc):
        """Return (F (B, 3) world thrust vector [N], info dict).

        position, velocity: (B, 3) world NED [m], [m/s]; R (B, 3, 3) body -> world;
        rotor_speed (B, N); v_air (B, 3) body-axis air-relative velocity (drag estimate);
        ref_pos (B, 3) with NaN = velocity mode on that axis; ref_vel, ref_acc (B, 3)."""
        g = self.gains
        bsz = position.shape[0]
        if self.integral is None or self.integral.shape[0] != bsz:
            self.integral = np.zeros((bsz, 3))
        track = np.isfinite(ref_pos)
        e_p = np.where(track, ref_pos - position, 0.0)
        # Position error -> bounded velocity correction (horizontal by norm, vertical per axis).
        corr = self.kp / self.kv * e_p
        h_norm = np.linalg.norm(corr[:, :2], axis=1, keepdims=True)
        h_scale = np.minimum(1.0, g.max_correction_speed_xy / np.maximum(h_norm, 1e-12))
        corr_c = np.concatenate(
            [corr[:, :2] * h_scale, np.clip(corr[:, 2:], -g.max_correction_speed_z, g.max_correction_speed_z)], axis=1
        )
        v_sp = ref_vel + corr_c
        acc = ref_acc + self.kv * (v_sp - velocity) + self.integral

        m, grav = self.spec.mass, self.spec.gravity
        force = m * acc
        force[:, 2] -= m * grav
        if g.drag_compensation:
            force -= matvec(R, aerodynamic_force_estimate(self.spec, v_air, rotor_speed, self.model))
        # Keep the thrust upward and within the tilt limit (altitude first).
        force[:, 2] = np.minimum(force[:, 2], -g.min_thrust_fraction * m * grav)
        f_h = np.linalg.norm(force[:, :2], axis=1)
        f_h_max = self.tan_tilt * (-force[:, 2])
        tilt_limited = f_h > f_h_max
        force[:, :2] *= np.minimum(1.0, f_h_max / np.maximum(f_h, 1e-12))[:, None]

        info = {
            "position_error": e_p,
            "acceleration_command": acc,
            "tilt_limited": tilt_limited,
            "tracked_axes": track,
            "correction_clipped": np.concatenate(
                [h_scale < 1.0, h_scale < 1.0, np.abs(corr[:, 2:]) > g.max_correction_speed_z], axis=1
            ),
        }
        return force, info

    def update_integral(self, info: dict, velocity, ref_vel, thrust_saturated) -> None:
        """Advance a_I by one control period (called after allocation, so that the
        saturation of this step is known). Pauses per axis under saturation."""
        g = self.gains
        track = info["tracked_axes"]
        e_p = info["position_error"]
        rate = np.where(track, self.ki * e_p, self.ki_vel * (ref_vel - velocity))
        big = np.linalg.norm(e_p, axis=1, keepdims=True) > g.max_position_integral_error
        hold = (track & (info["correction_clipped"] | big)) | thrust_saturated[:, None]
        hold[:, :2] |= info["tilt_limited"][:, None]
        self.integral = np.clip(
            self.integral + np.where(hold, 0.0, rate) * self.dt, -self.integral_limit, self.integral_limit
        )
