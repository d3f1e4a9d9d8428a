"""Linearisation of the full model about a trim, by central finite differences of
`multirotor_gym.physics.state_derivative` (the batched physics: all 2 (12 + 2N)
perturbed states in one call).

Error state (12 + N entries, the attitude as a 3-vector so that the model has no
redundant quaternion direction):

=========  =================================================================
0:3        position - trim position, world NED [m]
3:6        body velocity - trim body velocity, body FRD [m/s]
6:9        attitude error dtheta [rad]: q = q0 * exp(dtheta / 2) (a rotation
           vector in body axes: dtheta = `attitude_error` (q0, q))
9:12       body rates - trim rates [rad/s]
12:12+N    rotor speeds - trim rotor speeds [rad/s]
=========  =================================================================

Input: the N motor voltages - the trim voltages [V].

The derivative of the attitude error is read off the simulated quaternion
derivative as 2 vec(e^-1 de/dt), e = q0^-1 q (the body rates when the model's
kinematics are right; the linearisation does not assume them). With zero trim
rates this is the derivative of dtheta to first order.

At hover the model is not differentiable in the horizontal air velocity: the
in-plane advance ratio is the norm of the in-plane velocity, so the rotor torque
(and thrust) has a kink there and the central difference returns the mean of the
one-sided slopes; tests/test_lqr.py checks the second-order agreement at hover
along the smooth directions and in forward flight along all of them.

Step sizes: central differences with a step of `REL_STEP` times each entry's
scale (1 m, 1 m/s, 1 rad, 1 rad/s, the hover rotor speed, the voltage range),
so every column has a truncation error near REL_STEP^2 of its scale and a
round-off error near 1e-16 / REL_STEP.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg

from multirotor_gym.physics.dynamics import state_derivative
from multirotor_gym.physics.models import DEFAULT_MODEL
from multirotor_gym.physics.state import N_BODY, quat_multiply
from multirotor_gym.physics.trim import hover_speed_estimate

REL_STEP = 1e-5


def error_size(num_rotors: int) -> int:
    return 12 + num_rotors


def quat_conjugate(q: np.ndarray) -> np.ndarray:
    return np.asarray(q, dtype=np.float64) * np.array([1.0, -1.0, -1.0, -1.0])


def rotation_vector(q: np.ndarray) -> np.ndarray:
    """log map: the rotation vector (..., 3) [rad] of unit quaternions (..., 4), angle in [0, pi]."""
    q = np.asarray(q, dtype=np.float64)
    q = np.where(q[..., :1] < 0, -q, q)
    v = q[..., 1:]
    s = np.linalg.norm(v, axis=-1, keepdims=True)
    angle = 2.0 * np.arctan2(s, q[..., :1])
    scale = np.where(s > 1e-12, angle / np.where(s > 1e-12, s, 1.0), 2.0)
    return scale * v


def exp_quaternion(rotvec: np.ndarray) -> np.ndarray:
    """exp map: unit quaternions (..., 4) of rotation vectors (..., 3) [rad]."""
    r = np.asarray(rotvec, dtype=np.float64)
    angle = np.linalg.norm(r, axis=-1, keepdims=True)
    half = 0.5 * angle
    scale = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([np.cos(half), scale * r], axis=-1)


def attitude_error(q0: np.ndarray, q: np.ndarray) -> np.ndarray:
    """dtheta (..., 3) with q = q0 * exp(dtheta / 2)."""
    return rotation_vector(quat_multiply(quat_conjugate(q0), q))


def to_error(x0: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Error state(s) (..., 12+N) of full state(s) ``x`` relative to ``x0``."""
    x0, x = np.asarray(x0, dtype=np.float64), np.asarray(x, dtype=np.float64)
    return np.concatenate(
        [
            x[..., 0:6] - x0[..., 0:6],
            attitude_error(x0[..., 6:10], x[..., 6:10]),
            x[..., 10:] - x0[..., 10:],
        ],
        axis=-1,
    )


