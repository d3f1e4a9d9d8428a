"""Compiled (numba) kernels: per-rotor aerodynamics, motors, rigid body, RK4.

These are the simulator's hot path. Each function works on one vehicle with
scalar arithmetic (no temporaries); the ``*_batch`` drivers loop over a batch
with ``prange``. The public, documented entry points with leading batch axes are
in `multirotor_gym.physics.rotor` and `multirotor_gym.physics.dynamics`.

State row layout (see `multirotor_gym.physics.state`):
    [x, y, z (NED, m), u, v, w (body FRD, m/s), qw, qx, qy, qz (body->world),
     p, q, r (body, rad/s), Omega_1..Omega_N (rad/s, >= 0)]

Why numba: the physics targets (2e6 RK4 steps/s at batch 4096, < 20 us per
single-vehicle step) are out of reach for numpy, whose per-call overhead alone
is about 1 us per array operation (scripts/bench_physics.py measures both).
"""

from __future__ import annotations

import math

import numba as nb

from multirotor_gym.threads import apply_early_defaults

# Before any parallel kernel exists: numba's threading layer (workqueue unless the
# user chose one) and passive OpenMP waiting where no OpenMP runtime is loaded yet
# (`multirotor_gym.threads` has the measurements behind both).
apply_early_defaults()

from multirotor_gym.physics.params import COEF_INDEX as _CI
from multirotor_gym.physics.params import (
    DRAG_AREA,
    GRAVITY,
    INERTIA,
    INV_INERTIA,
    JZ,
    KT,
    KV,
    MASS,
    NU0,
    RADIUS,
    RATE_DAMPING,
    RHO,
    RM,
    ROTORS,
    VMAX,
    VMIN,
    refresh_stale_kernels,
)
from multirotor_gym.physics.state import N_BODY  # state entries before the rotor speeds

# Fast-math without the no-NaN/no-inf assumptions: a diverging state must still
# come back as NaN/inf so that callers can detect it. Without "reassoc" too: with
# it, the code compiled in a process and the same code loaded from numba's cache
# round differently (1e-13 after one step), so a run's first (compiling) repeat
# would not repeat it bit for bit. Leaving it out cost no measurable speed.
_FASTMATH = {"nsz", "arcp", "contract", "afn"}
_JIT = dict(cache=True, nogil=True, error_model="numpy", fastmath=_FASTMATH)

# Coefficient indices as plain module constants (numba freezes globals).
CHmux, CHmu0mux, CHmux2, CHmuxmuz = _CI["CHmux"], _CI["CHmu0mux"], _CI["CHmux2"], _CI["CHmuxmuz"]
CT0, CTmu0, CTmux, CTmux2, CTmuz = _CI["CT0"], _CI["CTmu0"], _CI["CTmux"], _CI["CTmux2"], _CI["CTmuz"]
CRmux, CRmu0mux, CRmux2, CRmuxmuz = _CI["CRmux"], _CI["CRmu0mux"], _CI["CRmux2"], _CI["CRmuxmuz"]
CQ0, CQmu0, CQmux, CQmuz = _CI["CQ0"], _CI["CQmu0"], _CI["CQmux"], _CI["CQmuz"]
CQmu02, CQmux2, CQmuz2 = _CI["CQmu02"], _CI["CQmux2"], _CI["CQmuz2"]
CQmu0mux, CQmu0muz, CQmuxmuz = _CI["CQmu0mux"], _CI["CQmu0muz"], _CI["CQmuxmuz"]


#: The parameter-row offsets the kernels read (numba freezes them at compile time).
STAMP = (
    MASS,
    GRAVITY,
    RHO,
    RADIUS,
    NU0,
    KV,
    KT,
    RM,
    JZ,
    VMIN,
    VMAX,
    INERTIA,
    INV_INERTIA,
    DRAG_AREA,
    RATE_DAMPING,
    ROTORS,
    *_CI.values(),
)


@nb.njit(cache=True)
def compiled_stamp():
    """The parameter-row offsets this module's kernels were compiled with."""
    return STAMP


