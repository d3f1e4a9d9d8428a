"""Geometric attitude control on SO(3) (Lee, Leok & McClamroch, CDC 2010), batched.

Frames: R is the body (FRD) -> world (NED) rotation, as in Lee et al., whose
inertial frame also has e3 pointing down and whose thrust acts along -R e3, so the
controller carries over without sign changes. Errors

    e_R = 1/2 vee(R_d^T R - R^T R_d),   e_W = W - R^T R_d W_d

are defined on the group, not on Euler angles, so the controller has no
singularity and a domain of attraction that covers any attitude error below 180 deg
(the large-tilt recovery case). The moment command is

    M = J (-K_R e_R - K_W e_W) + W x J W - J (hat(W) R^T R_d W_d - R^T R_d dW_d)

with diagonal gains scaled by the inertia J, so K_R = w_n^2 and K_W = 2 zeta w_n set a
natural frequency w_n [rad/s] and damping zeta per body axis independent of the
vehicle size. W x J W cancels the rigid-body gyroscopic moment; the rotors' own
angular momentum J_z sum sigma_i Omega_i b3 adds the moment (-J_z q h, J_z p h, 0)
(Eq. 25, h = sum sigma_i Omega_i), which `rotor_gyro_moment` returns so that the
caller can cancel it too.
"""

from __future__ import annotations

import numpy as np

from multirotor_gym.agents.controllers._math import matvec, vee
from multirotor_gym.vehicles.spec import VehicleSpec

__all__ = ["GeometricAttitudeController", "attitude_error", "rotor_gyro_moment"]


def attitude_error(R: np.ndarray, R_d: np.ndarray) -> np.ndarray:
    """e_R = 1/2 vee(R_d^T R - R^T R_d), (B, 3) in body axes; |e_R| = sin(error angle)."""
    E = np.einsum("bji,bjk->bik", R_d, R)  # R_d^T R
    return 0.5 * vee(E - np.swapaxes(E, 1, 2))


def rotor_gyro_moment(spec: VehicleSpec, omega: np.ndarray, rotor_speed: np.ndarray) -> np.ndarray:
    """Gyroscopic moment of the spinning rotors on the airframe, (B, 3) body [N m] (Eq. 25,
    without the spin-up part): (-J_z q h, J_z p h, 0), h = sum_i sigma_i Omega_i."""
    h = rotor_speed @ spec.spin_directions
    jz = spec.spin_inertia
    return np.stack([-jz * omega[:, 1] * h, jz * omega[:, 0] * h, np.zeros_like(h)], axis=-1)


class GeometricAttitudeController:
    """Moment command (body axes, N m) that tracks a desired attitude R_d.

    Args:
        spec: the vehicle (inertia J).
        natural_frequency: (3,) w_n per body axis [rad/s].
        damping: (3,) zeta per body axis [-].
    """

    def __init__(self, spec: VehicleSpec, natural_frequency, damping) -> None:
        self.spec = spec
        self.inertia = np.asarray(spec.inertia, dtype=np.float64)
        wn = np.broadcast_to(np.asarray(natural_frequency, dtype=np.float64), (3,))
        zeta = np.broadcast_to(np.asarray(damping, dtype=np.float64), (3,))
        self.k_r = wn**2
        self.k_w = 2.0 * zeta * wn

    def __call__(
        self,
        R: np.ndarray,
        omega: np.ndarray,
        R_d: np.ndarray,
        omega_d: np.ndarray | None = None,
        omega_d_dot: np.ndarray | None = None,
    ) -> np.ndarray:
        """Moment (B, 3) [N m] for attitude R (B, 3, 3), body rates ``omega`` (B, 3) [rad/s],
        desired attitude R_d (B, 3, 3) and optional desired body rates / accelerations
        (in the desired body frame, rad/s and rad/s^2; default zero)."""
        J = self.inertia
        e_r = attitude_error(R, R_d)
        rel = np.einsum("bji,bjk->bik", R, R_d)  # R^T R_d
        w_d = np.zeros_like(omega) if omega_d is None else matvec(rel, omega_d)
        e_w = omega - w_d
        moment = (-(self.k_r * e_r) - self.k_w * e_w) @ J.T + np.cross(omega, omega @ J.T)
        if omega_d is not None or omega_d_dot is not None:
            # Feed-forward of the desired rotation's own motion (last term of Lee's law).
            wd_dot = np.zeros_like(omega) if omega_d_dot is None else matvec(rel, omega_d_dot)
            moment = moment - (np.cross(omega, w_d) - wd_dot) @ J.T
        return moment
