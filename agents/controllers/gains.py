"""Gains of `multirotor_gym.agents.controllers.CascadedController`, with the reasons for their values."""

from __future__ import annotations

from dataclasses import dataclass, fields, replace
from typing import Any

import numpy as np

__all__ = ["CascadedGains"]


@dataclass(frozen=True)
class CascadedGains:
    """Gains and limits of the cascade (SI units; world NED for the outer loop, body FRD
    for the inner loop). Horizontal entries ("_xy") act on north and east, "_z" on down.

    The loops are separated in bandwidth by factors of about 4 to 5, so each may be
    tuned as if the faster inner loops were ideal: rotor speed ~12 ms time constant
    (~80 rad/s, `RotorSpeedController`) > attitude w_n 14 rad/s (roll/pitch) > position
    w_n ~2.5 rad/s. The control rate is 100 Hz: the zero-order hold plus the rotor lag
    add ~17 ms of delay, i.e. ~15-20 deg of phase near the attitude crossover, which
    the damping zeta = 0.8 absorbs.

    Position loop (per axis a = a_ff + k_v (v_ref + clip(k_p/k_v e_p) - v) + a_I):
        kp_*: position gain [1/s^2]; kv_*: velocity gain [1/s]. (k_p, k_v) =
            (6.25, 4.5) horizontally is w_n = 2.5 rad/s, zeta = 0.9: fast enough to hold
            0.1 m in gusts and wind, slow enough to stay a decade under the attitude loop.
            Vertically (9, 6): thrust acts directly, without waiting for a tilt.
        ki_*: rate of the integral acceleration bias a_I per metre of position error
            [1/s^3]; it absorbs thrust-model error, drag and steady wind. With the
            (k_p, k_v) above, s^3 + k_v s^2 + k_p s + k_i has its slowest poles at
            -1.0 +- 0.4j rad/s horizontally (zeta 0.93) and -1, -1 vertically: a bias
            is removed within ~3 s without a slow creeping tail.
        ki_vel_*: the same bias driven by velocity error when the axis is in velocity
            mode (position NaN) [1/s^2]. Small (slowest pole of s^2 + k_v s + k_i,vel at
            -0.23 rad/s horizontally): the drag feed-forward leaves it little to remove,
            and a fast velocity integral would overshoot after each acceleration.
        max_correction_speed_*: the position error enters as a velocity set-point
            k_p/k_v e_p clipped to this [m/s], so a distant waypoint is approached at a
            bounded speed instead of with a saturated tilt (no overshoot from windup).
        integral_limit_*: |a_I| bound [m/s^2]. 3 m/s^2 covers the drag of ~15 m/s of
            unmodelled wind; larger only lets a bad transient wind it up.
        max_tilt_deg: tilt limit of the thrust vector (45 deg: 15 m/s needs ~18 deg, the
            18 m/s trim ~23-25 deg, leaving margin to accelerate and reject gusts).
        min_thrust_fraction: the vertical thrust demand is kept >= this fraction of the
            weight, so the thrust direction (hence the attitude target) stays defined.
    Attitude loop (Lee et al. geometric controller, K scaled by inertia):
        att_natural_frequency: w_n per body axis [rad/s] (roll, pitch, yaw). 14 rad/s
            for roll/pitch: ~6x the position loop and ~5x below the rotor-speed loop.
            Yaw is slower (5 rad/s): rotor drag torque gives an order of magnitude less
            authority than the thrust lever arms, and yaw is allocated last.
        att_damping: zeta per body axis.
    Allocation and motors:
        idle_fraction: lowest rotor speed / hover speed (keeps rotors spinning).
        rotor_time_constant: target closed-loop rotor-speed time constant [s].
        yaw_reaction_time_factor: the yaw channel accounts for the reaction torque
            -J_z d(sum sigma_i Omega_i)/dt of changing rotor speeds, which on these
            vehicles outweighs the drag torque above a few rad/s (without it quad_x's
            yaw loop limit-cycles at 50 Hz). It assumes a speed change is realised in
            T_r = factor * (rotor_time_constant + half a control period). factor 1 is the
            nominal value, but it cancels the reaction so fully that the rotor-momentum
            mode keeps only the slow damping of the drag torque (J_z / beta ~ 0.3 s), and
            the forward-flight terms the compensation ignores (C_Qmux lowers beta by
            ~20 % at 18 m/s, H-forces) then destabilise it: the closed-loop Jacobian at
            the 18 m/s trim has an oscillatory pole of modulus ~1.01 (quad_x) / ~1.02
            (hex) at ~7 rad/s. factor 2 leaves part of the reaction to the feedback and
            keeps every oscillatory pole inside |z| < 0.974 from hover to 18 m/s on the
            four presets.
        drag_compensation: add the model's rotor H-force and airframe drag to the
            thrust vector as feed-forward (needs the air velocity; see ``wind``).
        max_position_integral_error: |e_p| above which the position integral pauses
            [m]: a large error is a transient (a new waypoint), not a bias, and
            integrating it is what makes a PID overshoot and then creep back. 0.5 m
            still covers the static error of a ~3 m/s^2 bias (~15 m/s of unknown wind).
    """

    kp_xy: float = 6.25
    kp_z: float = 9.0
    kv_xy: float = 4.5
    kv_z: float = 6.0
    ki_xy: float = 3.0
    ki_z: float = 4.0
    ki_vel_xy: float = 1.0
    ki_vel_z: float = 1.5
    max_correction_speed_xy: float = 4.0
    max_correction_speed_z: float = 2.5
    integral_limit_xy: float = 3.0
    integral_limit_z: float = 4.0
    max_position_integral_error: float = 0.5
    max_tilt_deg: float = 45.0
    min_thrust_fraction: float = 0.15
    att_natural_frequency: tuple[float, float, float] = (14.0, 14.0, 5.0)
    att_damping: tuple[float, float, float] = (0.8, 0.8, 0.9)
    idle_fraction: float = 0.3
    rotor_time_constant: float = 0.012
    yaw_reaction_time_factor: float = 2.0
    drag_compensation: bool = True

    def axis(self, name: str) -> np.ndarray:
        """(3,) per-axis array of a "_xy"/"_z" gain pair, e.g. ``axis("kp")``."""
        xy, z = getattr(self, f"{name}_xy"), getattr(self, f"{name}_z")
        return np.array([xy, xy, z], dtype=np.float64)

    def with_(self, **changes: Any) -> CascadedGains:
        """Copy with some gains changed."""
        return replace(self, **changes)

    @classmethod
    def from_any(cls, gains: CascadedGains | dict[str, Any] | None) -> CascadedGains:
        """Gains from None (defaults), a `CascadedGains`, or a dict of overrides."""
        if gains is None:
            return cls()
        if isinstance(gains, cls):
            return gains
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(gains) - known)
        if unknown:
            raise ValueError(f"unknown gain(s) {unknown}; known: {sorted(known)}")
        return cls(**gains)