@nb.njit(**_JIT)
def rotor_aero(prm, n, u, v, w, p, q, omega_r, torque_out):
    """Sum of rotor aerodynamic loads on the airframe, rotor by rotor.

    Each rotor sees its hub velocity of Eq. 27 (Assumption 7): (u, v, w + p y_i - q x_i).
    Its loads are Eq. 15 (with errata 2: +CQmux2 v_x^2 in 15f), transmitted by
    Eq. 19 (M_r,i = -sigma_i [L_r, M_r, N_r]) and Eq. 23 (plus p_i x F_r,i).
    Writes the aerodynamic torque about each rotor's own spin direction,
    Q_i = -N_r,i (Eq. 14), into ``torque_out`` (negative: it brakes the rotor).
    Returns (Fx, Fy, Fz, Mx, My, Mz) of Eqs. 22-23, body axes, without the
    airframe and J_z terms.
    """
    rho = prm[RHO]
    R = prm[RADIUS]
    nu0 = prm[NU0]
    k2 = rho * math.pi * R * R
    k3 = k2 * R
    vx = math.sqrt(u * u + v * v)  # Eq. 4, same for every hub under Assumption 7
    # Rotor-independent parts of Eq. 15.
    h_const = -prm[CHmu0mux] * nu0 + prm[CHmux2] * vx
    z_lin = prm[CTmu0] * R * nu0 - prm[CTmux] * R * vx
    z_const = -prm[CTmux2] * vx * vx
    r_const = prm[CRmu0mux] * nu0 - prm[CRmux2] * vx
    n_lin = prm[CQmu0] * R * nu0 - prm[CQmux] * R * vx
    n_const = -prm[CQmu02] * nu0 * nu0 + prm[CQmux2] * vx * vx + prm[CQmu0mux] * nu0 * vx
    fx = 0.0
    fy = 0.0
    fz = 0.0
    mx = 0.0
    my = 0.0
    mz = 0.0
    for i in range(n):
        xi = prm[ROTORS + i]
        yi = prm[ROTORS + n + i]
        zi = prm[ROTORS + 2 * n + i]
        sg = prm[ROTORS + 3 * n + i]
        om = omega_r[i]
        wi = w + p * yi - q * xi  # Eq. 27
        hub = -prm[CHmux] * R * om + h_const - prm[CHmuxmuz] * wi
        X = k2 * u * hub  # Eq. 15a
        Y = k2 * v * hub  # Eq. 15b
        Z = k2 * (-prm[CT0] * R * R * om * om + z_lin * om + prm[CTmuz] * R * om * wi + z_const)  # 15c
        roll = -prm[CRmux] * R * om + r_const + prm[CRmuxmuz] * wi
        L = k3 * u * roll  # Eq. 15d
        M = k3 * v * roll  # Eq. 15e
        N = k3 * (
            prm[CQ0] * R * R * om * om
            + n_lin * om
            + prm[CQmuz] * R * om * wi
            + n_const
            - prm[CQmuz2] * wi * wi
            - prm[CQmu0muz] * nu0 * wi
            + prm[CQmuxmuz] * vx * wi
        )  # Eq. 15f with errata 2
        e = prm[ROTORS + 4 * n + i]  # ours: the rotor's effectiveness (1 healthy)
        X, Y, Z, L, M, N = e * X, e * Y, e * Z, e * L, e * M, e * N
        torque_out[i] = -N  # Eq. 14: N_r = -Q
        fx += X
        fy += Y
        fz += Z
        # Eq. 19 (rotor moment, sign by spin direction) + p_i x F_i (Eq. 23).
        mx += -sg * L + yi * Z - zi * Y
        my += -sg * M + zi * X - xi * Z
        mz += -sg * N + xi * Y - yi * X
    return fx, fy, fz, mx, my, mz


@nb.njit(**_JIT)
def rotor_reaction(prm, n, p, q, omega_r, omega_dot):
    """Gyroscopic and spin-up moment of the rotors on the airframe (Eq. 25):
    -J_z sum_i sigma_i [q Omega_i, -p Omega_i, dOmega_i/dt]."""
    jz = prm[JZ]
    h = 0.0
    hdot = 0.0
    for i in range(n):
        sg = prm[ROTORS + 3 * n + i]
        h += sg * omega_r[i]
        hdot += sg * omega_dot[i]
    return -jz * q * h, jz * p * h, -jz * hdot


@nb.njit(**_JIT)
def airframe(prm, u, v, w, p, q, r):
    """Airframe wrench (Assumption 5, our empirical model, see VehicleSpec):
    quadratic drag on body-axis airspeed and linear rate damping."""
    half_rho_V = 0.5 * prm[RHO] * math.sqrt(u * u + v * v + w * w)
    return (
        -half_rho_V * prm[DRAG_AREA] * u,
        -half_rho_V * prm[DRAG_AREA + 1] * v,
        -half_rho_V * prm[DRAG_AREA + 2] * w,
        -prm[RATE_DAMPING] * p,
        -prm[RATE_DAMPING + 1] * q,
        -prm[RATE_DAMPING + 2] * r,
    )


