"""Wind models (multirotor_gym.wind) against MIL-F-8785C and their own contracts.

The Dryden statistics are checked against the specification's formulas,
re-implemented here in feet (the package's code is not used for the targets):

    L_w = h,  L_u = L_v = h / (0.177 + 0.000823 h)^1.2        (h in ft, 10..1000)
    sigma_w = 0.1 W20,  sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4
    R_u(xi) = sigma_u^2 exp(-xi / L_u)
    R_v(xi) = sigma_v^2 (1 - xi / (2 L_v)) exp(-xi / L_v)     (w likewise)

Statistical tolerances: every estimate is an average over B independent envs
(each env's own time average, or one sample each), so its standard error is
the across-env standard deviation / sqrt(B), measured from the same data.
Estimates must lie within 5 standard errors of the target (a false alarm
probability below 1e-6 per check for a correct model), and each test also
asserts that its standard error is small enough for the check to have teeth.
The generators are seeded, so the tests are deterministic.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from multirotor_gym.wind import (
    ConstantWind,
    DrydenTurbulence,
    NoWind,
    OneCosineGust,
    RandomHeading,
    WindModel,
    WindNotResetError,
    WindRamp,
    WindScale,
    WindSum,
    dryden_intensities,
    dryden_scale_lengths,
    make_wind,
    wind_from_severity,
)
from multirotor_gym.wind.dryden import second_order_discretisation

FT = 0.3048  # m
KT = 1852.0 / 3600.0  # m/s
W20_MODERATE = 30.0 * KT
N_SE = 5.0  # tolerance in standard errors


# --------------------------------------------------------------------------- reference formulas


def mil_lengths(alt_m):
    """(L_u, L_v, L_w) [m], MIL-F-8785C low altitude, computed in feet."""
    h = np.clip(np.asarray(alt_m, dtype=float) / FT, 10.0, 1000.0)
    lu = h / (0.177 + 0.000823 * h) ** 1.2
    return lu * FT, lu * FT, h * FT


def mil_sigmas(alt_m, w20):
    """(sigma_u, sigma_v, sigma_w) [m/s], MIL-F-8785C low altitude."""
    h = np.clip(np.asarray(alt_m, dtype=float) / FT, 10.0, 1000.0)
    sw = 0.1 * w20 * np.ones_like(h)
    su = sw / (0.177 + 0.000823 * h) ** 0.4
    return su, su, sw


def r_first(xi, length):
    return np.exp(-xi / length)


def r_second(xi, length):
    return (1.0 - xi / (2.0 * length)) * np.exp(-xi / length)


def within(estimate_per_env, target, what):
    """Mean over envs of per-env estimates equals target within N_SE standard errors."""
    est = float(np.mean(estimate_per_env))
    se = float(np.std(estimate_per_env, ddof=1) / math.sqrt(len(estimate_per_env)))
    assert abs(est - target) <= N_SE * se, f"{what}: {est:.5f} vs {target:.5f} (se {se:.2e})"
    return se


def batch(b, alt_m=0.0, vel=(0.0, 0.0, 0.0)):
    pos = np.zeros((b, 3))
    pos[:, 2] = -np.asarray(alt_m, dtype=float)
    return pos, np.broadcast_to(np.asarray(vel, dtype=float), (b, 3)).copy()


# --------------------------------------------------------------------------- Dryden: formulas


def test_scale_lengths_and_intensities_follow_mil_f_8785c():
    alt = np.array([0.0, 1.0, 3.048, 5.0, 30.0, 100.0, 304.8, 1000.0])
    for got, want in zip(dryden_scale_lengths(alt), mil_lengths(alt)):
        np.testing.assert_allclose(got, want, rtol=1e-12)
    for got, want in zip(dryden_intensities(alt, W20_MODERATE), mil_sigmas(alt, W20_MODERATE)):
        np.testing.assert_allclose(got, want, rtol=1e-12)
    # At the 1000 ft top the formulas meet: L_u = L_w = 1000 ft and sigma_u = sigma_w.
    lu, _, lw = dryden_scale_lengths(304.8)
    su, _, sw = dryden_intensities(304.8, W20_MODERATE)
    assert lu == pytest.approx(304.8) and lw == pytest.approx(304.8) and su == pytest.approx(sw)


def test_second_order_discretisation_is_exact():
    """Phi and Q of the normalised (1 + sqrt3 s) / (1 + s)^2 filter, three independent ways.

    Van Loan (scipy expm) where it is accurate, the power series of the
    integral Q = int_0^theta exp(-2s) [[s^2, s], [s, 1]] ds for small theta
    (where Q11 ~ theta^3 / 3 and a closed form cancels), and the Lyapunov
    identity Q = P - Phi P Phi^T with P the stationary covariance.
    """
    a = np.array([[-1.0, 1.0], [0.0, -1.0]])
    g = np.array([[0.0, 0.0], [0.0, 1.0]])
    theta = np.array([0.01, 0.03, 0.1, 0.5, 1.0, 3.0, 10.0])
    phi, q = second_order_discretisation(theta)
    for k, th in enumerate(theta):
        np.testing.assert_allclose(phi[k], expm(a * th), rtol=1e-12, atol=1e-15)
        if th <= 1.0:  # Van Loan's exp(-A theta) block grows like exp(theta): keep it accurate
            e = expm(np.block([[-a, g], [np.zeros((2, 2)), a.T]]) * th)
            np.testing.assert_allclose(q[k], e[2:, 2:].T @ e[:2, 2:], rtol=1e-9)

    small = np.array([1e-12, 1e-9, 1e-6, 1e-4, 1e-2])
    _, q = second_order_discretisation(small)
    j = np.arange(12)[:, None]
    fact = np.cumprod(np.r_[1.0, np.arange(1.0, 12.0)])[:, None]
    series = lambda p: np.sum((-2.0) ** j * small ** (j + p) / (fact * (j + p)), axis=0)  # noqa: E731
    np.testing.assert_allclose(q[:, 0, 0], series(3), rtol=1e-12)
    np.testing.assert_allclose(q[:, 0, 1], series(2), rtol=1e-12)
    np.testing.assert_allclose(q[:, 1, 1], series(1), rtol=1e-12)

    p = np.array([[0.25, 0.25], [0.25, 0.5]])
    c = np.array([1.0 - math.sqrt(3.0), math.sqrt(3.0)])
    assert c @ p @ c == pytest.approx(1.0)  # unit-variance output
    theta = np.logspace(-6, 1.5, 40)
    phi, q = second_order_discretisation(theta)
    np.testing.assert_allclose(q, p - phi @ p @ np.swapaxes(phi, -1, -2), atol=1e-15)
    # The output autocorrelation of this state-space form is the Dryden one.
    np.testing.assert_allclose(np.einsum("i,kij,jl,l->k", c, phi, p, c), r_second(theta, 1.0), rtol=1e-12)


# --------------------------------------------------------------------------- Dryden: variance


@pytest.mark.parametrize("dt, n_steps", [(0.002, 2500), (0.02, 1000)])
def test_dryden_std_matches_sigma_at_two_dt_and_two_altitudes(dt, n_steps):
    """Two altitude groups (5 m, 30 m) in one batch: per-env L and sigma differ.

    Airspeed 30 m/s (a vehicle flying north in still air: u axis north, v east,
    w down) so that the runs span 1-16 u correlation lengths; a discretisation
    with the wrong stationary variance would drift away from sigma^2 on that
    time scale (and at dt = 2 ms a port like the one in the task brief would be
    off by a factor ~70 in sigma).
    """
    b_half = 3000
    alts = np.repeat([5.0, 30.0], b_half)
    b = alts.size
    pos, vel = batch(b, alts, (30.0, 0.0, 0.0))
    sig = np.stack(mil_sigmas(alts, W20_MODERATE), axis=1)  # (B, 3)
    model = DrydenTurbulence("moderate", min_airspeed=1.0)
    model.reset(b, np.random.default_rng(1))
    sum_sq = np.zeros((b, 3))
    sum_uv = np.zeros(b)
    half = n_steps // 2
    for k in range(n_steps):
        z = model.step(dt, pos, vel) / sig  # no mean wind: output = turbulence
        if k >= half:  # second half: any drift from the stationary start shows most here
            sum_sq += z * z
            sum_uv += z[:, 0] * z[:, 1]
    var = sum_sq / (n_steps - half)
    for g, alt in enumerate((5.0, 30.0)):
        rows = slice(g * b_half, (g + 1) * b_half)
        for c, name in enumerate("uvw"):
            se = within(var[rows, c], 1.0, f"var_{name}/sigma_{name}^2 at {alt} m, dt {dt}")
            assert se < 0.025
        within(sum_uv[rows] / (n_steps - half), 0.0, f"corr(u, v) at {alt} m")


def test_dryden_is_stationary_from_reset():
    """The first output after reset already has std sigma (no start-up transient).

    Four altitudes, two of them clipped (0 m -> 10 ft, 500 m -> 1000 ft).
    """
    alts = np.repeat([0.0, 5.0, 30.0, 500.0], 20000)
    b = alts.size
    pos, vel = batch(b, alts)
    model = DrydenTurbulence(W20_MODERATE, mean_wind=(3.0, -4.0, 0.5))
    model.reset(b, np.random.default_rng(2))
    w = model.step(0.002, pos, vel) - np.array([3.0, -4.0, 0.5])
    sig = np.stack(mil_sigmas(alts, W20_MODERATE), axis=1)
    z = w / sig
    for g in range(4):
        rows = slice(g * 20000, (g + 1) * 20000)
        # Horizontal: u and v are turned into north/east but have the same sigma,
        # so each world horizontal component has variance sigma_u^2.
        for c in range(3):
            se = within(z[rows, c] ** 2, 1.0, f"first-step variance, alt {alts[g * 20000]} m, axis {c}")
            assert se < 0.015


# --------------------------------------------------------------------------- Dryden: correlation


def test_dryden_autocorrelation_matches_analytic_forms():
    """u: exp(-xi / L_u); v, w: (1 - xi / 2L) exp(-xi / L), xi = V tau.

    Mean wind 12 m/s towards the east and the vehicle flying west at 12 m/s:
    V = 24 m/s, u axis east, v axis south (north component = -v), w down. The
    u and v forms differ by a factor 2 at one correlation length, so this
    also checks which world axis carries which channel.
    """
    b, n, dt, alt = 2000, 2000, 0.01, 5.0
    mean = np.array([0.0, 12.0, 0.0])
    pos, vel = batch(b, alt, (0.0, -12.0, 0.0))
    airspeed = 24.0
    lu, lv, lw = (float(x) for x in mil_lengths(alt))
    su, sv, sw = (float(x) for x in mil_sigmas(alt, W20_MODERATE))
    model = DrydenTurbulence("moderate", mean_wind=mean)
    model.reset(b, np.random.default_rng(3))
    out = np.empty((n, b, 3), dtype=np.float32)
    for k in range(n):
        out[k] = model.step(dt, pos, vel) - mean
    channels = {  # name: (series (n, b), sigma, L, form)
        "u (east)": (out[:, :, 1], su, lu, r_first),
        "v (south)": (-out[:, :, 0], sv, lv, r_second),
        "w (down)": (out[:, :, 2], sw, lw, r_second),
    }
    for name, (z, sigma, length, form) in channels.items():
        z = z.astype(np.float64) / sigma
        t_corr = length / airspeed
        for frac in (0.25, 0.5, 1.0, 2.0):
            lag = max(1, round(frac * t_corr / dt))
            per_env = np.mean(z[:-lag] * z[lag:], axis=0)
            target = float(form(airspeed * lag * dt, length))
            se = within(per_env, target, f"R_{name}(lag {lag * dt:.2f} s)/sigma^2")
            assert se < 0.03


@pytest.mark.parametrize("dt", [1e-3, 0.5])
def test_dryden_one_step_statistics_are_exact(dt):
    """E[(z[k+1] - z[k])^2] = 2 sigma^2 (1 - R(V dt) / sigma^2) and Var z = sigma^2.

    dt = 1 ms, hovering at 100 m in still air: V = min_airspeed = 1 m/s and
    theta = V dt / L ~ 4e-6 (u) to 1e-5 (w), the regime where the process
    noise of the second-order filter is ~theta^3 and a naive closed form loses
    it to cancellation. dt = 0.5 s at 20 m/s airspeed and 5 m: theta ~ 0.3
    (u) to 2 (w), far outside any small-step approximation.
    """
    if dt < 0.01:
        alt, vel, n_steps = 100.0, (0.0, 0.0, 0.0), 200
    else:
        alt, vel, n_steps = 5.0, (20.0, 0.0, 0.0), 40
    airspeed = float(np.linalg.norm(vel)) or 1.0
    b = 4000
    pos, v = batch(b, alt, vel)
    model = DrydenTurbulence("severe", min_airspeed=1.0)
    model.reset(b, np.random.default_rng(4))
    sig = np.array([float(s) for s in mil_sigmas(alt, 45.0 * KT)])
    z = np.stack([model.step(dt, pos, v) / sig for _ in range(n_steps)])  # (n, b, 3)
    lengths = [float(x) for x in mil_lengths(alt)]
    forms = (r_first, r_second, r_second)
    for c in range(3):
        rho = float(forms[c](airspeed * dt, lengths[c]))
        inc = np.mean((z[1:, :, c] - z[:-1, :, c]) ** 2, axis=0) / (2.0 * (1.0 - rho))
        se = within(inc, 1.0, f"increment variance ratio, axis {c}, dt {dt}")
        assert se < 0.02
        se = within(np.mean(z[:, :, c] ** 2, axis=0), 1.0, f"variance ratio, axis {c}, dt {dt}")
        assert se < 0.06


def test_dryden_zero_w20_gives_exactly_the_mean_wind():
    model = DrydenTurbulence(0.0, mean_wind=(1.0, 2.0, 3.0))
    model.reset(5, np.random.default_rng(0))
    pos, vel = batch(5, 10.0)
    for _ in range(3):
        np.testing.assert_array_equal(model.step(0.01, pos, vel), np.tile([1.0, 2.0, 3.0], (5, 1)))


# --------------------------------------------------------------------------- seeding


def _models():
    return {
        "dryden": lambda: DrydenTurbulence("light", mean_wind=(2.0, 1.0, 0.0)),
        "constant_random": lambda: ConstantWind(speed=4.0, random_direction=True),
        "gust_random": lambda: OneCosineGust((3.0, 0.0, 1.0), length=2.0, start_time=0.2, randomize=True),
        "severe": lambda: make_wind("severe"),
        "heading": lambda: RandomHeading(DrydenTurbulence("light", mean_wind=(5.0, 0.0, 0.0))),
        "ramp": lambda: WindRamp(make_wind("moderate"), 0.3),
        "scale": lambda: WindScale(make_wind("moderate"), 0.5, 1.5),
    }


def _run(model, seed, n=30, b=16, dt=0.02, reset_at=None, reset_idx=None, reset_seed=99):
    pos, vel = batch(b, 10.0, (1.0, 0.5, 0.0))
    rng = np.random.default_rng(seed)
    model.reset(b, rng)
    outs = []
    for k in range(n):
        if k == reset_at:
            model.reset_envs(reset_idx, np.random.default_rng(reset_seed))
        outs.append(model.step(dt, pos, vel))
    return np.stack(outs)


@pytest.mark.parametrize("name", list(_models()))
def test_same_seed_same_output_different_seed_differs(name):
    make = _models()[name]
    a, b, c = _run(make(), 7), _run(make(), 7), _run(make(), 8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("name", list(_models()))
def test_reset_envs_changes_only_the_selected_envs(name):
    make = _models()[name]
    idx = np.array([2, 5, 11])
    base = _run(make(), 7)
    part = _run(make(), 7, reset_at=10, reset_idx=idx)
    others = np.setdiff1d(np.arange(16), idx)
    np.testing.assert_array_equal(base[:, others], part[:, others])
    np.testing.assert_array_equal(base[:10], part[:10])
    assert not np.array_equal(base[10:, idx], part[10:, idx])
    # The same with a boolean mask and with the SAME generator as reset used
    # afterwards: other envs are still untouched.
    mask = np.zeros(16, dtype=bool)
    mask[idx] = True
    part_mask = _run(make(), 7, reset_at=10, reset_idx=mask)
    np.testing.assert_array_equal(part, part_mask)


def test_reset_envs_draws_from_the_stationary_distribution():
    b = 40000
    model = DrydenTurbulence("moderate")
    pos, vel = batch(b, 30.0, (10.0, 0.0, 0.0))
    model.reset(b, np.random.default_rng(5))
    for _ in range(20):
        model.step(0.05, pos, vel)
    model.reset_envs(np.arange(0, b, 2), np.random.default_rng(6))
    z = model.step(0.05, pos, vel)[::2] / np.array([float(s) for s in mil_sigmas(30.0, W20_MODERATE)])
    for c in range(3):
        within(z[:, c] ** 2, 1.0, f"variance after reset_envs, axis {c}")


# --------------------------------------------------------------------------- gust


def test_one_cosine_gust_shape():
    """Zero before the start, V_m / 2 at x = d_m / 2, V_m from x = d_m on (MIL-F-8785C)."""
    amp = np.array([2.0, -4.0, 1.0])
    d_m, t0, dt = 8.0, 0.5, 0.01
    b = 3
    # env 0 hovers in still air (airspeed floored at 1 m/s), env 1 flies at 5 m/s,
    # env 2 flies with the mean wind (airspeed 0 -> floored at 1 m/s).
    vel = np.array([[0.0, 0.0, 0.0], [3.0, 4.0, 0.0], [6.0, 0.0, 0.0]])
    speed = np.array([1.0, 5.0, 1.0])
    gust = OneCosineGust(amp, length=d_m, start_time=t0, mean_wind=None, min_airspeed=1.0)
    gust2 = OneCosineGust(amp, length=d_m, start_time=t0, mean_wind=(6.0, 0.0, 0.0))
    gust.reset(b, np.random.default_rng(0))
    gust2.reset(b, np.random.default_rng(0))
    pos = np.zeros((b, 3))
    for k in range(1000):
        t = k * dt
        w = gust.step(dt, pos, vel)
        w2 = gust2.step(dt, pos, vel)
        x = np.maximum(t - t0, 0.0) * speed
        frac = np.where(x >= d_m, 1.0, 0.5 * (1.0 - np.cos(np.pi * x / d_m)))
        np.testing.assert_allclose(w[:2], frac[:2, None] * amp, atol=1e-9)
        np.testing.assert_allclose(w2[2], frac[2] * amp, atol=1e-9)
        if t < t0 - 1e-9:
            assert np.all(w == 0.0)
        if abs(t - (t0 + d_m / 2.0)) < 1e-9:  # env 0 at x = d_m / 2
            np.testing.assert_allclose(w[0], amp / 2.0, atol=1e-9)
        if t >= t0 + d_m:
            np.testing.assert_allclose(w[0], amp, atol=1e-12)
    np.testing.assert_allclose(gust.distance[:2], (1000 * dt - t0) * speed[:2], rtol=1e-9)
    np.testing.assert_allclose(gust.distance[2], (1000 * dt - t0) * 6.0, rtol=1e-9)  # ground speed
    np.testing.assert_allclose(gust2.distance[2], (1000 * dt - t0) * 1.0, rtol=1e-9)  # floored


def test_gust_start_inside_a_step_counts_only_the_rest_of_the_step():
    gust = OneCosineGust((1.0, 0.0, 0.0), length=4.0, start_time=0.25)
    gust.reset(1, np.random.default_rng(0))
    pos, vel = batch(1, 0.0, (2.0, 0.0, 0.0))
    gust.step(0.1, pos, vel)  # [0, 0.1)
    gust.step(0.1, pos, vel)  # [0.1, 0.2)
    gust.step(0.1, pos, vel)  # [0.2, 0.3): 0.05 s after the start at 2 m/s
    assert gust.distance[0] == pytest.approx(0.1)


def test_randomized_gust_draws_start_and_direction_per_env():
    b = 5000
    gust = OneCosineGust((3.0, 4.0, -1.0), length=1.0, start_time=2.0, randomize=True)
    gust.reset(b, np.random.default_rng(0))
    t0, amp = gust.start_times, gust.amplitudes
    assert np.all((t0 >= 0.0) & (t0 < 2.0)) and np.std(t0) > 0.4
    np.testing.assert_allclose(np.hypot(amp[:, 0], amp[:, 1]), 5.0)
    np.testing.assert_array_equal(amp[:, 2], -1.0)
    # Uniform heading: the mean unit vector is ~0 (its length ~ 1 / sqrt(b)).
    assert np.hypot(amp[:, 0].mean(), amp[:, 1].mean()) / 5.0 < 5.0 / math.sqrt(b)
    # Fully developed after start + d_m / min_airspeed.
    pos, vel = batch(b)
    for _ in range(350):
        w = gust.step(0.01, pos, vel)
    np.testing.assert_allclose(w, amp, atol=1e-12)
    gust.reset_envs([0, 1], np.random.default_rng(1))
    np.testing.assert_array_equal(gust.time[:2], 0.0)
    np.testing.assert_array_equal(gust.distance[:2], 0.0)


# --------------------------------------------------------------------------- constant, sum, make_wind


def test_constant_and_no_wind():
    b = 4
    pos, vel = batch(b)
    c = ConstantWind((1.0, -2.0, 0.5))
    c.reset(b, np.random.default_rng(0))
    w = c.step(0.1, pos, vel)
    np.testing.assert_array_equal(w, np.tile([1.0, -2.0, 0.5], (b, 1)))
    w[:] = 0.0  # the output is a new array: changing it changes nothing inside
    np.testing.assert_array_equal(c.step(0.1, pos, vel)[0], [1.0, -2.0, 0.5])
    assert c.step(0.1, pos, vel).dtype == np.float64
    # direction_deg is where the wind blows FROM (meteorological): an east wind blows west.
    east = ConstantWind(speed=5.0, direction_deg=90.0)
    east.reset(b, np.random.default_rng(0))
    np.testing.assert_allclose(east.step(0.1, pos, vel), np.tile([0.0, -5.0, 0.0], (b, 1)), atol=1e-12)
    n = NoWind()
    n.reset(b, np.random.default_rng(0))
    np.testing.assert_array_equal(n.step(0.1, pos, vel), np.zeros((b, 3)))


def test_constant_random_direction_keeps_speed_and_spreads_directions():
    b = 5000
    c = ConstantWind((3.0, 4.0, 1.0), random_direction=True)
    c.reset(b, np.random.default_rng(0))
    w = c.step(0.1, *batch(b))
    np.testing.assert_allclose(np.hypot(w[:, 0], w[:, 1]), 5.0)
    np.testing.assert_array_equal(w[:, 2], 1.0)
    assert np.hypot(w[:, 0].mean(), w[:, 1].mean()) / 5.0 < 5.0 / math.sqrt(b)
    np.testing.assert_array_equal(c.step(0.1, *batch(b)), w)  # constant in time


def test_sum_is_the_sum_of_its_parts():
    b, dt = 8, 0.02
    pos, vel = batch(b, 20.0, (2.0, 0.0, 0.0))

    def parts():
        return (
            ConstantWind((1.0, 2.0, 0.0)),
            DrydenTurbulence("light"),
            OneCosineGust((0.0, 3.0, 0.0), length=1.0, start_time=0.1, randomize=True),
        )

    total = WindSum(parts())
    a = parts()
    total.reset(b, np.random.default_rng(3))
    rng = np.random.default_rng(3)  # the sum resets its parts in order with one generator
    for m in a:
        m.reset(b, rng)
    for _ in range(20):
        np.testing.assert_allclose(total.step(dt, pos, vel), sum(m.step(dt, pos, vel) for m in a), atol=1e-12)
    # + builds a flat sum; builtin sum() works too.
    x, y, z = NoWind(), ConstantWind((1.0, 0.0, 0.0)), ConstantWind((0.0, 1.0, 0.0))
    assert isinstance(x + y, WindSum) and len(((x + y) + z).models) == 3
    s = sum([x, y, z])
    s.reset(2, np.random.default_rng(0))
    np.testing.assert_array_equal(s.step(0.1, *batch(2)), [[1.0, 1.0, 0.0]] * 2)
    with pytest.raises(ValueError, match="same WindModel"):
        y + y
    with pytest.raises(TypeError):
        y + 1.0


def test_make_wind():
    assert isinstance(make_wind(None), NoWind) and isinstance(make_wind("none"), NoWind)
    model = DrydenTurbulence()
    assert make_wind(model) is model
    b = 2000
    c = make_wind(3.5)
    c.reset(b, np.random.default_rng(0))
    w = c.step(0.1, *batch(b))
    np.testing.assert_allclose(np.linalg.norm(w, axis=1), 3.5)
    assert np.std(np.arctan2(w[:, 1], w[:, 0])) > 1.5  # random directions
    for s in ("light", "moderate", "severe"):
        assert isinstance(make_wind(s), WindModel)


def test_severity_composites_scale_with_severity():
    """Mean wind, turbulence and gust all grow with severity; directions are random per env."""
    b, dt, n = 2000, 0.05, 300
    pos, vel = batch(b, 20.0)
    stats = []
    for s in ("light", "moderate", "severe"):
        model = make_wind(s)
        model.reset(b, np.random.default_rng(0))
        w = np.stack([model.step(dt, pos, vel) for _ in range(n)])  # (n, b, 3), 15 s
        mean_h = w[:, :, :2].mean(axis=0)
        stats.append((np.linalg.norm(mean_h, axis=1).mean(), w[:, :, 2].std()))
        heading = np.arctan2(mean_h[:, 1], mean_h[:, 0])
        assert np.hypot(np.cos(heading).mean(), np.sin(heading).mean()) < 0.1
    speeds, sig_w = zip(*stats)
    assert speeds[0] < speeds[1] < speeds[2] and sig_w[0] < sig_w[1] < sig_w[2]
    # wind_from_severity spans the same range continuously: 0 is still air.
    zero = wind_from_severity(0.0)
    zero.reset(3, np.random.default_rng(0))
    np.testing.assert_array_equal(zero.step(dt, *batch(3, 20.0)), 0.0)


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "build, exc, match",
    [
        (lambda: OneCosineGust((1.0, 0.0, 0.0), length=-1.0), ValueError, "length"),
        (lambda: OneCosineGust((1.0, 0.0, 0.0), length=0.0), ValueError, "length"),
        (lambda: OneCosineGust((1.0, 0.0), length=1.0), ValueError, "amplitude"),
        (lambda: OneCosineGust((1.0, 0.0, 0.0), length=1.0, start_time=-1.0), ValueError, "start_time"),
        (lambda: OneCosineGust((1.0, 0.0, 0.0), length=1.0, min_airspeed=0.0), ValueError, "min_airspeed"),
        (lambda: OneCosineGust((1.0, 0.0, 0.0), length=float("nan")), ValueError, "length"),
        (lambda: DrydenTurbulence("extreme"), ValueError, "severity.*light"),
        (lambda: DrydenTurbulence(-3.0), ValueError, "severity"),
        (lambda: DrydenTurbulence(None), TypeError, "severity"),
        (lambda: DrydenTurbulence(mean_wind=(1.0, 2.0)), ValueError, "mean_wind"),
        (lambda: DrydenTurbulence(mean_wind=(1.0, float("nan"), 0.0)), ValueError, "mean_wind"),
        (lambda: DrydenTurbulence(min_airspeed=-1.0), ValueError, "min_airspeed"),
        (lambda: ConstantWind(), ValueError, "velocity"),
        (lambda: ConstantWind((1.0, 2.0)), ValueError, "velocity"),
        (lambda: ConstantWind((float("inf"), 0.0, 0.0)), ValueError, "velocity"),
        (lambda: ConstantWind(speed=-1.0), ValueError, "speed"),
        (lambda: ConstantWind(speed=1.0, direction_deg=10.0, random_direction=True), ValueError, "direction_deg"),
        (lambda: ConstantWind((1.0, 0.0, 0.0), speed=1.0), ValueError, "velocity"),
        (lambda: WindSum([]), ValueError, "models"),
        (lambda: WindSum([1.0]), TypeError, "models"),
        (lambda: RandomHeading("light"), TypeError, "model"),
        (lambda: make_wind("gale"), ValueError, "'light', 'moderate', 'severe'"),
        (lambda: make_wind(-2.0), ValueError, "speed"),
        (lambda: make_wind([1.0]), TypeError, "wind"),
        (lambda: wind_from_severity(1.5), ValueError, r"severity.*\[0, 1\]"),
        # Speeds beyond MAX_WIND_SPEED (40 m/s) are taken as mistakes.
        (lambda: make_wind(41.0), ValueError, r"wind speed must be finite and in \[0, 40\]"),
        (lambda: ConstantWind(speed=100.0), ValueError, r"speed must be finite and in \[0, 40\]"),
        (lambda: ConstantWind((30.0, 30.0, 0.0)), ValueError, r"velocity must have a magnitude in \[0, 40\]"),
        (lambda: DrydenTurbulence(100.0), ValueError, r"severity \(W20\) must be finite and in \[0, 40\]"),
        (lambda: DrydenTurbulence(mean_wind=(0.0, 50.0, 0.0)), ValueError, "mean_wind must have a magnitude"),
        (lambda: DrydenTurbulence(min_airspeed=1e3), ValueError, "min_airspeed"),
        (lambda: OneCosineGust((0.0, 0.0, 45.0), length=1.0), ValueError, "amplitude must have a magnitude"),
        (lambda: OneCosineGust((1.0, 0.0, 0.0), length=1e6), ValueError, "length"),
        (lambda: OneCosineGust((1.0, 0.0, 0.0), length=1.0, mean_wind=(41.0, 0.0, 0.0)), ValueError, "mean_wind"),
    ],
)
def test_constructor_validation(build, exc, match):
    with pytest.raises(exc, match=match):
        build()


@pytest.mark.parametrize("name", list(_models()) + ["no_wind", "constant"])
def test_call_validation(name):
    make = {**_models(), "no_wind": NoWind, "constant": lambda: ConstantWind((1.0, 0.0, 0.0))}[name]
    model = make()
    pos, vel = batch(4)
    with pytest.raises(WindNotResetError, match="before reset"):
        model.step(0.01, pos, vel)
    with pytest.raises(ValueError, match="before reset"):  # also a ValueError
        model.reset_envs([0], np.random.default_rng(0))
    with pytest.raises(ValueError, match="num_envs"):
        model.reset(0, np.random.default_rng(0))
    with pytest.raises(TypeError, match="num_envs"):
        model.reset(2.5, np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng"):
        model.reset(4, 42)
    model.reset(4, np.random.default_rng(0))
    for dt in (0.0, -0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="dt"):
            model.step(dt, pos, vel)
    with pytest.raises(TypeError, match="dt"):
        model.step("0.01", pos, vel)
    with pytest.raises(ValueError, match=r"position.*\(4, 3\)"):
        model.step(0.01, pos[:, :2], vel)
    with pytest.raises(ValueError, match=r"position.*\(4, 3\)"):
        model.step(0.01, pos[:3], vel)
    with pytest.raises(ValueError, match=r"velocity.*\(4, 3\)"):
        model.step(0.01, pos, vel[0])
    bad = vel.copy()
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"velocity.*NaN"):
        model.step(0.01, pos, bad)
    with pytest.raises(ValueError, match=r"indices.*\[0, 4\)"):
        model.reset_envs([4], np.random.default_rng(0))
    with pytest.raises(ValueError, match="indices"):
        model.reset_envs(np.ones(3, dtype=bool), np.random.default_rng(0))
    with pytest.raises(TypeError, match="indices"):
        model.reset_envs([0.5], np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng"):
        model.reset_envs([0], None)
    assert model.step(0.01, pos, vel).shape == (4, 3)


def test_one_wind_instance_configures_independent_envs():
    """A model given to two envs (of different sizes) is copied by each: neither env
    re-resets the other's wind, both behave as if built from fresh models, and the
    instance given stays as it was."""
    import gymnasium as gym

    import multirotor_gym  # noqa: F401

    def run(wind_a, wind_b):
        a = gym.make_vec("multirotor_gym/Hover-v0", num_envs=3, vectorization_mode="vector_entry_point", wind=wind_a)
        b = gym.make_vec("multirotor_gym/Hover-v0", num_envs=5, vectorization_mode="vector_entry_point", wind=wind_b)
        a.reset(seed=1)
        b.reset(seed=2)
        out_a, out_b = [], []
        for _ in range(40):  # interleaved, as two envs of one program would be
            out_a.append(a.step(np.zeros((3, 4), dtype=np.float32))[0])
            out_b.append(b.step(np.zeros((5, 4), dtype=np.float32))[0])
            out_a[-1] = np.concatenate([out_a[-1].ravel(), a.unwrapped.batch.sim.wind_world.ravel()])
            out_b[-1] = np.concatenate([out_b[-1].ravel(), b.unwrapped.batch.sim.wind_world.ravel()])
        assert a.unwrapped.batch.sim.wind is not b.unwrapped.batch.sim.wind
        return np.array(out_a), np.array(out_b)

    shared = wind_from_severity(1.0)
    a_shared, b_shared = run(shared, shared)
    a_fresh, b_fresh = run(wind_from_severity(1.0), wind_from_severity(1.0))
    np.testing.assert_array_equal(a_shared, a_fresh)
    np.testing.assert_array_equal(b_shared, b_fresh)
    assert np.abs(a_shared[:, -9:]).max() > 1.0  # the wind blew
    assert shared.num_envs is None  # the caller's instance was never reset


# --------------------------------------------------------------------------- ramp


def test_ramp_is_the_one_cosine_of_time_times_the_inner_wind_then_the_inner_wind():
    dt, seconds, n = 0.02, 0.5, 40
    ramped = _run(WindRamp(make_wind("severe"), seconds), 3, n=n, dt=dt)
    inner = _run(make_wind("severe"), 3, n=n, dt=dt)  # the same seed: the same realisation underneath
    t = dt * np.arange(n)  # the wind of step k is the wind at the start of its interval
    s = np.where(t < seconds, (1.0 - np.cos(np.pi * t / seconds)) / 2.0, 1.0)
    np.testing.assert_allclose(ramped, inner * s[:, None, None], rtol=1e-12, atol=0.0)
    assert np.all(ramped[0] == 0.0) and np.array_equal(ramped[t >= seconds], inner[t >= seconds])


def test_ramp_restarts_only_for_the_envs_that_reset():
    dt, n, idx = 0.02, 40, np.array([1, 4])
    part = _run(WindRamp(ConstantWind((5.0, 0.0, 0.0)), 0.2), 0, n=n, dt=dt, reset_at=30, reset_idx=idx)
    others = np.setdiff1d(np.arange(16), idx)
    np.testing.assert_array_equal(part[30:, others], 5.0 * np.array([1.0, 0.0, 0.0]) * np.ones((10, others.size, 3)))
    np.testing.assert_array_equal(part[30, idx], 0.0)  # back to calm at their reset
    np.testing.assert_allclose(part[35, idx, 0], 5.0 * (1.0 - np.cos(np.pi * 0.1 / 0.2)) / 2.0, rtol=1e-12)


def test_ramp_checks_its_arguments():
    with pytest.raises(ValueError, match=r"wind ramp seconds must be finite and in \[0, 60\]"):
        WindRamp(ConstantWind((1.0, 0.0, 0.0)), -1.0)
    with pytest.raises(TypeError, match="model must be a WindModel"):
        WindRamp("moderate", 1.0)


def test_wind_hover_ramps_its_wind_in_over_wind_ramp_s():
    import gymnasium as gym

    import multirotor_gym  # noqa: F401

    def winds(**kwargs):
        env = gym.make("multirotor_gym/WindHover-v0", **kwargs)
        env.reset(seed=5)
        out = []
        for _ in range(150):  # 1.5 s at 100 Hz, hovering commands
            env.step(np.zeros(env.action_space.shape, dtype=np.float32))
            out.append(env.unwrapped.batch.sim.wind_world[0].copy())
        env.close()
        return np.array(out)

    ramped, full = winds(), winds(wind_ramp_s=0.0)
    assert np.all(ramped[0] == 0.0) and np.linalg.norm(full[0]) > 1.0  # calm at release; the full wind is not
    t = 0.01 * np.arange(150)
    s = np.where(t < 1.0, (1.0 - np.cos(np.pi * t)) / 2.0, 1.0)
    # The inner wind depends on the vehicle's path (the Dryden filters run on airspeed), which
    # the ramp changes from the first step on: compare the first steps, where the paths still agree
    # to 1e-3 (the exact law is tested on a fixed path above).
    np.testing.assert_allclose(ramped[:5], full[:5] * s[:5, None], rtol=1e-3, atol=1e-9)
    assert np.linalg.norm(ramped[100:], axis=1).min() > 1.0  # full strength after the ramp


def test_scale_is_the_inner_wind_times_one_factor_per_env_drawn_in_its_range():
    scaled = _run(WindScale(make_wind("severe"), 0.5, 1.5), 3, n=40)
    inner = _run(make_wind("severe"), 3, n=40)  # drawn first from the same seed: the same realisation
    ratio = scaled[..., 0] / inner[..., 0]
    k = ratio[0]
    np.testing.assert_allclose(ratio, np.broadcast_to(k, ratio.shape), rtol=1e-12)  # constant in time
    np.testing.assert_allclose(scaled, inner * k[None, :, None], rtol=1e-12, atol=0.0)  # every axis alike
    assert np.all((k >= 0.5) & (k <= 1.5)) and k.std() > 0.1  # in range, and not one factor for all
    np.testing.assert_allclose(_run(WindScale(make_wind("severe"), 2.0, 2.0), 3), 2.0 * _run(make_wind("severe"), 3))


def test_scale_redraws_the_factor_only_for_the_envs_that_reset():
    model, idx = WindScale(ConstantWind((5.0, 0.0, 0.0)), 0.0, 1.0), np.array([1, 4])
    model.reset(16, np.random.default_rng(0))
    before = model.factor.copy()
    model.reset_envs(idx, np.random.default_rng(1))
    others = np.setdiff1d(np.arange(16), idx)
    np.testing.assert_array_equal(model.factor[others], before[others])
    assert not np.any(model.factor[idx] == before[idx])


def test_scale_checks_its_arguments():
    with pytest.raises(ValueError, match="low <= high"):
        WindScale(NoWind(), 1.5, 0.5)
    with pytest.raises(ValueError, match=r"wind scale high must be finite and in \[0, 3\]"):
        WindScale(NoWind(), 0.0, 4.0)
    with pytest.raises(TypeError, match="model must be a WindModel"):
        WindScale("moderate", 0.0, 1.0)


def test_wind_scale_option_scales_the_env_wind_and_needs_a_wind():
    import gymnasium as gym

    import multirotor_gym  # noqa: F401

    env = gym.make("multirotor_gym/WindHover-v0", wind_scale=0.0, wind_ramp_s=0.0)
    env.reset(seed=5)
    for _ in range(20):
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))
        assert np.all(env.unwrapped.batch.sim.wind_world == 0.0)
    env.close()
    with pytest.raises(ValueError, match=r"wind_scale 0\.5 needs a wind"):
        gym.make("multirotor_gym/Hover-v0", wind_scale=0.5)
    with pytest.raises(ValueError, match=r"wind_scale must be a number in \[0, 3\]"):
        gym.make("multirotor_gym/Hover-v0", wind="light", wind_scale=[0.0, 5.0])
