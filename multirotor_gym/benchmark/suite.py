"""Benchmark suites: named, versioned lists of documented scenarios.

A `Scenario` fixes everything a run depends on except the controller, the
vehicle and the seed: the kind of flight (which task's observation layout a
policy sees), the initial condition, the reference and how it moves, the wind,
the plant model and the model the controller may be designed on, the duration
and the success rule. Repeats differ only by a small seeded perturbation of the
initial state (and by the wind's own seeded realisation): repeat i of a run
with seed s is env i of one native vector env reset with seed s (its stream
s + i).

``standard-v0`` is frozen: a change to any scenario (numbers, rule, order)
makes a new suite version, so results that cite ``standard-v0`` stay
comparable. `describe_suite` prints it as a Markdown table (docs/benchmarks.md).

Frames: world NED (north, east, down), so altitude is -z; the hover target is
10 m above the origin. Common to every scenario unless it says otherwise:
100 Hz control, 500 Hz RK4, plant Model 1, still air, start at the hover trim
of the plant model (rotor speeds included) with a seeded perturbation of
N(0, (2 cm)^2) per position axis, N(0, (1 deg)^2) per attitude axis and
N(0, (0.02 rad/s)^2) per body rate.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

#: The hover target of every hover-kind scenario [m] (world NED).
TARGET = (0.0, 0.0, -10.0)
#: Kinds of flight and the registered env whose observation layout each uses
#: (a trained policy runs on the scenarios of its own kind).
KIND_ENV = {
    "hover": "multirotor_gym/Hover-v0",
    "trajectory": "multirotor_gym/Trajectory-v0",
    "forward": "multirotor_gym/ForwardFlight-v0",
}
#: Env ids whose policies fly each kind (WindHover's observation is Hover's).
ENV_KIND = {
    "multirotor_gym/Hover-v0": "hover",
    "multirotor_gym/WindHover-v0": "hover",
    "multirotor_gym/Trajectory-v0": "trajectory",
    "multirotor_gym/ForwardFlight-v0": "forward",
}
#: Signals a step metric can act on (computed by the runner from the record).
STEP_SIGNALS = ("east", "altitude", "yaw", "airspeed")


@dataclass(frozen=True)
class Perturbation:
    """Std of the seeded initial-state perturbation per axis."""

    position: float = 0.02  # m
    attitude_deg: float = 1.0  # deg
    rates: float = 0.02  # rad/s


@dataclass(frozen=True)
class Scenario:
    """One benchmark scenario (see the module doc for what is common).

    Attributes:
        name: the id (lower case, dashes).
        description: one sentence (initial condition, reference, disturbance).
        kind: "hover" (fixed target), "trajectory" (a path) or "forward" (airspeed commands).
        duration: episode length [s].
        start_offset: hover kind: initial position - target [m] (NED).
        start_yaw_deg, yaw_target_deg: initial heading and heading reference [deg].
        start_tilt_deg, start_tilt_axis_deg: initial tilt and the heading of its axis (0: roll about north) [deg].
        start_rates: initial body rates [rad/s].
        path: trajectory kind: ("circle", radius m, angular rate rad/s) or ("lemniscate", a m, rad/s).
        airspeed_schedule: forward kind: ((t0, V0), (t1, V1), ...) [s, m/s], heading 0 (north).
        wind: a function of nothing returning a fresh `multirotor_gym.wind` model, or None.
        plant_model / design_model: the simulated model and the one the controller is given.
        step: (signal, t_step, y0, y_final) for the step metrics (signal in `STEP_SIGNALS`).
        tolerance: success: |position error| below this [m] over the last ``window`` s
            (forward kind: altitude error; see `success_rule`).
        window: the success and steady-state window [s].
        changes: parameter changes in flight, each (t0, t1, field, factor, rotor): the field of
            `multirotor_gym.physics.params.PARAMETERS` is scaled by a factor going linearly from 1
            at t0 to ``factor`` at t1 (t0 == t1: a step) [s]; ``rotor`` (an index) scales only
            that rotor's entry of a per-rotor field (None: the whole field).
        needs: an engine feature the scenario uses ("set_parameter": `BatchedSimulation.set_parameter`);
            where this version lacks it the scenario is declared but cannot run.
    """

    name: str
    description: str
    kind: str = "hover"
    duration: float = 6.0
    start_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_yaw_deg: float = 0.0
    yaw_target_deg: float = 0.0
    start_tilt_deg: float = 0.0
    start_tilt_axis_deg: float = 0.0
    start_rates: tuple[float, float, float] = (0.0, 0.0, 0.0)
    path: tuple[str, float, float] | None = None
    airspeed_schedule: tuple[tuple[float, float], ...] = ()
    wind: Callable[[], object] | None = None
    wind_doc: str = "still air"
    plant_model: str = "model1"
    design_model: str = "model1"
    step: tuple[str, float, float, float] | None = None
    tolerance: float = 0.1
    heading_tolerance_deg: float = 5.0
    window: float = 2.0
    perturbation: Perturbation = field(default_factory=Perturbation)
    changes: tuple[tuple[float, float, str, float, int | None], ...] = ()
    needs: str | None = None

    @property
    def env_id(self) -> str:
        """The registered env whose observation layout (and task) the scenario runs on."""
        return KIND_ENV[self.kind]

    def check_runnable(self) -> None:
        """NotImplementedError when the scenario needs an engine feature this version lacks."""
        from multirotor_gym.envs.simulation import BatchedSimulation

        if self.needs == "set_parameter" and not hasattr(BatchedSimulation, "set_parameter"):
            raise NotImplementedError(
                f"scenario {self.name!r} needs BatchedSimulation.set_parameter (a parameter change in "
                "mid-flight), which this version of multirotor_gym does not have; it is declared in the "
                "suite and runs once the simulation offers it"
            )
        if self.needs not in (None, "set_parameter"):
            raise NotImplementedError(f"scenario {self.name!r} needs {self.needs}")

    def airspeed_command(self, t) -> np.ndarray:
        """The commanded airspeed [m/s] at times ``t`` (forward kind)."""
        t = np.asarray(t, dtype=np.float64)
        times = np.array([p[0] for p in self.airspeed_schedule])
        speeds = np.array([p[1] for p in self.airspeed_schedule])
        k = np.searchsorted(times, t + 1e-9, side="right") - 1
        return speeds[np.clip(k, 0, len(speeds) - 1)]

    def reference_at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Trajectory kind: reference position, velocity and acceleration at times ``t`` (k,)."""
        kind, a, w = self.path
        t = np.asarray(t, dtype=np.float64)
        c = np.array(TARGET)
        z = np.zeros_like(t)
        if kind == "circle":  # x = a cos wt, y = a sin wt
            pos = np.stack([a * np.cos(w * t), a * np.sin(w * t), z], -1)
            vel = np.stack([-a * w * np.sin(w * t), a * w * np.cos(w * t), z], -1)
            acc = -(w * w) * pos
        else:  # Gerono lemniscate: x = a sin wt, y = a/2 sin 2wt
            pos = np.stack([a * np.sin(w * t), a / 2 * np.sin(2 * w * t), z], -1)
            vel = np.stack([a * w * np.cos(w * t), a * w * np.cos(2 * w * t), z], -1)
            acc = np.stack([-a * w * w * np.sin(w * t), -2 * a * w * w * np.sin(2 * w * t), z], -1)
        return pos + c, vel, acc

    def summary(self) -> dict[str, str]:
        """Initial condition, reference, disturbance and duration, in words (for the docs table)."""
        if self.kind == "hover":
            off = np.array(self.start_offset)
            parts = [f"hover trim at target + {_vec(off)} m" if off.any() else "hover trim at the target"]
            if self.start_yaw_deg:
                parts.append(f"heading {self.start_yaw_deg:g} deg")
            if self.start_tilt_deg:
                parts.append(f"tilt {self.start_tilt_deg:g} deg")
            if any(self.start_rates):
                parts.append(f"rates {_vec(self.start_rates)} rad/s")
            initial = ", ".join(parts)
            reference = f"hold {_vec(TARGET)} m, heading {self.yaw_target_deg:g} deg"
        elif self.kind == "trajectory":
            kind, a, w = self.path
            speed = a * w
            initial = "on the path's start at its velocity, level"
            reference = f"{kind} {a:g} m at {w:g} rad/s ({speed:.1f} m/s peak), 10 m altitude, heading north"
        else:
            sched = ", ".join(f"{v:g} m/s at {t:g} s" for t, v in self.airspeed_schedule)
            initial = f"level-flight trim at {self.airspeed_schedule[0][1]:g} m/s, heading north"
            reference = f"airspeed {sched}; altitude 10 m, heading north"
        model = (
            "plant model1"
            if self.design_model == self.plant_model
            else (f"plant {self.plant_model}, controller given {self.design_model}")
        )
        return {
            "initial": initial,
            "reference": reference,
            "disturbance": self.wind_doc + ("" if self.design_model == self.plant_model else f"; {model}"),
            "duration": f"{self.duration:g} s",
            "success": self.success_doc(),
        }

    def success_doc(self) -> str:
        if self.kind == "forward":
            return f"air-velocity error < 1 m/s, altitude error < {self.tolerance:g} m, last {self.window:g} s"
        return (
            f"\\|position error\\| < {self.tolerance:g} m, heading within {self.heading_tolerance_deg:g} deg, "
            f"last {self.window:g} s"
        )


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:+g}" for x in v) + ")"


