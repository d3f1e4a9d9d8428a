r"""Dryden continuous turbulence, MIL-F-8785C low-altitude model, exactly discretised.

Model (MIL-F-8785C, low altitude, h < 1000 ft; h and lengths in FEET in these
formulas, converted to and from SI here):

* scale lengths  L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2
* intensities    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
  with W20 the wind speed at 20 ft (light 15 kt, moderate 30 kt, severe 45 kt);
* h is clipped to [10 ft, 1000 ft]: below 10 ft the formulas degenerate
  (L_w -> 0), and above 1000 ft the low-altitude values are held (at 1000 ft
  they meet: L_u = L_w = 1000 ft, sigma_u = sigma_w). The medium/high-altitude
  model of the specification is not implemented.
* shaping filters (Taylor's frozen turbulence, V = airspeed, T = L / V)::

      H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + T_u s)
      H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) T_v s) / (1 + T_v s)^2
      H_w(s) = sigma_w sqrt(L_w / (pi V)) (1 + sqrt(3) T_w s) / (1 + T_w s)^2

  which give variance sigma^2 when driven by white noise of two-sided
  intensity pi, and the autocorrelations (xi = V tau)::

      R_u(xi) = sigma_u^2 exp(-xi / L_u)
      R_v(xi) = sigma_v^2 (1 - xi / (2 L_v)) exp(-xi / L_v)   (w likewise)

Axes: u along the horizontal projection of the mean wind (north when there is
no horizontal mean wind), v horizontal and 90 deg clockwise from u (seen from
above; u north -> v east), w down. The output is mean_wind + turbulence turned
into world NED.

Discretisation (exact for any dt, for V, L and sigma held over the step)
-----------------------------------------------------------------------
Each channel is written as sigma times a unit-variance process in the
dimensionless time t / T, so the state does not depend on sigma, L or V and
only theta = V dt / L enters a step (V, L, sigma may then change from step to
step, per env, without rescaling the state).

u channel (first order, Ornstein-Uhlenbeck)::

    z[k+1] = a z[k] + sqrt(1 - a^2) e_k,   a = exp(-theta),   u = sigma_u z.

v and w channels (second order, repeated pole at -1/T). In normalised time
the filter (1 + sqrt3 s) / (1 + s)^2 has the Jordan state-space form::

    dx/dt' = A x + b n(t'),   A = [[-1, 1], [0, -1]],   b = [0, 1]^T,
    z = c x,   c = [1 - sqrt3, sqrt3]

(x2 = n / (1 + s), x1 = x2 / (1 + s), and c1 + c2 (1 + s) = 1 + sqrt3 s).
With unit-intensity white noise n the stationary covariance solves
A P + P A^T + b b^T = 0:  P = [[1/4, 1/4], [1/4, 1/2]], and
c P c^T = 1, c exp(A t') P c^T = (1 - t'/2) exp(-t'), i.e. z has exactly the
Dryden autocorrelation above with unit variance. Over one step::

    x[k+1] = Phi x[k] + q_k,   Phi = exp(A theta) = exp(-theta) [[1, theta], [0, 1]]
    Q = Cov(q_k) = int_0^theta exp(A s) b b^T exp(A^T s) ds
      = int_0^theta exp(-2s) [[s^2, s], [s, 1]] ds
      = [[g3 / 4, g2 / 4], [g2 / 4, g1 / 2]],   g_n = G(n, 2 theta)

with G(n, x) = 1 - exp(-x) sum_{k<n} x^k / k! the regularised lower incomplete
gamma function (equivalently Q = P - Phi P Phi^T). q_k = L_Q e_k, e_k ~ N(0, I),
with the closed-form Cholesky factor l11 = sqrt(q11), l21 = q12 / l11,
l22 = sqrt(q22 - l21^2) (~ sqrt(theta) / 2 for small theta: no cancellation).
All of it is elementwise, so envs with different V and L are stepped together.
For small theta (the usual case: V dt / L ~ 1e-5 .. 1e-3 at dt = 2 ms)
g3 ~ (2 theta)^3 / 6 would be lost to cancellation in the closed form, so g2
and g3 are summed as power series there (see `second_order_discretisation`).
The state is drawn from N(0, P) at reset, so there is no start-up transient.

Airspeed: the filters are driven at V = max(|mean_wind - vehicle ground
velocity|, min_airspeed) per env. The turbulence is a frozen field carried by
the mean wind and the vehicle flies through it at its air-relative speed; a
vehicle hovering in still air would give V -> 0, T -> inf, a field that never
changes, so V is floored at ``min_airspeed`` (the field then drifts past at
that speed). The turbulence's own contribution to the airspeed is ignored.
"""

