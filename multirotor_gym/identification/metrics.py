"""Fit metrics of Section V: R^2 (Eq. 39), NRMSE (Eq. 40), residual variance (Eq. 41), TIC (Eq. 51).

``z`` is the measured output, ``y_hat`` the model's; both 1-D of the same length N.
"""

from __future__ import annotations

import numpy as np


def _pair(z, y_hat) -> tuple[np.ndarray, np.ndarray]:
    z = np.asarray(z, dtype=np.float64)
    y_hat = np.asarray(y_hat, dtype=np.float64)
    if z.ndim != 1 or y_hat.shape != z.shape:
        raise ValueError(f"z and y_hat must be 1-D of equal length, got shapes {z.shape} and {y_hat.shape}")
    if z.size < 2:
        raise ValueError(f"z needs at least 2 samples, got {z.size}")
    if not (np.all(np.isfinite(z)) and np.all(np.isfinite(y_hat))):
        raise ValueError("z and y_hat must be finite (no NaN or inf)")
    return z, y_hat


def r_squared(z, y_hat) -> float:
    """Coefficient of determination, Eq. 39: R^2 = 1 - SS_R / SS_T with SS_T = z'z - N zbar^2.
    Negative when the model fits worse than the constant zbar (Tables 3-6)."""
    z, y_hat = _pair(z, y_hat)
    ss_t = float(np.sum((z - z.mean()) ** 2))
    if ss_t == 0.0:
        raise ValueError("R^2 is undefined for a constant z (SS_T = 0)")
    return 1.0 - float(np.sum((z - y_hat) ** 2)) / ss_t


def nrmse(z, y_hat) -> float:
    """Normalised root mean squared error, Eq. 40: RMS(z - y_hat) / range(z) (a fraction, not %)."""
    z, y_hat = _pair(z, y_hat)
    span = float(np.ptp(z))
    if span == 0.0:
        raise ValueError("NRMSE is undefined for a constant z (range 0)")
    return float(np.sqrt(np.mean((z - y_hat) ** 2))) / span


def residual_variance(z, y_hat, n_params: int) -> float:
    """Model residual variance, Eq. 41: sum (z - y_hat)^2 / (N - p)."""
    z, y_hat = _pair(z, y_hat)
    if not 0 <= n_params < z.size:
        raise ValueError(f"n_params must be in [0, N) = [0, {z.size}), got {n_params}")
    return float(np.sum((z - y_hat) ** 2)) / (z.size - n_params)


def tic(z, y_hat) -> float:
    """Theil's inequality coefficient, Eq. 51: RMS(y_hat - z) / (RMS(y_hat) + RMS(z)), in [0, 1]."""
    z, y_hat = _pair(z, y_hat)
    den = float(np.sqrt(np.mean(y_hat**2)) + np.sqrt(np.mean(z**2)))
    if den == 0.0:
        raise ValueError("TIC is undefined when z and y_hat are both zero")
    return float(np.sqrt(np.mean((y_hat - z) ** 2))) / den


def fit_metrics(z, y_hat, n_params: int) -> dict[str, float]:
    """All four metrics: {"r2", "sigma2", "nrmse", "tic"} (fractions, not %)."""
    return {
        "r2": r_squared(z, y_hat),
        "sigma2": residual_variance(z, y_hat, n_params),
        "nrmse": nrmse(z, y_hat),
        "tic": tic(z, y_hat),
    }


__all__ = ["fit_metrics", "nrmse", "r_squared", "residual_variance", "tic"]