# -- winds (each call builds a fresh model: the simulation steps its own copy) ------------


def _gust():
    from multirotor_gym.wind import OneCosineGust

    # 5 m/s from the west (blowing east), building up over 10 m swept at 5 m/s (2 s), from t = 1 s.
    return OneCosineGust(amplitude=(0.0, 5.0, 0.0), length=10.0, start_time=1.0, min_airspeed=5.0)


def _dryden(level: str):
    def make():
        from multirotor_gym.wind import MAX_MEAN_WIND, MAX_W20, SEVERITY_LEVELS, DrydenTurbulence, RandomHeading

        s = SEVERITY_LEVELS[level]
        return RandomHeading(DrydenTurbulence(severity=MAX_W20 * s, mean_wind=(MAX_MEAN_WIND * s, 0.0, 0.0)))

    return make


def _dryden_doc(level: str) -> str:
    from multirotor_gym.wind import KNOT, MAX_MEAN_WIND, MAX_W20, SEVERITY_LEVELS

    s = SEVERITY_LEVELS[level]
    return (
        f"Dryden (MIL-F-8785C, W20 {MAX_W20 * s / KNOT:.0f} kt) on a {MAX_MEAN_WIND * s:g} m/s mean wind "
        "from a seeded random direction"
    )


def _standard_v0() -> tuple[Scenario, ...]:
    deg = math.radians
    hover = [
        Scenario("hover-hold", "Hold the target from the hover trim.", duration=8.0),
        Scenario(
            "step-lateral-1m",
            "1 m step east: start 1 m west of the target.",
            start_offset=(0.0, -1.0, 0.0),
            step=("east", 0.0, -1.0, 0.0),
        ),
        Scenario(
            "step-vertical-1m",
            "1 m climb: start 1 m below the target.",
            start_offset=(0.0, 0.0, 1.0),
            step=("altitude", 0.0, 9.0, 10.0),
        ),
        Scenario(
            "step-yaw-90",
            "90 deg heading step at the target (north to east).",
            yaw_target_deg=90.0,
            step=("yaw", 0.0, 0.0, deg(90.0)),
        ),
        Scenario(
            "tilt-recovery",
            "Recover from 60 deg of tilt and 3 rad/s roll and pitch rates at the target.",
            start_tilt_deg=60.0,
            start_tilt_axis_deg=30.0,
            start_rates=(3.0, -3.0, 1.0),
            tolerance=0.3,
        ),
    ]
    track = [
        Scenario(
            f"{name}-{speed}",
            f"Track a {'circle' if name == 'circle' else 'figure eight (Gerono lemniscate)'}, {speed}.",
            kind="trajectory",
            duration=duration,
            path=(path, a, w),
            tolerance=0.15,
        )
        for name, path, a, speed, w, duration in (
            ("circle", "circle", 2.0, "slow", 0.5, 12.0),
            ("circle", "circle", 2.0, "fast", 1.5, 8.0),
            ("figure8", "lemniscate", 2.5, "slow", 0.4, 12.0),
            ("figure8", "lemniscate", 2.5, "fast", 0.8, 10.0),
        )
    ]
    forward = [
        Scenario(
            "forward-steps",
            "Airspeed steps 5 -> 10 -> 15 m/s along north at 10 m altitude.",
            kind="forward",
            duration=18.0,
            airspeed_schedule=((0.0, 5.0), (6.0, 10.0), (12.0, 15.0)),
            step=("airspeed", 12.0, 10.0, 15.0),
            tolerance=0.5,
            heading_tolerance_deg=10.0,
            window=1.0,
        ),
    ]
    wind = [
        Scenario(
            "gust-1cos",
            "Hold the target through a 5 m/s 1-cosine gust from the west.",
            duration=8.0,
            wind=_gust,
            wind_doc="1-cosine gust 5 m/s east-going, length 10 m swept at 5 m/s, from t = 1 s",
            tolerance=0.5,
        ),
        *(
            Scenario(
                f"dryden-{level}",
                f"Hold the target in {level} Dryden turbulence.",
                duration=10.0,
                wind=_dryden(level),
                wind_doc=_dryden_doc(level),
                tolerance=0.5,
            )
            for level in ("light", "moderate", "severe")
        ),
    ]
    mismatch = [
        # The lateral step and the airspeed steps again, the controller designed on Model 3.
        replace(
            hover[1],  # step-lateral-1m
            name="mismatch-step",
            description="1 m step east with the controller designed on Model 3 (plant Model 1).",
            design_model="model3",
        ),
        replace(
            forward[0],
            name="mismatch-forward",
            description="Airspeed steps 5 -> 10 -> 15 m/s with the controller designed on Model 3 (plant Model 1).",
            design_model="model3",
        ),
    ]
    faults = [
        Scenario(
            "rotor-fault-70",
            "Hold the target; rotor 1 drops to 70 % effectiveness at t = 2 s.",
            duration=8.0,
            tolerance=0.3,
            wind_doc="rotor 1 (index 0) at 70 % effectiveness (its thrust, moments and drag torque) from t = 2 s",
            changes=((2.0, 2.0, "rotor_effectiveness", 0.7, 0),),
            needs="set_parameter",
        ),
        Scenario(
            "battery-sag",
            "2 m climb while the battery sags to 60 % (voltage_max) over the first 2 s.",
            duration=8.0,
            start_offset=(0.0, 0.0, 2.0),
            step=("altitude", 0.0, 8.0, 10.0),
            wind_doc="voltage_max 100 % -> 60 % linearly over 0-2 s, then held",
            changes=((0.0, 2.0, "voltage_max", 0.6, None),),
            needs="set_parameter",
        ),
        Scenario(
            "payload-change",
            "Hold the target; the mass grows by 20 % (a payload picked up at the CG) at t = 2 s.",
            duration=8.0,
            tolerance=0.3,
            wind_doc="mass +20 % at t = 2 s (inertia unchanged)",
            changes=((2.0, 2.0, "mass", 1.2, None),),
            needs="set_parameter",
        ),
    ]
    return tuple(hover + track + forward + wind + mismatch + faults)