from __future__ import annotations

import numbers

import numpy as np
from numpy.typing import ArrayLike, NDArray

from multirotor_gym.wind.base import (
    FOOT,
    KNOT,
    MAX_WIND_SPEED,
    FloatArray,
    WindModel,
    airspeed,
    check_real,
    check_vector3,
    child_rng,
    is_env_streams,
)

#: MIL-F-8785C W20 (wind speed at 20 ft) of the named severities [m/s].
DRYDEN_W20: dict[str, float] = {"light": 15.0 * KNOT, "moderate": 30.0 * KNOT, "severe": 45.0 * KNOT}

#: Altitude range of the low-altitude formulas [ft]; altitudes are clipped to it.
H_MIN_FT = 10.0
H_MAX_FT = 1000.0

_THETA_MIN = 1e-30
_SQRT3 = np.sqrt(3.0)
_C1, _C2 = 1.0 - _SQRT3, _SQRT3  # output row c of the second-order filter


def dryden_w20(severity: str | float) -> float:
    """W20 [m/s] of a severity name ('light' | 'moderate' | 'severe') or of W20 itself [m/s, >= 0]."""
    if isinstance(severity, str):
        key = severity.strip().lower()
        if key not in DRYDEN_W20:
            raise ValueError(
                f"severity must be one of {sorted(DRYDEN_W20)} or W20 in [0, {MAX_WIND_SPEED:g}] m/s, got {severity!r}"
            )
        return DRYDEN_W20[key]
    if isinstance(severity, bool) or not isinstance(severity, numbers.Real):
        raise TypeError(
            f"severity must be one of {sorted(DRYDEN_W20)} or W20 in [0, {MAX_WIND_SPEED:g}] m/s, "
            f"got {type(severity).__name__}"
        )
    return check_real("severity (W20)", severity, low=0.0, high=MAX_WIND_SPEED, unit="m/s")