@nb.njit(inline="always", **_JIT)
def rotation(qw, qx, qy, qz):
    """Rotation matrix body -> world of a unit quaternion (qw, qx, qy, qz), row-major
    9-tuple: the compiled twin of `multirotor_gym.physics.state.quat_to_rotation`.
    Inlined into its callers (numba IR), so each compiles it with its own flags."""
    return (
        1.0 - 2.0 * (qy * qy + qz * qz),
        2.0 * (qx * qy - qw * qz),
        2.0 * (qx * qz + qw * qy),
        2.0 * (qx * qy + qw * qz),
        1.0 - 2.0 * (qx * qx + qz * qz),
        2.0 * (qy * qz - qw * qx),
        2.0 * (qx * qz - qw * qy),
        2.0 * (qy * qz + qw * qx),
        1.0 - 2.0 * (qx * qx + qy * qy),
    )


@nb.njit(inline="always", **_JIT)
def motor_voltage(prm, voltage):
    """The commanded voltage clipped to [voltage_min, voltage_max] of parameter row ``prm``."""
    return min(max(voltage, prm[VMIN]), prm[VMAX])


@nb.njit(inline="always", **_JIT)
def motor_current(prm, omega, voltage):
    """Motor current i = (v_m - k_v Omega) / R_m (Eq. 16a), v_m the clipped voltage;
    returns (v_m, i). The compiled twin of `multirotor_gym.physics.motor.motor_current`."""
    vm = motor_voltage(prm, voltage)
    return vm, (vm - prm[KV] * omega) / prm[RM]


@nb.njit(**_JIT)
def motor_accel(prm, omega, voltage, torque):
    """DC motor with the rotor as load, Eq. 17 / Eq. 32:
    J_z dOmega/dt = -(k_t k_v / R_m) Omega + (k_t / R_m) v_m + Q.
    The voltage is clipped to [voltage_min, voltage_max]. Rotor speed is held
    at zero rather than reversed: at Omega <= 0 a negative acceleration is
    cut to zero (fixed-pitch rotors on ESCs that do not reverse)."""
    vm = motor_voltage(prm, voltage)
    acc = (-(prm[KT] * prm[KV] / prm[RM]) * omega + (prm[KT] / prm[RM]) * vm + torque) / prm[JZ]
    if omega <= 0.0 and acc < 0.0:
        acc = 0.0
    return acc


@nb.njit(**_JIT)
def derivative(prm, n, x, volt, wind, dx):
    """Time derivative of one state row (writes ``dx``).

    Translational: dp/dt = R v; dv/dt = F/m + R^T g - omega x v (NED gravity
    [0, 0, g], Newton's law in the rotating body frame).
    Rotational: I domega/dt = M - omega x I omega, where M of Eq. 25 holds the
    rotor gyroscopic and spin-up terms, so that the angular momentum of body
    plus rotors, I omega + J_z sum sigma_i Omega_i b3, is conserved in vacuum.
    Attitude: dq/dt = 1/2 q * (0, omega). Rotors: Eq. 17 with Q_i of Eq. 15f.
    Aerodynamics see the air-relative velocity v - R^T v_wind.
    """
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    inv = 1.0 / math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    a, b, c, d = qw * inv, qx * inv, qy * inv, qz * inv
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation(a, b, c, d)
    u, v, w = x[3], x[4], x[5]
    p, q, r = x[10], x[11], x[12]
    # Air-relative body velocity.
    ua = u - (r00 * wind[0] + r10 * wind[1] + r20 * wind[2])
    va = v - (r01 * wind[0] + r11 * wind[1] + r21 * wind[2])
    wa = w - (r02 * wind[0] + r12 * wind[1] + r22 * wind[2])

    omega_r = x[N_BODY:]
    omega_dot = dx[N_BODY:]
    fx, fy, fz, mx, my, mz = rotor_aero(prm, n, ua, va, wa, p, q, omega_r, omega_dot)
    for i in range(n):  # omega_dot held Q_i; turn it into dOmega_i/dt
        omega_dot[i] = motor_accel(prm, omega_r[i], volt[i], omega_dot[i])
    gx, gy, gz = rotor_reaction(prm, n, p, q, omega_r, omega_dot)
    ax, ay, az, al, am, an = airframe(prm, ua, va, wa, p, q, r)
    fx += ax
    fy += ay
    fz += az
    mx += gx + al
    my += gy + am
    mz += gz + an

    m = prm[MASS]
    g = prm[GRAVITY]
    dx[0] = r00 * u + r01 * v + r02 * w
    dx[1] = r10 * u + r11 * v + r12 * w
    dx[2] = r20 * u + r21 * v + r22 * w
    dx[3] = fx / m + g * r20 - (q * w - r * v)
    dx[4] = fy / m + g * r21 - (r * u - p * w)
    dx[5] = fz / m + g * r22 - (p * v - q * u)
    dx[6] = -0.5 * (qx * p + qy * q + qz * r)
    dx[7] = 0.5 * (qw * p + qy * r - qz * q)
    dx[8] = 0.5 * (qw * q + qz * p - qx * r)
    dx[9] = 0.5 * (qw * r + qx * q - qy * p)
    I = prm[INERTIA : INERTIA + 9]
    hx = I[0] * p + I[1] * q + I[2] * r
    hy = I[3] * p + I[4] * q + I[5] * r
    hz = I[6] * p + I[7] * q + I[8] * r
    tx = mx - (q * hz - r * hy)
    ty = my - (r * hx - p * hz)
    tz = mz - (p * hy - q * hx)
    J = prm[INV_INERTIA : INV_INERTIA + 9]
    dx[10] = J[0] * tx + J[1] * ty + J[2] * tz
    dx[11] = J[3] * tx + J[4] * ty + J[5] * tz
    dx[12] = J[6] * tx + J[7] * ty + J[8] * tz