SUITES: dict[str, tuple[Scenario, ...]] = {"standard-v0": _standard_v0()}


def get_suite(name: str) -> tuple[Scenario, ...]:
    """The scenarios of suite ``name``; ValueError naming the known suites."""
    if name not in SUITES:
        raise ValueError(f"unknown suite {name!r}; known: {sorted(SUITES)}")
    return SUITES[name]


def select(suite: str, names: list[str] | None = None) -> list[Scenario]:
    """Scenarios of ``suite`` (all, or the ones named, in the order given); ValueError
    naming every unknown one and the valid names."""
    scenarios = get_suite(suite)
    if not names:
        return list(scenarios)
    by_name = {s.name: s for s in scenarios}
    unknown = [n for n in names if n not in by_name]
    if unknown:
        raise ValueError(f"unknown scenario(s) {unknown} in suite {suite!r}; valid: {list(by_name)}")
    return [by_name[n] for n in names]


def describe_suite(name: str = "standard-v0") -> str:
    """The suite as a Markdown table (one row per scenario)."""
    rows = [
        "| scenario | initial condition | reference | disturbance | duration | success |",
        "|---|---|---|---|---|---|",
    ]
    for s in get_suite(name):
        d = s.summary()
        note = ""
        try:
            s.check_runnable()
        except NotImplementedError:
            note = " (needs set_parameter: declared, not run)"
        rows.append(
            f"| `{s.name}`{note} | {d['initial']} | {d['reference']} | {d['disturbance']} | "
            f"{d['duration']} | {d['success']} |"
        )
    return "\n".join(rows)
