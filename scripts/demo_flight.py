"""Fly the default vehicle through a scripted manoeuvre and plot it.

Usage:  python scripts/demo_flight.py [--vehicle quad_x] [--out demo_flight.png]

Starts from the hover trim (`multirotor_gym.physics.trim`), then the cascaded
baseline controller (agents/controllers) flies, through the raw per-rotor
voltage interface of the full Model 1 physics: a climb, a 12 m/s dash north, braking
to a hold, a circle with velocity and acceleration feed-forward, and a hold.
Prints the trim, the tracking error per phase and the electrical energy used,
and saves a plot of states, voltages and errors.
"""

from __future__ import annotations

import argparse

import numpy as np

from multirotor_gym import get_vehicle
from multirotor_gym.agents.controllers import CascadedController
from multirotor_gym.physics import electrical_power, step, trim
from multirotor_gym.physics.state import POSITION

CONTROL_HZ = 100.0
PHYSICS_DT = 0.002


def reference(t: float) -> tuple[str, dict[str, np.ndarray]]:
    """Phase name and reference (world NED) at time t [s]."""
    nan = np.nan
    if t < 4.0:  # climb 5 m
        return "climb", {"position": np.array([0.0, 0.0, -10.0 - 5.0 * min(t / 3.0, 1.0)])}
    if t < 10.0:  # dash north at 12 m/s, holding altitude
        return "dash 12 m/s", {"position": np.array([nan, nan, -15.0]), "velocity": np.array([12.0, 0.0, 0.0])}
    end = reference.dash_end
    if t < 14.0:  # brake and hold where the dash ended
        return "brake, hold", {"position": np.array([end[0], end[1], -15.0])}
    w, r, s = 0.8, 3.0, t - 14.0
    if s < 2 * np.pi / w:  # one lap of a circle of radius 3 m at 0.8 rad/s starting there
        centre = np.array([end[0], end[1] + r, -15.0])
        pos = centre + r * np.array([np.sin(w * s), -np.cos(w * s), 0.0])
        vel = r * w * np.array([np.cos(w * s), np.sin(w * s), 0.0])
        acc = r * w * w * np.array([-np.sin(w * s), np.cos(w * s), 0.0])
        return "circle r=3 m", {"position": pos, "velocity": vel, "acceleration": acc}
    return "hold", {"position": np.array([end[0], end[1], -15.0])}


reference.dash_end = np.zeros(2)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicle", default="quad_x")
    parser.add_argument("--out", default="demo_flight.png")
    parser.add_argument("--seconds", type=float, default=26.0)
    args = parser.parse_args()

    spec = get_vehicle(args.vehicle)
    hover = trim(spec)
    print(
        f"{spec.name}: hover trim Omega = {hover.rotor_speed.round(1)} rad/s, "
        f"v = {hover.voltage.round(2)} V, thrust {hover.thrust:.2f} N = weight {spec.weight:.2f} N"
    )
    for v in (6.0, 12.0, 18.0):
        t = trim(spec, v)
        print(
            f"  trim at {v:4.1f} m/s: pitch {np.degrees(t.pitch):6.1f} deg, mean Omega {t.rotor_speed.mean():6.1f} "
            f"rad/s, mean voltage {t.voltage.mean():5.2f} V"
        )
    controller = CascadedController(spec, control_hz=CONTROL_HZ)
    x = hover.state.copy()
    x[POSITION] = [0.0, 0.0, -10.0]
    substeps = int(round(1.0 / CONTROL_HZ / PHYSICS_DT))
    n = int(args.seconds * CONTROL_HZ)
    times, states, volts, targets, errors, phases, energy = [], [], [], [], [], [], 0.0
    for k in range(n):
        t = k / CONTROL_HZ
        phase, ref = reference(t)
        if phase == "dash 12 m/s":
            reference.dash_end = x[0:2].copy()
        v = controller(x, ref)
        x = step(spec, x, v, PHYSICS_DT, substeps)
        energy += float(electrical_power(spec, x[13:], v).sum()) / CONTROL_HZ
        target = np.where(np.isnan(ref["position"]), x[0:3], ref["position"])
        times.append(t + 1.0 / CONTROL_HZ)
        states.append(x.copy())
        volts.append(v)
        targets.append(target)
        errors.append(float(np.linalg.norm(target - x[0:3])))
        phases.append(phase)
    errors = np.array(errors)
    print(f"{'phase':<14} {'mean err [m]':>12} {'max err [m]':>12}")
    for phase in dict.fromkeys(phases):
        sel = np.array([p == phase for p in phases])
        print(f"{phase:<14} {errors[sel].mean():>12.3f} {errors[sel].max():>12.3f}")
    print(f"electrical energy: {energy / 1000:.1f} kJ over {args.seconds:.0f} s")

    from multirotor_gym.rendering import plot_episode

    plot_episode(
        np.array(times), np.array(states), actions=np.array(volts), spec=spec, targets=np.array(targets), path=args.out
    )
    print(f"plot saved to {args.out}")


if __name__ == "__main__":
    main()