def _clipped_feet(altitude_m: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """(h, 0.177 + 0.000823 h): altitude in feet clipped to [10, 1000] ft, and the common factor."""
    h = np.clip(np.asarray(altitude_m, dtype=np.float64) / FOOT, H_MIN_FT, H_MAX_FT)
    return h, 0.177 + 0.000823 * h


def dryden_scale_lengths(altitude_m: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(L_u, L_v, L_w) [m] at altitude(s) ``altitude_m`` [m] (MIL-F-8785C low altitude)."""
    h, d = _clipped_feet(altitude_m)
    lu = h / d**1.2 * FOOT
    return lu, lu.copy(), h * FOOT


def dryden_intensities(altitude_m: ArrayLike, w20: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(sigma_u, sigma_v, sigma_w) [m/s] at altitude(s) [m] for W20 [m/s] (MIL-F-8785C low altitude)."""
    _, d = _clipped_feet(altitude_m)
    sw = np.full_like(d, 0.1 * w20)
    su = sw / d**0.4
    return su, su.copy(), sw


# Below this x = 2 theta the incomplete gammas are summed as series: the closed
# form loses ~eps / x^3 relative accuracy in g3 (measured 2.5e-13 at 0.05), and
# 7 series terms leave a relative remainder < 2e-15 there.
_SERIES_X = 0.05
# S3(x) = G(3, x) exp(x) 3! / x^3 = sum_j 3! x^j / (3 + j)!, highest power first (Horner).
_SERIES_S3 = tuple(6.0 / float(np.prod(np.arange(1, j + 4, dtype=float))) for j in range(7))[::-1]


class _Workspace:
    """Preallocated per-step buffers (B envs).

    The step is ~80 small ufunc calls; letting each allocate its own (B,) or
    (2, B) temporary costs a good part of the time in malloc and page faults,
    so every temporary has a buffer here and the ufuncs write with ``out=``.
    """

    def __init__(self, n: int) -> None:
        self.h, self.log_d, self.sigma_u, self.u, self.v, self.tmp = np.empty((6, n))
        self.sq = np.empty((n, 3))
        (
            self.theta,
            self.x,
            self.e,
            self.g1,
            self.phi,
            self.g2,
            self.g3,
            self.s3,
            self.l11,
            self.l21,
            self.l22,
            self.cx,
        ) = np.empty((12, 2, n))
        self.noise = np.empty((5, n))


def _gamma23(x: FloatArray, e: FloatArray, g1: FloatArray, g2: FloatArray, g3: FloatArray, scratch: FloatArray) -> None:
    """g2, g3 <- G(2, x), G(3, x), given e = exp(-x) and g1 = G(1, x) = 1 - exp(-x) (all same shape).

    Accurate to a few ulp (relative) for any x > 0: power series below
    _SERIES_X, closed form above. ``scratch`` is overwritten.
    """
    s3 = scratch  # S3(x) by Horner
    s3.fill(_SERIES_S3[0])
    for c in _SERIES_S3[1:]:
        s3 *= x
        s3 += c
    np.multiply(x, x, out=g2)
    g2 *= e
    g2 *= 0.5  # x^2 exp(-x) / 2
    np.multiply(g2, x, out=g3)
    g3 *= s3
    g3 *= 1.0 / 3.0  # exp(-x) x^3 S3 / 6
    g2 += g3  # G(2, x) = G(3, x) + x^2 exp(-x) / 2
    large = x >= _SERIES_X
    if large.any():  # rare (theta >= 0.025): closed form where it is accurate
        g2_closed = g1 - x * e
        g3_closed = g2_closed - 0.5 * x * x * e
        np.copyto(g2, g2_closed, where=large)
        np.copyto(g3, g3_closed, where=large)


def second_order_discretisation(theta: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Exact one-step matrices of the normalised second-order Dryden filter.

    For theta = V dt / L (any shape, > 0) returns Phi and Q, each of shape
    theta.shape + (2, 2): x[k+1] = Phi x[k] + q_k with Cov(q_k) = Q, for the
    state-space form in the module docstring (unit-variance output c x). This
    is what `DrydenTurbulence` steps with (it uses the Cholesky factor of Q).
    """
    th = np.asarray(theta, dtype=np.float64)
    if not np.all(np.isfinite(th)) or np.any(th <= 0.0):
        raise ValueError("theta must be finite and > 0")
    x = 2.0 * th.reshape(-1)
    e = np.exp(-x)
    g1 = -np.expm1(-x)
    g2, g3 = np.empty_like(x), np.empty_like(x)
    _gamma23(x, e, g1, g2, g3, np.empty_like(x))
    t = x / 2.0
    phi = np.zeros(x.shape + (2, 2))
    phi[:, 0, 0] = phi[:, 1, 1] = np.exp(-t)
    phi[:, 0, 1] = t * np.exp(-t)
    q = np.empty(x.shape + (2, 2))
    q[:, 0, 0] = g3 / 4.0
    q[:, 0, 1] = q[:, 1, 0] = g2 / 4.0
    q[:, 1, 1] = g1 / 2.0
    return phi.reshape(th.shape + (2, 2)), q.reshape(th.shape + (2, 2))


def _advance(zu: FloatArray, xs: FloatArray, w: _Workspace) -> None:
    """Exact step of the normalised Dryden states, in place (see the module docstring).

    zu (B,): u channel; xs (2, 2, B): [v, w] channel x [x1, x2] states;
    w.theta (2, B): [V dt / L_u, V dt / L_w] (L_v = L_u, so u and v share
    theta[0]); w.noise (5, B): standard normal. Overwrites the other buffers.
    """
    theta, x, e, g1, phi, noise, tmp = w.theta, w.x, w.e, w.g1, w.phi, w.noise, w.g3
    # A floor far below any real step keeps g3 ~ theta^3 from underflowing to 0
    # (l21 divides by its root); a 1e-30 change of theta changes nothing measurable.
    np.maximum(theta, _THETA_MIN, out=theta)
    np.multiply(theta, 2.0, out=x)
    np.negative(x, out=e)
    np.expm1(e, out=g1)
    np.negative(g1, out=g1)  # 1 - exp(-2 theta), accurate for small theta
    np.exp(np.negative(x, out=e), out=e)  # exp(-2 theta)
    np.sqrt(e, out=phi)  # exp(-theta)

    # u: z <- exp(-theta) z + sqrt(1 - exp(-2 theta)) e
    zu *= phi[0]
    np.sqrt(g1[0], out=w.tmp)
    w.tmp *= noise[0]
    zu += w.tmp

    # v, w: x <- Phi x + L_Q n, Q = [[g3/4, g2/4], [g2/4, g1/2]] = L_Q L_Q^T.
    _gamma23(x, e, g1, w.g2, w.g3, w.s3)
    l11, l21, l22 = w.l11, w.l21, w.l22
    np.sqrt(w.g3, out=w.s3)
    np.multiply(w.s3, 0.5, out=l11)  # sqrt(g3 / 4)
    np.divide(w.g2, w.s3, out=l21)
    l21 *= 0.5  # (g2 / 4) / l11
    np.multiply(l21, l21, out=l22)
    g1 *= 0.5
    np.subtract(g1, l22, out=l22)
    np.maximum(l22, 0.0, out=l22)  # rounding only: q22 - l21^2 ~ theta / 4 > 0
    np.sqrt(l22, out=l22)
    n = noise[1:5].reshape(2, 2, -1)  # [v, w] x [first, second] noise
    n1, n2 = n[:, 0], n[:, 1]
    x1, x2 = xs[:, 0], xs[:, 1]
    new1 = w.x  # x is no longer needed
    np.multiply(theta, x2, out=new1)
    new1 += x1
    new1 *= phi
    np.multiply(l11, n1, out=tmp)
    new1 += tmp  # exp(-theta) (x1 + theta x2) + l11 n1
    x2 *= phi
    np.multiply(l21, n1, out=tmp)
    x2 += tmp
    np.multiply(l22, n2, out=tmp)
    x2 += tmp  # exp(-theta) x2 + l21 n1 + l22 n2
    np.copyto(x1, new1)


class DrydenTurbulence(WindModel):
    """MIL-F-8785C low-altitude Dryden turbulence (+ the mean wind), per env.

    Args:
        severity: 'light' | 'moderate' | 'severe' (W20 = 15 | 30 | 45 kt) or
            W20 itself [m/s, >= 0], the wind speed at 20 ft that sets the
            intensities (sigma_w = 0.1 W20).
        mean_wind: (3,) world NED mean wind [m/s], or None for none. It sets
            the turbulence axes and the airspeed of the filters, and it is
            INCLUDED in the output (output = mean_wind + turbulence): do not
            add a ConstantWind of the same velocity on top.
        min_airspeed: floor [m/s, > 0] of the airspeed that drives the filters.

    See the module docstring for the formulas and the exact discretisation.
    """

    def __init__(
        self, severity: str | float = "light", mean_wind: ArrayLike | None = None, min_airspeed: float = 1.0
    ) -> None:
        self.w20: float = dryden_w20(severity)
        self.mean_wind: FloatArray = (
            np.zeros(3) if mean_wind is None else check_vector3("mean_wind", mean_wind, max_norm=MAX_WIND_SPEED)
        )
        self.min_airspeed: float = check_real(
            "min_airspeed", min_airspeed, low=0.0, low_open=True, high=MAX_WIND_SPEED, unit="m/s"
        )
        horiz = float(np.hypot(self.mean_wind[0], self.mean_wind[1]))
        if horiz > 1e-9:
            self._cos_chi, self._sin_chi = self.mean_wind[0] / horiz, self.mean_wind[1] / horiz
        else:  # no horizontal mean wind: u axis north
            self._cos_chi, self._sin_chi = 1.0, 0.0
        self._zu: FloatArray = np.empty(0)  # normalised u state (B,)
        self._xs: FloatArray = np.empty((2, 2, 0))  # normalised [v, w] x [x1, x2] states
        self._noise_rng: np.random.Generator | None = None
        self._work = _Workspace(0)

    @property
    def axes_heading_deg(self) -> float:
        """Heading of the u axis [deg clockwise from north] (the direction the mean wind blows TO)."""
        return float(np.degrees(np.arctan2(self._sin_chi, self._cos_chi)))

    @staticmethod
    def _stationary(n: int, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
        """n draws of the stationary state: z_u ~ N(0, 1), [x1, x2] ~ N(0, P) for v and w."""
        # Env axis first, so that a draw's row k belongs to env k whatever the generator.
        e = rng.standard_normal((n, 5)).T
        # P = [[1/4, 1/4], [1/4, 1/2]] = L L^T with L = [[1/2, 0], [1/2, 1/2]].
        a, b = e[1:5:2], e[2:5:2]  # (2, n) each: [v, w]
        xs = np.stack([0.5 * a, 0.5 * (a + b)], axis=1)
        return e[0].copy(), xs

    def _reset(self, num_envs: int, rng: np.random.Generator) -> None:
        self._zu, self._xs = self._stationary(num_envs, rng)
        # Per-env streams are used as they are (env k's noise from env k's seed);
        # a single Generator gets a child stream of its own (see `child_rng`).
        self._noise_rng = rng if is_env_streams(rng) else child_rng(rng)
        self._work = _Workspace(num_envs)

    def _reset_envs(self, indices: NDArray[np.intp], rng: np.random.Generator) -> None:
        zu, xs = self._stationary(indices.size, rng)
        self._zu[indices] = zu
        self._xs[:, :, indices] = xs

    def _step(self, dt: float, position: FloatArray, velocity: FloatArray) -> FloatArray:
        w, mean = self._work, self.mean_wind
        h, log_d, sigma_u, u, v, tmp = w.h, w.log_d, w.sigma_u, w.u, w.v, w.tmp
        np.multiply(position[:, 2], -1.0 / FOOT, out=h)  # altitude [ft]
        np.clip(h, H_MIN_FT, H_MAX_FT, out=h)
        np.multiply(h, 0.000823, out=log_d)
        log_d += 0.177
        np.log(log_d, out=log_d)  # log(0.177 + 0.000823 h)
        sigma_w = 0.1 * self.w20
        np.multiply(log_d, -0.4, out=sigma_u)
        np.exp(sigma_u, out=sigma_u)
        sigma_u *= sigma_w  # sigma_w / d^0.4

        # Output at the start of the step (zero-order hold over [t, t + dt)).
        cx = w.cx  # unit-variance v and w: c x = (1 - sqrt3) x1 + sqrt3 x2
        np.multiply(self._xs[:, 0], _C1, out=cx)
        np.multiply(self._xs[:, 1], _C2, out=w.g3)
        cx += w.g3
        np.multiply(sigma_u, self._zu, out=u)
        np.multiply(sigma_u, cx[0], out=v)
        out = np.empty((position.shape[0], 3))
        c, s = self._cos_chi, self._sin_chi
        if s == 0.0 and c == 1.0:  # u axis north (the common case): no turn
            np.add(u, mean[0], out=out[:, 0])
            np.add(v, mean[1], out=out[:, 1])
        else:  # turn (u, v) from wind axes to (north, east)
            np.multiply(u, c, out=out[:, 0])
            np.multiply(v, -s, out=tmp)
            out[:, 0] += tmp
            out[:, 0] += mean[0]
            np.multiply(u, s, out=out[:, 1])
            np.multiply(v, c, out=tmp)
            out[:, 1] += tmp
            out[:, 1] += mean[1]
        np.multiply(cx[1], sigma_w, out=out[:, 2])
        out[:, 2] += mean[2]

        # Airspeed driving the filters: max(|mean_wind - ground velocity|, min_airspeed).
        speed = airspeed(velocity, mean, self.min_airspeed, scratch=w.sq)
        theta = w.theta
        np.multiply(speed, dt / FOOT, out=theta[1])
        theta[1] /= h  # V dt / L_w, L_w = h
        np.multiply(log_d, 1.2, out=theta[0])
        np.exp(theta[0], out=theta[0])
        theta[0] *= theta[1]  # V dt / L_u, L_u = h / d^1.2
        assert self._noise_rng is not None
        if isinstance(self._noise_rng, np.random.Generator):
            self._noise_rng.standard_normal(out=w.noise)
        else:
            w.noise[:] = self._noise_rng.standard_normal((w.noise.shape[1], 5)).T
        _advance(self._zu, self._xs, w)
        return out

    def __repr__(self) -> str:
        return (
            f"DrydenTurbulence(severity={self.w20:.4g}, mean_wind={self.mean_wind.tolist()}, "
            f"min_airspeed={self.min_airspeed:g})"
        )
