"""Forces and moments from flight data (the issue's Section V for flight logs).

Newton-Euler in body axes (Eq. 25 rearranged), from a log in the `logs` schema:

* force: F = m (a - g), i.e. the mass times the accelerometer's specific force f = a - g
  (body axes): F = m f;
* moment: M = I omega_dot + omega x I omega, omega_dot by a Savitzky-Golay smoother
  (scipy.signal.savgol_filter, local cubic over ``window_s`` seconds, first derivative):
  the derivative of a least-squares cubic fitted in a sliding window, which differentiates
  without amplifying sensor noise as finite differences do; the log must be uniformly sampled
  (resample first otherwise);
* rotor aerodynamic wrench (what `compact_regressors` models): M_r = M + J_z sum_i sigma_i
  [q Omega_i, -p Omega_i, dOmega_i/dt] (Eq. 25, gyroscopic and spin-up terms removed, dOmega/dt
  by the same smoother), minus the airframe wrench of Assumption 5 if ``airframe`` is True;
* prefilter (ours, for noisy flight data): `prefilter` smooths the regressors H and the
  measured wrench Z with the *same* linear filter (Savitzky-Golay, local cubic, no derivative).
  Z = H theta + noise stays Z_f = H_f theta + filtered noise with the same theta, because the
  filter is linear and theta constant; the white sensor noise that enters the regressors
  (errors in variables, which biases least squares towards zero) shrinks by the filter's noise
  gain (about 0.2 for 51 samples), while the excited band (below ~5 Hz for a 0.1 s window)
  passes. Filtered residuals are coloured, so decimate before trusting the OLS/MMR std.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter

from multirotor_gym.physics.compact import airframe_wrench
from multirotor_gym.vehicles.spec import VehicleSpec


def _window_rows(t, window_s: float, order: int, n_rows: int) -> tuple[int, float]:
    t = np.asarray(t, dtype=np.float64)
    dt = np.diff(t)
    if dt.size == 0 or np.any(dt <= 0):
        raise ValueError("time must be strictly increasing")
    h = float(np.mean(dt))
    if np.max(np.abs(dt - h)) > 1e-6 * max(h, 1e-12) + 1e-9:
        raise ValueError("time must be uniformly sampled for the Savitzky-Golay smoother (resample the log)")
    if not (np.isfinite(window_s) and window_s > 0):
        raise ValueError(f"window_s must be > 0 s, got {window_s}")
    n = int(round(window_s / h)) | 1
    n = max(n, order + 2 + (order + 2 + 1) % 2)
    if n > n_rows:
        raise ValueError(f"log too short ({n_rows} rows) for a {window_s} s smoothing window ({n} rows)")
    return n, h


def smooth_derivative(t, x, window_s: float = 0.1, order: int = 3) -> np.ndarray:
    """d x / d t along axis 0 by a Savitzky-Golay filter over ``window_s`` seconds (uniform t)."""
    x = np.asarray(x, dtype=np.float64)
    n, h = _window_rows(t, window_s, order, x.shape[0])
    return savgol_filter(x, n, order, deriv=1, delta=h, axis=0)


def body_wrench(spec: VehicleSpec, log: dict[str, np.ndarray], window_s: float = 0.1) -> np.ndarray:
    """Total non-gravitational wrench on the vehicle (N, 6) [N, N m]: F = m f, M = I omega_dot + omega x I omega."""
    f = np.stack([log["ax"], log["ay"], log["az"]], axis=1)
    om = np.stack([log["p"], log["q"], log["r"]], axis=1)
    om_dot = smooth_derivative(log["time"], om, window_s)
    I = spec.inertia
    moment = om_dot @ I.T + np.cross(om, om @ I.T)
    return np.concatenate([spec.mass * f, moment], axis=1)


def rotor_wrench_from_log(
    spec: VehicleSpec, log: dict[str, np.ndarray], *, window_s: float = 0.1, airframe: bool = False
) -> np.ndarray:
    """The rotor aerodynamic wrench F_r, M_r (N, 6) of a log: `body_wrench` with the J_z terms
    of Eq. 25 removed (and the airframe wrench if ``airframe``)."""
    n = spec.num_rotors
    W = body_wrench(spec, log, window_s)
    rotor = np.stack([log[f"omega_{i + 1}"] for i in range(n)], axis=1)
    rotor_dot = smooth_derivative(log["time"], rotor, window_s)
    p, q = log["p"], log["q"]
    sig = spec.spin_directions
    jz = spec.spin_inertia
    gyro = jz * np.stack([q * (rotor @ sig), -p * (rotor @ sig), rotor_dot @ sig], axis=1)
    W[:, 3:] += gyro
    if airframe:
        v_air = np.stack([log["u"], log["v"], log["w"]], axis=1)
        om = np.stack([p, q, log["r"]], axis=1)
        f_a, m_a = airframe_wrench(spec, v_air, om)
        W[:, :3] -= f_a
        W[:, 3:] -= m_a
    return W


def prefilter(t, x, window_s: float = 0.1, order: int = 3) -> np.ndarray:
    """``x`` smoothed along axis 0 by a Savitzky-Golay filter (local polynomial of ``order``
    over ``window_s`` seconds, uniform ``t``); any trailing shape (e.g. H of shape (N, 6, p)).
    Apply it to H and Z alike (module doc)."""
    x = np.asarray(x, dtype=np.float64)
    n, _ = _window_rows(t, window_s, order, x.shape[0])
    return savgol_filter(x, n, order, axis=0)


__all__ = ["body_wrench", "prefilter", "rotor_wrench_from_log", "smooth_derivative"]
