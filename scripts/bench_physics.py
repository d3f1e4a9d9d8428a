"""Physics benchmark: wrench evaluations/s and full RK4 physics steps/s.

Usage:  python scripts/bench_physics.py [--vehicle quad_x] [--seconds 1.0]

Measures, for batch sizes 1, 64, 1024, 4096:
  * wrench evaluations per second (`rotor_wrench`, compiled per-rotor sum, and
    `compact_wrench`, numpy virtual-actuator form);
  * full physics steps per second (one step = all four RK4 stages of the full
    model: rotor aerodynamics, motors, rigid body), for the compiled kernel and
    for a plain-numpy implementation of the same equations written here, to
    justify the choice of numba with figures;
  * the single-vehicle step time through the public `step()` and the raw kernel;
  * import + first step time in a fresh interpreter (warm compile cache);
  * memory of 4096 vehicle states and the step's temporaries.
"""

from __future__ import annotations

import argparse
import math
import subprocess
import sys
import time

import numpy as np

from multirotor_gym import get_vehicle
from multirotor_gym.physics import compact_wrench, rotor_wrench, step, trim
from multirotor_gym.physics.dynamics import step_inplace
from multirotor_gym.physics.params import batch_params, params_of
from multirotor_gym.physics.state import quat_to_rotation

BATCHES = (1, 64, 1024, 4096)


def rate(fn, items_per_call: int, seconds: float) -> float:
    fn()
    calls, start = 0, time.perf_counter()
    while True:
        fn()
        calls += 1
        elapsed = time.perf_counter() - start
        if elapsed > seconds:
            return calls * items_per_call / elapsed


def numpy_derivative(spec, x, volt):
    """Same equations as kernels.derivative, vectorised numpy (benchmark reference)."""
    c = spec.coefficients
    rho, R, nu0 = spec.air_density, spec.rotor_radius, spec.nu0
    k2, k3 = rho * math.pi * R**2, rho * math.pi * R**3
    xi, yi, zi = spec.rotor_positions.T
    sg = spec.spin_directions
    rot = quat_to_rotation(x[:, 6:10] / np.linalg.norm(x[:, 6:10], axis=1, keepdims=True))
    u, v, w = x[:, 3:4], x[:, 4:5], x[:, 5:6]
    p, q = x[:, 10:11], x[:, 11:12]
    om = x[:, 13:]
    vx = np.sqrt(u**2 + v**2)
    wi = w + p * yi - q * xi
    hub = -c.CHmux * R * om - c.CHmu0mux * nu0 + c.CHmux2 * vx - c.CHmuxmuz * wi
    X, Y = k2 * u * hub, k2 * v * hub
    Z = k2 * (
        -c.CT0 * R**2 * om**2
        + c.CTmu0 * R * nu0 * om
        - c.CTmux * R * vx * om
        + c.CTmuz * R * om * wi
        - c.CTmux2 * vx**2
    )
    roll = -c.CRmux * R * om + c.CRmu0mux * nu0 - c.CRmux2 * vx + c.CRmuxmuz * wi
    L, M = k3 * u * roll, k3 * v * roll
    N = k3 * (
        c.CQ0 * R**2 * om**2
        + c.CQmu0 * R * nu0 * om
        - c.CQmux * R * vx * om
        + c.CQmuz * R * om * wi
        - c.CQmu02 * nu0**2
        + c.CQmux2 * vx**2
        - c.CQmuz2 * wi**2
        + c.CQmu0mux * nu0 * vx
        - c.CQmu0muz * nu0 * wi
        + c.CQmuxmuz * vx * wi
    )
    vm = np.clip(volt, spec.voltage_min, spec.voltage_max)
    acc = (-(spec.k_t * spec.k_v / spec.R_m) * om + spec.k_t / spec.R_m * vm - N) / spec.spin_inertia
    acc = np.where((om <= 0) & (acc < 0), 0.0, acc)
    jz = spec.spin_inertia
    F = np.stack([X.sum(1), Y.sum(1), Z.sum(1)], 1)
    Mom = np.stack(
        [
            (-sg * L + yi * Z - zi * Y).sum(1) - jz * q[:, 0] * (sg * om).sum(1),
            (-sg * M + zi * X - xi * Z).sum(1) + jz * p[:, 0] * (sg * om).sum(1),
            (-sg * N + xi * Y - yi * X).sum(1) - jz * (sg * acc).sum(1),
        ],
        1,
    )
    vb = x[:, 3:6]
    speed = np.linalg.norm(vb, axis=1, keepdims=True)
    F = F - 0.5 * rho * speed * spec.drag_area * vb
    Mom = Mom - spec.rate_damping * x[:, 10:13]
    wv = x[:, 10:13]
    g = spec.gravity * rot[:, 2, :]
    dv = F / spec.mass + g - np.cross(wv, vb)
    dw = (Mom - np.cross(wv, wv @ spec.inertia.T)) @ np.linalg.inv(spec.inertia).T
    qw, qv = x[:, 6:7], x[:, 7:10]
    dq = np.concatenate([-0.5 * (qv * wv).sum(1, keepdims=True), 0.5 * (qw * wv + np.cross(qv, wv))], 1)
    dp = np.einsum("bij,bj->bi", rot, vb)
    return np.concatenate([dp, dv, dq, dw, acc], 1)