@nb.njit(**_JIT)
def rk4_row(xb, pb, vb, wb, dt, substeps, work):
    """Classic RK4, ``substeps`` steps of ``dt`` with voltage and wind held, on one
    state row in place. After each step the quaternion is renormalised and rotor
    speeds are clamped to >= 0. ``work`` is (5, 13+N) scratch."""
    n = vb.shape[0]
    size = xb.shape[0]
    k1 = work[0]
    k2 = work[1]
    k3 = work[2]
    k4 = work[3]
    tmp = work[4]
    for _ in range(substeps):
        derivative(pb, n, xb, vb, wb, k1)
        for j in range(size):
            tmp[j] = xb[j] + 0.5 * dt * k1[j]
        derivative(pb, n, tmp, vb, wb, k2)
        for j in range(size):
            tmp[j] = xb[j] + 0.5 * dt * k2[j]
        derivative(pb, n, tmp, vb, wb, k3)
        for j in range(size):
            tmp[j] = xb[j] + dt * k3[j]
        derivative(pb, n, tmp, vb, wb, k4)
        for j in range(size):
            xb[j] += dt / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        qn = 1.0 / math.sqrt(xb[6] * xb[6] + xb[7] * xb[7] + xb[8] * xb[8] + xb[9] * xb[9])
        for j in range(6, 10):
            xb[j] *= qn
        for j in range(N_BODY, size):
            if xb[j] < 0.0:
                xb[j] = 0.0


# Two drivers with distinct names: numba's on-disk cache is keyed by function,
# so one Python function compiled both ways would load the wrong variant.
@nb.njit(**_JIT)
def rk4_batch_serial(x, volt, wind, prm, dt, substeps, work):
    for bi in range(x.shape[0]):
        rk4_row(x[bi], prm[bi], volt[bi], wind[bi], dt, substeps, work[bi])


@nb.njit(parallel=True, **_JIT)
def rk4_batch_parallel(x, volt, wind, prm, dt, substeps, work):
    for bi in nb.prange(x.shape[0]):
        rk4_row(x[bi], prm[bi], volt[bi], wind[bi], dt, substeps, work[bi])


@nb.njit(**_JIT)
def derivative_batch(x, volt, wind, prm, dx):
    n = volt.shape[1]
    for bi in range(x.shape[0]):
        derivative(prm[bi], n, x[bi], volt[bi], wind[bi], dx[bi])


@nb.njit(**_JIT)
def wrench_batch(prm, vair, omega, omega_r, omega_dot, out, torque):
    """Total airframe wrench (rotors rotor by rotor + J_z terms + airframe) for a batch."""
    n = omega_r.shape[1]
    for bi in range(vair.shape[0]):
        pb = prm[bi]
        u, v, w = vair[bi, 0], vair[bi, 1], vair[bi, 2]
        p, q, r = omega[bi, 0], omega[bi, 1], omega[bi, 2]
        fx, fy, fz, mx, my, mz = rotor_aero(pb, n, u, v, w, p, q, omega_r[bi], torque[bi])
        gx, gy, gz = rotor_reaction(pb, n, p, q, omega_r[bi], omega_dot[bi])
        ax, ay, az, al, am, an = airframe(pb, u, v, w, p, q, r)
        out[bi, 0] = fx + ax
        out[bi, 1] = fy + ay
        out[bi, 2] = fz + az
        out[bi, 3] = mx + gx + al
        out[bi, 4] = my + gy + am
        out[bi, 5] = mz + gz + an


refresh_stale_kernels(globals(), compiled_stamp, STAMP)