def from_error(x0: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """Full state(s) of error state(s) ``dx`` (..., 12+N) about ``x0``."""
    x0, dx = np.asarray(x0, dtype=np.float64), np.asarray(dx, dtype=np.float64)
    shape = np.broadcast_shapes(x0.shape[:-1], dx.shape[:-1])
    x = np.array(np.broadcast_to(x0, shape + x0.shape[-1:]))
    x[..., 0:6] += dx[..., 0:6]
    x[..., 6:10] = quat_multiply(x[..., 6:10], exp_quaternion(dx[..., 6:9]))
    x[..., 10:] += dx[..., 9:]
    return x


def error_derivative(x0: np.ndarray, x: np.ndarray, xdot: np.ndarray) -> np.ndarray:
    """The error-state derivative (..., 12+N) at ``x`` from the full-state derivative ``xdot``."""
    e = quat_multiply(quat_conjugate(x0[..., 6:10]), x[..., 6:10])
    edot = quat_multiply(quat_conjugate(x0[..., 6:10]), xdot[..., 6:10])
    rate = 2.0 * quat_multiply(quat_conjugate(e), edot)[..., 1:] / np.sum(e * e, axis=-1, keepdims=True)
    return np.concatenate([xdot[..., 0:6], rate, xdot[..., 10:]], axis=-1)


def scales(spec) -> tuple[np.ndarray, np.ndarray]:
    """(state scales (12+N,), input scales (N,)) of the finite-difference steps."""
    n = spec.num_rotors
    sx = np.concatenate([np.ones(12), np.full(n, hover_speed_estimate(spec))])
    su = np.full(n, spec.voltage_max - spec.voltage_min)
    return sx, su


def linearize(
    spec, x0, u0, model: str = DEFAULT_MODEL, wind=None, params=None, rel_step: float = REL_STEP
) -> tuple[np.ndarray, np.ndarray]:
    """Continuous-time (A, B) of the error state about state ``x0`` (13+N) and voltages
    ``u0`` (N): d(dx)/dt = A dx + B du, by central differences (module doc).

    ``wind`` (3,) world NED and ``params`` (a parameter row) go to `state_derivative`."""
    x0 = np.asarray(x0, dtype=np.float64)
    u0 = np.asarray(u0, dtype=np.float64)
    n = spec.num_rotors
    m = error_size(n)
    if x0.shape != (N_BODY + n,) or u0.shape != (n,):
        raise ValueError(f"x0 must be ({N_BODY + n},) and u0 ({n},), got {x0.shape} and {u0.shape}")
    sx, su = scales(spec)
    hx, hu = rel_step * sx, rel_step * su
    dx = np.concatenate([np.diag(hx), -np.diag(hx)])  # (2m, m)
    states = from_error(x0, dx)
    volts = np.broadcast_to(u0, (2 * m, n))
    extra = {} if params is None else {"params": params}
    f = state_derivative(spec, states, volts, wind, model, **extra)
    g = error_derivative(x0, states, f)
    A = (g[:m] - g[m:]).T / (2 * hx)
    du = np.concatenate([np.diag(hu), -np.diag(hu)])
    f = state_derivative(spec, np.broadcast_to(x0, (2 * n, x0.size)), u0 + du, wind, model, **extra)
    g = error_derivative(x0, np.broadcast_to(x0, (2 * n, x0.size)), f)
    B = (g[:n] - g[n:]).T / (2 * hu)
    return A, B


def discretize(A: np.ndarray, B: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation (Ad, Bd) over ``dt`` (the input held, as the env holds voltages)."""
    m, n = B.shape
    M = np.zeros((m + n, m + n))
    M[:m, :m], M[:m, m:] = A, B
    E = scipy.linalg.expm(M * dt)
    return E[:m, :m], E[:m, m:]


def dlqr(Ad: np.ndarray, Bd: np.ndarray, Q: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Discrete LQR: (K, P) with u = -K x minimising sum x'Qx + u'Ru (scipy's solve_discrete_are)."""
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    K = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    return K, P
