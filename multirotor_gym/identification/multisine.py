"""Orthogonal phase-optimised multisine inputs for flight tests (Morelli's method; ours, not the paper's).

The paper identifies its models from designed queries of a truth database (Sec. IV) and notes
that flight data need a stopping rule in the regression (Sec. V.A); how to excite a vehicle in
flight is not in the paper. We follow Morelli (E. A. Morelli, "Multiple input design for
real-time parameter estimation in the frequency domain", IFAC SYSID 2003; Klein & Morelli,
*Aircraft System Identification*, 2006, Sec. 9.4):

* every input j is a sum of harmonics of the base frequency 1/T,
  u_j(t) = sum_{k in K_j} A_j cos(2 pi k t / T + phi_k);
* the harmonic indices in the band [f_min, f_max] are dealt to the inputs in turn (input 0
  takes the 1st, (m+1)-th, ... in-band harmonic, input 1 the 2nd, (m+2)-th, ...), so that the
  sets K_j are disjoint and interleaved: each input covers the whole band, and over one period
  the inputs are mutually orthogonal (integral of u_i u_j over [0, T] = 0 for i != j, since
  cos(2 pi k t / T) and cos(2 pi l t / T) are orthogonal for k != l), in both time and
  frequency domains, even when they are applied all at once;
* phases start from Schroeder's phases (flat spectrum, low peak: phi_k = -pi k (k - 1) / M_j
  for the k-th of the M_j harmonics) and are then optimised for a low relative peak factor
  RPF = (max u - min u) / (2 sqrt(2) rms u) (1 for a single sinusoid): we minimise the L_p norm
  of u (p = 4 .. 64, continuation, analytic gradient, L-BFGS), a smooth surrogate of the peak
  (Morelli used a simplex search on the peak factor itself), and keep the best RPF seen;
* each input's time origin is then moved to a zero crossing (a common time shift of all its
  harmonics, which changes neither its spectrum nor its peak factor nor the orthogonality), so
  that the input starts and ends a period at zero and can be added to a trim without a jump;
* finally the amplitude is scaled so that max |u_j| equals the asked peak amplitude.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq, minimize

__all__ = ["Multisine", "design_multisine", "relative_peak_factor", "schroeder_phases"]


def relative_peak_factor(u) -> float:
    """Morelli's relative peak factor (max u - min u) / (2 sqrt(2) rms(u)) of a sampled signal
    (1 for a pure sinusoid sampled over whole periods)."""
    u = np.asarray(u, dtype=np.float64)
    rms = math.sqrt(float(np.mean(u * u)))
    if rms == 0.0:
        raise ValueError("relative peak factor is undefined for a zero signal")
    return float(np.ptp(u)) / (2.0 * math.sqrt(2.0) * rms)


def schroeder_phases(n: int) -> np.ndarray:
    """Schroeder's phases for ``n`` equal-amplitude harmonics: phi_k = -pi k (k - 1) / n, k = 1..n."""
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    k = np.arange(1, n + 1, dtype=np.float64)
    return -math.pi * k * (k - 1.0) / n


def _signal(t, harmonics, amplitude, phases, period):
    arg = 2.0 * math.pi * np.outer(t, harmonics) / period + phases
    return np.cos(arg) @ np.full(len(harmonics), amplitude)


def _grid(period: float, harmonics: np.ndarray, oversample: int = 16) -> np.ndarray:
    n = max(256, oversample * 2 * int(harmonics.max()))
    return np.arange(n) * (period / n)


def _optimise_phases(harmonics: np.ndarray, phases0: np.ndarray, period: float) -> np.ndarray:
    """Phases of lower relative peak factor by minimising the L_p norm (p = 4 .. 64); the
    best RPF seen (the start included) is returned."""
    t = _grid(period, harmonics)
    arg0 = 2.0 * math.pi * np.outer(t, harmonics) / period

    def rpf(ph):
        return relative_peak_factor(np.cos(arg0 + ph).sum(axis=1))

    rms = math.sqrt(harmonics.size / 2.0)
    best, best_rpf = phases0.copy(), rpf(phases0)
    ph = phases0.copy()
    for p in (4, 8, 16, 32, 64):

        def fun(x, p=p):
            z = np.cos(arg0 + x).sum(axis=1) / rms  # rms = sqrt(M / 2) whatever the phases
            m = float(np.mean(z**p))
            norm = m ** (1.0 / p)  # ||z||_p, which tends to max |z| as p grows
            grad = -(norm / m) * ((z ** (p - 1)) @ np.sin(arg0 + x)) / (t.size * rms)
            return norm, grad

        res = minimize(fun, ph, jac=True, method="L-BFGS-B", options={"maxiter": 300})
        ph = res.x
        r = rpf(ph)
        if r < best_rpf:
            best, best_rpf = ph.copy(), r
    return best


