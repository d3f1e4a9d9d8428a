"""Truth models to identify against: a blade-element rotor with the implicit inflow of Eq. 10,
and Models 1-3 with known coefficients.

The paper identified Model 3 against a wind-tunnel database (Section IV) that we do not
have. `blade_element_wrench` is the stand-in: a higher-fidelity rotor than Model 1 built
from the same physics without Model 1's approximations.

* Blade loads are integrated numerically over span (Gauss-Legendre) and azimuth (uniform)
  for the rigid, linearly twisted blade of Assumption 2 (theta = theta_0 + theta_tw tau),
  with the element model that gives Eq. 8 (constant lift slope ``a`` and profile drag
  ``cd``, no radial-flow drag, no reverse-flow correction). ``small_angle=True`` keeps
  Eq. 8's small inflow angles exactly; ``small_angle=False`` uses the exact inflow angle
  phi = atan(U_P/U_T), lift normal and drag along the local flow (not in Eq. 8).
* Inflow: uniform per rotor, from the implicit momentum relation of Eq. 10,
  nu = nu0^2 / sqrt(v_x^2 + (nu + v_z)^2), solved numerically (safeguarded Newton) at each
  rotor's own hub velocity, with nu0 of Eq. 9 (``inflow="eq10"``). ``inflow="linear"``
  uses the plane of Eq. 11 instead (for checks against Model 1).
* Hub velocity: the full Eq. 26, v_i = v + omega x p_i (``hub="eq26"``, yaw rate and hub
  height included); ``hub="eq27"`` is Model 1's Assumption 7 approximation.
* Transmission: Eqs. 19-23 (forces summed, moments about the CG, M = sum M_i + p_i x F_i).
  Airframe off (as in the paper's study, Section IV) and no gyroscopic or spin-up terms
  (they involve J_z and dOmega/dt, which the identification treats as known): the result
  is the rotor aerodynamic wrench F_r, M_r of Eqs. 22-23 that `compact_regressors` models.

Frames: body FRD. Rotor i spins about sigma_i b3 (sigma = +1 clockwise seen from above,
errata note). A blade element at azimuth psi sits at r (cos psi, sin psi, 0) from the hub
and moves along t = sigma (-sin psi, cos psi, 0). U_T = Omega r + v_hub . t is the flow
against the blade's motion; U_P = nu - w_hub = nu + v_z the flow down through the disk
(Eq. 6: lambda = U_P / (Omega R)).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from multirotor_gym.physics._batch import as_float_array, flatten_batch
from multirotor_gym.physics.compact import compact_regressors
from multirotor_gym.physics.models import check_model, coefficient_mask
from multirotor_gym.vehicles.coefficients import RotorCoefficients
from multirotor_gym.vehicles.spec import VehicleSpec

INFLOW_MODELS = ("eq10", "linear")
HUB_MODELS = ("eq26", "eq27")

#: A truth: (v_air (..., 3), omega (..., 3), rotor_speed (..., N)) -> wrench (..., 6)
#: ordered (F_x, F_y, F_z, M_x, M_y, M_z), body axes, about the CG [N, N m].
Truth = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Blade:
    """Rigid, linearly twisted blade of Assumption 2 (SI units).

    Attributes:
        chord: constant chord c [m] (so cbar = c), > 0.
        lift_slope: lift-curve slope a [1/rad], > 0.
        theta_0: root pitch [rad]; theta_tw: linear twist, tip minus root [rad].
        cd: profile drag coefficient (constant; cbar_d of Eq. 8) [-], >= 0.
        n_blades: N_b, an integer >= 1.
    """

    chord: float
    lift_slope: float
    theta_0: float
    theta_tw: float
    cd: float
    n_blades: int = 2

    def __post_init__(self) -> None:
        for name in ("chord", "lift_slope"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"Blade.{name} must be finite and > 0, got {value}")
        if not (math.isfinite(self.cd) and self.cd >= 0):
            raise ValueError(f"Blade.cd must be finite and >= 0, got {self.cd}")
        for name in ("theta_0", "theta_tw"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"Blade.{name} must be finite, got {getattr(self, name)}")
        if isinstance(self.n_blades, bool) or not isinstance(self.n_blades, int) or self.n_blades < 1:
            raise ValueError(f"Blade.n_blades must be an integer >= 1, got {self.n_blades!r}")

    def c_sigma(self, radius: float) -> float:
        """C_sigma = N_b cbar a / (2 pi R) (Eq. 13)."""
        return self.n_blades * self.chord * self.lift_slope / (2.0 * math.pi * radius)

    def coefficients(self, radius: float, c_nux: float, c_nuz: float) -> RotorCoefficients:
        """The Model 1 coefficients this blade implies with the linear inflow slopes of Eq. 11
        (`RotorCoefficients.from_blade_geometry`, Eq. 13)."""
        return RotorCoefficients.from_blade_geometry(
            C_sigma=self.c_sigma(radius),
            theta_0=self.theta_0,
            theta_tw=self.theta_tw,
            C_nux=c_nux,
            C_nuz=c_nuz,
            cbar_d=self.cd,
            a=self.lift_slope,
        )


def paper_quad_blade() -> Blade:
    """A 14-inch two-blade rotor for the paper's quad (`presets.quad_x`) [L].

    Chord 25 mm, a = 5.7 /rad, cd = 0.011, twist -0.2 rad; root pitch 0.41 rad chosen so
    that Eq. 8 at rest with nu = nu0 = 5.30 m/s (Eq. 9 for 2.79 kg) hovers near the
    381.5 rad/s implied by Table 9 (errata note). These are estimates, not the paper's blade:
    the paper's rotor is known only through its identified coefficients.
    """
    return Blade(chord=0.025, lift_slope=5.7, theta_0=0.41, theta_tw=-0.2, cd=0.011, n_blades=2)


def solve_inflow_eq10(nu0, v_x, v_z, *, tol: float = 1e-12, max_iter: int = 60) -> np.ndarray:
    """Uniform induced inflow nu > 0 solving Eq. 10, nu = nu0^2 / sqrt(v_x^2 + (nu + v_z)^2).

    Solves g(nu) = nu sqrt(v_x^2 + (nu + v_z)^2) - nu0^2 = 0 by Newton's method safeguarded
    by bisection on the bracket [0, nu0 + max(0, -v_z)] (g < 0 at 0, g >= 0 at the top), all
    queries at once. In steep descent (v_z < -nu0, beyond the paper's domain, where the
    vortex ring state lies) several roots can exist; the one returned lies in the bracket.

    Args:
        nu0: hover inflow (Eq. 9) [m/s], > 0, broadcastable.
        v_x: rotor-plane airspeed (Eq. 4) [m/s], >= 0; v_z: rotor ascent speed [m/s].
    """
    nu0, v_x, v_z = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (nu0, v_x, v_z)))
    if np.any(~(nu0 > 0)):
        raise ValueError("nu0 must be > 0 (Eq. 9)")
    target = nu0**2
    lo = np.zeros_like(nu0)
    hi = nu0 + np.maximum(0.0, -v_z)
    nu = hi.copy()
    for _ in range(max_iter):
        s = np.sqrt(v_x**2 + (nu + v_z) ** 2)
        g = nu * s - target
        lo = np.where(g < 0, nu, lo)
        hi = np.where(g >= 0, nu, hi)
        dg = s + np.where(s > 0, nu * (nu + v_z) / np.where(s > 0, s, 1.0), 0.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = nu - g / dg
        ok = np.isfinite(newton) & (newton > lo) & (newton < hi)
        new = np.where(ok, newton, 0.5 * (lo + hi))
        if np.all(np.abs(new - nu) <= tol * np.maximum(1.0, nu0)):
            nu = new
            break
        nu = new
    return nu


def fit_linear_inflow(nu0: float, v_x, v_z) -> tuple[float, float]:
    """Least-squares slopes (C_nux, C_nuz) of the plane of Eq. 11, nu = nu0 - C_nux v_x - C_nuz v_z,
    through the Eq. 10 surface at the given points, intercept fixed at nu0 (Assumption 3)."""
    v_x = np.ravel(np.asarray(v_x, dtype=np.float64))
    v_z = np.ravel(np.asarray(v_z, dtype=np.float64))
    nu = solve_inflow_eq10(nu0, v_x, v_z)
    coef, *_ = np.linalg.lstsq(np.stack([-v_x, -v_z], axis=1), nu - nu0, rcond=None)
    return float(coef[0]), float(coef[1])


def hub_velocities(spec: VehicleSpec, v_air: np.ndarray, omega: np.ndarray, hub: str = "eq26") -> np.ndarray:
    """Body-axis air-relative velocity of every hub, shape (..., N, 3): Eq. 26
    (v + omega x p_i) or, with ``hub="eq27"``, Eq. 27 (yaw rate and hub height dropped)."""
    if hub not in HUB_MODELS:
        raise ValueError(f"hub must be one of {list(HUB_MODELS)}, got {hub!r}")
    pos = spec.rotor_positions
    if hub == "eq27":
        pos = pos * np.array([1.0, 1.0, 0.0])
        omega = omega * np.array([1.0, 1.0, 0.0])
    return v_air[..., None, :] + np.cross(omega[..., None, :], pos)


def _rotor_loads(blade, radius, rho, v_hub, rotor_speed, sigma, nu, small_angle, span_nodes, azimuth):
    """Hub force and moment (body axes) of single rotors, flattened batch (B,)."""
    tau, w_tau = span_nodes
    r = radius * tau  # (n_r,)
    w_r = radius * w_tau
    cos_p, sin_p = np.cos(azimuth), np.sin(azimuth)  # (n_psi,)
    theta = blade.theta_0 + blade.theta_tw * tau  # (n_r,)
    u, v, w = (v_hub[:, k][:, None, None] for k in range(3))
    sg = sigma[:, None, None]
    omega_r = rotor_speed[:, None, None] * r[None, :, None]
    u_t = omega_r + sg * (-u * sin_p + v * cos_p)  # (B, n_r, n_psi)
    u_p = nu[:, None, None] - w
    q_c = 0.5 * rho * blade.chord
    a = blade.lift_slope
    th = theta[None, :, None]
    if small_angle:
        f_3 = -q_c * a * (th * u_t**2 - u_p * u_t)
        f_t = -q_c * a * (th * u_t * u_p - u_p**2) - q_c * blade.cd * u_t**2
    else:
        speed2 = u_t**2 + u_p**2
        speed = np.sqrt(speed2)
        with np.errstate(divide="ignore", invalid="ignore"):
            phi = np.where(u_t != 0, np.arctan(u_p / np.where(u_t != 0, u_t, 1.0)), 0.0)
        lift = q_c * a * (th - phi) * speed2
        drag = q_c * blade.cd * speed2
        inv = np.where(speed > 0, 1.0 / np.where(speed > 0, speed, 1.0), 0.0)
        f_t = (-lift * u_p - drag * u_t) * inv
        f_3 = (-lift * u_t + drag * u_p) * inv
    weight = (blade.n_blades / azimuth.size) * w_r[None, :, None]
    ft_w = f_t * weight
    f3_w = f_3 * weight
    force = np.stack(
        [
            sigma * np.einsum("brp,p->b", ft_w, -sin_p),
            sigma * np.einsum("brp,p->b", ft_w, cos_p),
            f3_w.sum(axis=(1, 2)),
        ],
        axis=-1,
    )
    rf3 = f3_w * r[None, :, None]
    moment = np.stack(
        [
            np.einsum("brp,p->b", rf3, sin_p),
            np.einsum("brp,p->b", rf3, -cos_p),
            sigma * (ft_w * r[None, :, None]).sum(axis=(1, 2)),
        ],
        axis=-1,
    )
    return force, moment


def blade_element_wrench(
    spec: VehicleSpec,
    blade: Blade,
    v_air,
    omega,
    rotor_speed,
    *,
    inflow: str = "eq10",
    c_nux: float | None = None,
    c_nuz: float | None = None,
    hub: str = "eq26",
    small_angle: bool = True,
    n_span: int = 12,
    n_azimuth: int = 24,
    chunk: int = 4096,
    return_inflow: bool = False,
):
    """Rotor aerodynamic wrench of the whole vehicle by blade-element integration (see module doc).

    Args:
        spec: the vehicle (layout, R, rho, and nu0 of Eq. 9 from its mass; its coefficients
            are not used).
        blade: the blade geometry.
        v_air: (..., 3) body-axis air-relative CG velocity [m/s]; omega: (..., 3) body rates
            [rad/s]; rotor_speed: (..., N) Omega_i >= 0 [rad/s]. Leading axes broadcast.
        inflow: "eq10" (implicit, solved per rotor) or "linear" (Eq. 11 with ``c_nux``, ``c_nuz``).
        hub: "eq26" (exact hub velocity) or "eq27" (Assumption 7).
        small_angle: Eq. 8's small inflow angles (True) or the exact inflow angle (False).
        n_span, n_azimuth: quadrature nodes; the defaults integrate the small-angle loads
            exactly (polynomials of degree <= 5 in span, harmonics <= 4 in azimuth).
        chunk: queries evaluated at once (memory ~ chunk * N * n_span * n_azimuth * 8 bytes * 10).
        return_inflow: also return the per-rotor inflow nu, shape (..., N).

    Returns:
        wrench (..., 6): (F_x, F_y, F_z, M_x, M_y, M_z) [N, N m], and nu if asked.
    """
    if inflow not in INFLOW_MODELS:
        raise ValueError(f"inflow must be one of {list(INFLOW_MODELS)}, got {inflow!r}")
    if inflow == "linear" and (c_nux is None or c_nuz is None):
        raise ValueError("inflow='linear' needs c_nux and c_nuz (Eq. 11)")
    n = spec.num_rotors
    arrays = {
        "v_air": as_float_array("v_air", v_air, 3),
        "omega": as_float_array("omega", omega, 3),
        "rotor_speed": as_float_array("rotor_speed", rotor_speed, n),
    }
    if np.any(arrays["rotor_speed"] < 0):
        raise ValueError("rotor_speed must be >= 0 [rad/s] (Model validity: Omega_i > 0)")
    batch, (va, om, omr) = flatten_batch(arrays)
    size = va.shape[0]
    nodes, weights = np.polynomial.legendre.leggauss(n_span)
    span = (0.5 * (nodes + 1.0), 0.5 * weights)
    azimuth = 2.0 * math.pi * np.arange(n_azimuth) / n_azimuth
    nu0 = spec.nu0
    pos = spec.rotor_positions
    sigma_all = spec.spin_directions
    out = np.empty((size, 6))
    nu_out = np.empty((size, n))
    per = max(1, chunk // n)
    for start in range(0, size, per):
        sl = slice(start, min(size, start + per))
        b = sl.stop - sl.start
        vh = hub_velocities(spec, va[sl], om[sl], hub)  # (b, N, 3)
        v_x = np.hypot(vh[..., 0], vh[..., 1])
        v_z = -vh[..., 2]
        # Eq. 10 solved per rotor, or the plane of Eq. 11.
        nu = solve_inflow_eq10(nu0, v_x, v_z) if inflow == "eq10" else nu0 - c_nux * v_x - c_nuz * v_z
        nu_out[sl] = nu
        f, m = _rotor_loads(
            blade,
            spec.rotor_radius,
            spec.air_density,
            vh.reshape(b * n, 3),
            omr[sl].reshape(b * n),
            np.broadcast_to(sigma_all, (b, n)).reshape(b * n),
            nu.reshape(b * n),
            small_angle,
            span,
            azimuth,
        )
        f = f.reshape(b, n, 3)
        m = m.reshape(b, n, 3) + np.cross(pos, f)  # Eq. 23: M_r,i + p_i x F_r,i
        out[sl, :3] = f.sum(axis=1)
        out[sl, 3:] = m.sum(axis=1)
    wrench = out.reshape(batch + (6,))
    if return_inflow:
        return wrench, nu_out.reshape(batch + (n,))
    return wrench


def blade_element_truth(spec: VehicleSpec, blade: Blade | None = None, **options) -> Truth:
    """`blade_element_wrench` bound to a vehicle and blade (default `paper_quad_blade`) as a `Truth`."""
    blade = paper_quad_blade() if blade is None else blade

    def truth(v_air, omega, rotor_speed):
        return blade_element_wrench(spec, blade, v_air, omega, rotor_speed, **options)

    return truth


def model_truth(spec: VehicleSpec, model: str = "model3", coefficients: RotorCoefficients | None = None) -> Truth:
    """Model 1, 2 or 3 with known coefficients (``spec``'s unless given) as a `Truth`: the rotor
    aerodynamic part H theta of Eq. 31 / 37 (airframe and J_z terms off), for recovery tests."""
    check_model(model)
    theta = (spec.coefficients if coefficients is None else coefficients).to_array() * coefficient_mask(model)

    def truth(v_air, omega, rotor_speed):
        return compact_regressors(spec, v_air, omega, rotor_speed) @ theta

    return truth


__all__ = [
    "HUB_MODELS",
    "INFLOW_MODELS",
    "Blade",
    "Truth",
    "blade_element_truth",
    "blade_element_wrench",
    "fit_linear_inflow",
    "hub_velocities",
    "model_truth",
    "paper_quad_blade",
    "solve_inflow_eq10",
]