def numpy_rk4(spec, x, volt, dt):
    k1 = numpy_derivative(spec, x, volt)
    k2 = numpy_derivative(spec, x + 0.5 * dt * k1, volt)
    k3 = numpy_derivative(spec, x + 0.5 * dt * k2, volt)
    k4 = numpy_derivative(spec, x + dt * k3, volt)
    out = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    out[:, 6:10] /= np.linalg.norm(out[:, 6:10], axis=1, keepdims=True)
    out[:, 13:] = np.maximum(out[:, 13:], 0.0)
    return out


def first_step_seconds(vehicle: str) -> float:
    code = (
        "import time; t=time.perf_counter(); import multirotor_gym as m, numpy as np; "
        f"s=m.get_vehicle('{vehicle}'); x=m.make_state(s.num_rotors, rotor_speed=380.0); "
        "m.step(s, x, np.full(s.num_rotors, 8.0), 0.002); print(time.perf_counter()-t)"
    )
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)  # warm the cache
    out = subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
    return float(out.stdout.strip())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicle", default="quad_x")
    parser.add_argument("--seconds", type=float, default=1.0, help="time per measurement")
    args = parser.parse_args()
    spec = get_vehicle(args.vehicle)
    n = spec.num_rotors
    tr = trim(spec, 8.0)
    dt = 0.002
    rng = np.random.default_rng(0)
    print(f"vehicle {spec.name} ({n} rotors), dt = {dt} s, RK4; {args.seconds:.1f} s per figure")
    print(f"{'batch':>6} | {'rotor_wrench/s':>14} {'compact/s':>12} | {'numba steps/s':>14} {'numpy steps/s':>14}")
    for b in BATCHES:
        v_air = tr.body_velocity + rng.normal(0, 1, (b, 3))
        omega = rng.normal(0, 0.5, (b, 3))
        om = tr.rotor_speed + rng.normal(0, 10, (b, n))
        acc = np.zeros((b, n))
        w_rotor = rate(lambda: rotor_wrench(spec, v_air, omega, om, acc), b, args.seconds)
        w_compact = rate(lambda: compact_wrench(spec, v_air, omega, om, acc), b, args.seconds)
        x = np.ascontiguousarray(np.tile(tr.state, (b, 1)))
        x[:, 10:13] = omega
        volt = np.ascontiguousarray(np.tile(tr.voltage, (b, 1)))
        wind = np.zeros((b, 3))
        prm = batch_params(params_of(spec), b)
        work = np.empty((b, 5, x.shape[1]))
        s_numba = rate(lambda: step_inplace(x, volt, wind, prm, dt, 1, work), b, args.seconds)
        xn = np.tile(tr.state, (b, 1))
        s_numpy = rate(lambda: numpy_rk4(spec, xn, volt, dt), b, args.seconds)
        print(f"{b:>6} | {w_rotor:>14,.0f} {w_compact:>12,.0f} | {s_numba:>14,.0f} {s_numpy:>14,.0f}")

    # The numpy reference integrates the same equations: check it, so the comparison is fair.
    xb = np.tile(tr.state, (8, 1)) + np.concatenate(
        [np.zeros((8, 10)), rng.normal(0, 0.5, (8, 3)), rng.normal(0, 20, (8, n))], 1
    )
    ref = numpy_rk4(spec, xb, np.tile(tr.voltage, (8, 1)), dt)
    got = step(spec, xb, tr.voltage, dt)
    print(f"numpy reference vs kernel after one step: max |diff| = {np.abs(ref - got).max():.2e}")

    x1 = tr.state.copy()
    single_public = rate(lambda: step(spec, x1, tr.voltage, dt), 1, args.seconds)
    x1b, v1 = x1[None].copy(), tr.voltage[None].copy()
    w1, p1, k1 = np.zeros((1, 3)), batch_params(params_of(spec), 1), np.empty((1, 5, x1.size))
    single_raw = rate(lambda: step_inplace(x1b, v1, w1, p1, dt, 1, k1), 1, args.seconds)
    print(
        f"single vehicle, one RK4 step: {1e6 / single_public:.2f} us via step(), "
        f"{1e6 / single_raw:.2f} us via step_inplace()"
    )
    print(
        f"import multirotor_gym + first step (fresh interpreter, warm cache): {first_step_seconds(args.vehicle):.2f} s"
    )
    b = 4096
    state_bytes = b * (13 + n) * 8
    temp_bytes = b * 5 * (13 + n) * 8 + b * params_of(spec).size * 8 + b * (n + 3) * 8
    print(f"memory at batch {b}: state {state_bytes / 1e6:.2f} MB, step temporaries {temp_bytes / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