def _zero_start(harmonics: np.ndarray, phases: np.ndarray, period: float) -> np.ndarray:
    """Phases shifted by a common time tau (phi_k + 2 pi k tau / T) so that u(0) = 0, tau the
    zero crossing of least slope."""
    t = _grid(period, harmonics)
    u = _signal(t, harmonics, 1.0, phases, period)
    idx = np.flatnonzero(np.signbit(u) != np.signbit(np.roll(u, -1)))
    if idx.size == 0:  # pragma: no cover - a zero-mean sum of cosines always crosses zero
        return phases
    w = 2.0 * math.pi * harmonics / period
    slope = np.abs(np.sin(np.outer(t[idx], w) + phases) @ w)
    i = int(idx[np.argmin(slope)])
    t_hi = t[i + 1] if i + 1 < t.size else period
    tau = brentq(lambda s: float(_signal(np.array([s]), harmonics, 1.0, phases, period)[0]), t[i], t_hi)
    return np.mod(phases + w * tau + math.pi, 2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Multisine:
    """A set of mutually orthogonal multisine inputs (see the module doc).

    Attributes:
        period: T [s]; the base frequency is 1/T.
        names: one name per input.
        harmonics: per input, the harmonic indices k (frequency k / T) it carries.
        amplitudes: per input, the amplitude of each of its harmonics (equal within an input).
        phases: per input, the phase of each harmonic [rad].
    """

    period: float
    names: tuple[str, ...]
    harmonics: tuple[np.ndarray, ...]
    amplitudes: tuple[float, ...]
    phases: tuple[np.ndarray, ...]

    @property
    def n_inputs(self) -> int:
        return len(self.names)

    def frequencies(self, i: int) -> np.ndarray:
        """Frequencies [Hz] of input ``i``."""
        return self.harmonics[i] / self.period

    def __call__(self, t) -> np.ndarray:
        """Input values at times ``t`` [s], shape (len(t), n_inputs); periodic with period T."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        return np.stack(
            [_signal(t, k, a, ph, self.period) for k, a, ph in zip(self.harmonics, self.amplitudes, self.phases)],
            axis=-1,
        )

    def sample(self, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(t, u): ``n`` uniform samples over one period (default 16 per shortest wavelength)."""
        kmax = max(int(k.max()) for k in self.harmonics)
        n = n or max(256, 32 * kmax)
        t = np.arange(n) * (self.period / n)
        return t, self(t)

    def relative_peak_factors(self) -> np.ndarray:
        """RPF of each input over one period."""
        _, u = self.sample()
        return np.array([relative_peak_factor(u[:, j]) for j in range(self.n_inputs)])


def design_multisine(
    n_inputs: int,
    period: float,
    band: tuple[float, float],
    amplitudes: float | Sequence[float] = 1.0,
    *,
    names: Sequence[str] | None = None,
    optimise: bool = True,
) -> Multisine:
    """Morelli's orthogonal phase-optimised multisines (see the module doc).

    Args:
        n_inputs: number of inputs m (>= 1).
        period: T [s] (> 0): the frequency resolution 1/T and the length of one orthogonal period.
        band: (f_min, f_max) [Hz], 0 < f_min < f_max: the harmonics k / T inside it are used.
        amplitudes: peak amplitude (max |u_j| over a period) per input, or one for all (> 0).
        names: input names (default u0, u1, ...).
        optimise: phase optimisation after the Schroeder start (False: Schroeder phases only).

    Raises ValueError naming the argument when it is out of range or the band holds fewer than
    one harmonic per input.
    """
    if int(n_inputs) != n_inputs or n_inputs < 1:
        raise ValueError(f"n_inputs must be an integer >= 1, got {n_inputs}")
    n_inputs = int(n_inputs)
    if not (math.isfinite(period) and period > 0):
        raise ValueError(f"period must be finite and > 0 s, got {period}")
    f_min, f_max = (float(f) for f in band)
    if not (math.isfinite(f_min) and math.isfinite(f_max) and 0.0 < f_min < f_max):
        raise ValueError(f"band must be (f_min, f_max) with 0 < f_min < f_max [Hz], got {band}")
    amps = np.broadcast_to(np.asarray(amplitudes, dtype=np.float64), (n_inputs,))
    if not np.all(np.isfinite(amps) & (amps > 0)):
        raise ValueError(f"amplitudes must be finite and > 0, got {amplitudes}")
    names = tuple(names) if names is not None else tuple(f"u{j}" for j in range(n_inputs))
    if len(names) != n_inputs:
        raise ValueError(f"names must have n_inputs = {n_inputs} entries, got {len(names)}")
    k_all = np.arange(math.ceil(f_min * period - 1e-9), math.floor(f_max * period + 1e-9) + 1)
    k_all = k_all[k_all >= 1]
    if k_all.size < n_inputs:
        raise ValueError(
            f"band {band} Hz holds {k_all.size} harmonics of 1/T = {1 / period:.4g} Hz, fewer than n_inputs = "
            f"{n_inputs}: widen the band or lengthen the period"
        )
    harmonics, phases, per_amp = [], [], []
    for j in range(n_inputs):
        k = k_all[j::n_inputs].astype(np.float64)
        ph = schroeder_phases(k.size)
        if optimise and k.size > 1:
            ph = _optimise_phases(k, ph, period)
        ph = _zero_start(k, ph, period)
        t = _grid(period, k)
        peak = float(np.max(np.abs(_signal(t, k, 1.0, ph, period))))
        harmonics.append(k)
        phases.append(ph)
        per_amp.append(float(amps[j]) / peak)
    return Multisine(
        period=float(period),
        names=names,
        harmonics=tuple(harmonics),
        amplitudes=tuple(per_amp),
        phases=tuple(phases),
    )
