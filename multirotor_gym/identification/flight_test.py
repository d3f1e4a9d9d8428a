"""Flight tests in the simulator: excitation on the virtual actuators, flown under the cascaded
controller at a trim, logged as a real vehicle's sensors would log it (ours; the paper's Sec. IV
queries a database instead of flying).

* The excitation (e.g. `multisine.design_multisine` with inputs delta_a, delta_e, delta_r,
  delta_t) is added to the controller's virtual commands: the allocator's rotor-speed command
  Omega* is mapped to the virtual actuators delta = M_ix Omega* (Eqs. 29-30: rows t, a, e, r),
  the excitation is added there, and the sum is mapped back by the pseudo-inverse of M_ix
  (exact for N = 4, the minimum-norm spread for N > 4) before the rotor-speed loop turns it into
  voltages. The controller keeps the vehicle near its trim, so the excitation sits on top of
  the closed loop as in a real flight test.
* `FlightRecord.log` gives the CSV schema of `identification.logs` (accelerometer specific
  force f = a - g in body axes, gyro, body airspeed, rotor speeds) plus attitude, voltages and
  currents, with `SensorModel` noise (white, Gaussian, seeded) and constant biases per group.

The specific force is what an accelerometer at the CG measures, f = dv/dt + omega x v - R^T g
(body axes: Newton's law in the rotating body frame, F of Eq. 22 over m); currents are Eq. 16a at steady
state (`physics.motor.motor_current`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from multirotor_gym.physics.compact import mixer
from multirotor_gym.physics.dynamics import DEFAULT_PHYSICS_HZ, state_derivative, step
from multirotor_gym.physics.models import DEFAULT_MODEL, check_model
from multirotor_gym.physics.motor import motor_current
from multirotor_gym.physics.state import QUATERNION, RATES, ROTOR_SPEED, VELOCITY, quat_to_euler, quat_to_rotation
from multirotor_gym.physics.trim import MAX_TRIM_AIRSPEED, hover_speed_estimate, trim
from multirotor_gym.vehicles.spec import VehicleSpec

__all__ = [
    "SENSOR_GROUPS",
    "VIRTUAL_INPUTS",
    "FlightRecord",
    "SensorModel",
    "fly_flight_test",
    "replay_voltages",
    "virtual_amplitudes",
]

#: Virtual actuators the excitation acts on, in this order (Eq. 30: delta_a = -sum y_i Omega_i,
#: delta_e = sum x_i Omega_i, delta_r = -sum sigma_i Omega_i, delta_t = mean Omega_i).
VIRTUAL_INPUTS = ("delta_a", "delta_e", "delta_r", "delta_t")
_MIXER_ROW = {"delta_t": 0, "delta_a": 1, "delta_e": 2, "delta_r": 3}


def _columns(group: str, n: int) -> tuple[str, ...]:
    per_rotor = {"rotor": "omega", "voltage": "voltage", "current": "current"}
    if group in per_rotor:
        return tuple(f"{per_rotor[group]}_{i + 1}" for i in range(n))
    return {
        "accel": ("ax", "ay", "az"),
        "gyro": ("p", "q", "r"),
        "attitude": ("roll", "pitch", "yaw"),
        "airspeed": ("u", "v", "w"),
    }[group]


#: Sensor groups of `SensorModel` and the log columns each covers (N rotor columns for the last three).
SENSOR_GROUPS = ("accel", "gyro", "attitude", "airspeed", "rotor", "voltage", "current")


@dataclass(frozen=True)
class SensorModel:
    """Sensor errors per group: measured = true + bias + std * N(0, 1), white and seeded.

    Attributes:
        std: group -> standard deviation (a scalar, or one value per column of the group), >= 0.
        bias: group -> constant bias (scalar or per column), finite.
        seed: seed of the noise generator.

    Groups (`SENSOR_GROUPS`) and units: accel ax, ay, az [m/s^2]; gyro p, q, r [rad/s];
    attitude roll, pitch, yaw [rad]; airspeed u, v, w [m/s]; rotor omega_i [rad/s];
    voltage voltage_i [V]; current current_i [A].
    """

    std: Mapping[str, float | np.ndarray] = field(default_factory=dict)
    bias: Mapping[str, float | np.ndarray] = field(default_factory=dict)
    seed: int = 0

    def __post_init__(self) -> None:
        for kind, table in (("std", self.std), ("bias", self.bias)):
            for group, value in table.items():
                if group not in SENSOR_GROUPS:
                    raise ValueError(
                        f"SensorModel.{kind}: unknown sensor group {group!r}; valid: {list(SENSOR_GROUPS)}"
                    )
                arr = np.asarray(value, dtype=np.float64)
                if not np.all(np.isfinite(arr)) or (kind == "std" and np.any(arr < 0)):
                    rng = ">= 0 and finite" if kind == "std" else "finite"
                    raise ValueError(f"SensorModel.{kind}[{group!r}] must be {rng}, got {value}")

    @classmethod
    def typical(cls, seed: int = 0) -> SensorModel:
        """Errors of a small autopilot (ours, order of magnitude of MEMS IMUs at a few hundred Hz,
        an EKF attitude, a pitot/airspeed estimate, ESC telemetry): accel 0.05 m/s^2 noise and
        0.05 m/s^2 bias, gyro 0.005 rad/s noise and 0.002 rad/s bias, attitude 0.002 rad, airspeed
        0.1 m/s, rotor speed 2 rad/s, voltage 0.02 V, current 0.1 A (noise only)."""
        return cls(
            std={
                "accel": 0.05,
                "gyro": 0.005,
                "attitude": 0.002,
                "airspeed": 0.1,
                "rotor": 2.0,
                "voltage": 0.02,
                "current": 0.1,
            },
            bias={"accel": 0.05, "gyro": 0.002},
            seed=seed,
        )

    def apply(self, log: Mapping[str, np.ndarray], n_rotors: int) -> dict[str, np.ndarray]:
        """A copy of ``log`` with the errors added to the columns it has (time untouched;
        rotor speeds kept >= 0)."""
        rng = np.random.default_rng(self.seed)
        out = {k: np.array(v, dtype=np.float64) for k, v in log.items()}
        for group in SENSOR_GROUPS:
            cols = [c for c in _columns(group, n_rotors) if c in out]
            if not cols:
                continue
            k = len(_columns(group, n_rotors))
            std = np.broadcast_to(np.asarray(self.std.get(group, 0.0), dtype=np.float64), (k,))
            bias = np.broadcast_to(np.asarray(self.bias.get(group, 0.0), dtype=np.float64), (k,))
            for j, c in enumerate(_columns(group, n_rotors)):
                if c not in out:
                    continue
                out[c] = out[c] + bias[j] + (std[j] * rng.standard_normal(out[c].size) if std[j] > 0 else 0.0)
            if group == "rotor":
                for c in cols:
                    out[c] = np.maximum(out[c], 0.0)
        return out


def virtual_amplitudes(spec: VehicleSpec, fraction: float | tuple[float, float, float, float] = 0.05) -> np.ndarray:
    """Peak amplitudes of (delta_a, delta_e, delta_r, delta_t) [in Eq. 30's units: m rad/s for
    delta_a and delta_e, rad/s for delta_r and delta_t] such that each input alone moves no
    rotor's speed by more than ``fraction`` of the hover speed (one value or one per input)."""
    frac = np.broadcast_to(np.asarray(fraction, dtype=np.float64), (4,))
    if not np.all(np.isfinite(frac) & (frac > 0) & (frac < 1)):
        raise ValueError(f"fraction must be in (0, 1), got {fraction}")
    pinv = np.linalg.pinv(mixer(spec))  # (N, 4): Omega change per unit delta (t, a, e, r)
    om_h = hover_speed_estimate(spec)
    per_unit = np.array([np.max(np.abs(pinv[:, _MIXER_ROW[name]])) for name in VIRTUAL_INPUTS])
    return frac * om_h / per_unit


@dataclass(frozen=True)
class FlightRecord:
    """A flown flight test: ground truth at the log rate.

    Attributes:
        spec, model: the vehicle and physics model that flew (the truth).
        time: (K,) [s] sample times (0 at the start of the excitation).
        state: (K, 13+N) true states (`physics.state` layout).
        voltage: (K, N) motor voltages applied from each sample to the next [V].
        excitation: (K, 4) excitation on (delta_a, delta_e, delta_r, delta_t) at each sample.
        wind: (3,) constant world NED wind [m/s].
        airspeed: trim airspeed of the test [m/s].
        log_hz, physics_hz: rates [Hz].
    """

    spec: VehicleSpec
    model: str
    time: np.ndarray
    state: np.ndarray
    voltage: np.ndarray
    excitation: np.ndarray
    wind: np.ndarray
    airspeed: float
    log_hz: float
    physics_hz: float

    def body_airspeed(self) -> np.ndarray:
        """(K, 3) air-relative body velocity v - R^T v_wind [m/s]."""
        R = quat_to_rotation(self.state[:, QUATERNION])
        return self.state[:, VELOCITY] - np.einsum("kji,j->ki", R, self.wind)

    def specific_force(self) -> np.ndarray:
        """(K, 3) accelerometer specific force f = dv/dt + omega x v - R^T g, body axes [m/s^2]."""
        dx = state_derivative(self.spec, self.state, self.voltage, self.wind, self.model)
        R = quat_to_rotation(self.state[:, QUATERNION])
        g_body = self.spec.gravity * R[:, 2, :]  # R^T (0, 0, g)
        om, v = self.state[:, RATES], self.state[:, VELOCITY]
        return dx[:, VELOCITY] + np.cross(om, v) - g_body

    def log(self, sensors: SensorModel | None = None) -> dict[str, np.ndarray]:
        """The log a vehicle would record, in the `identification.logs` schema plus roll, pitch,
        yaw, voltage_i and current_i; ``sensors`` adds noise and bias (None: exact)."""
        n = self.spec.num_rotors
        f = self.specific_force()
        va = self.body_airspeed()
        om = self.state[:, RATES]
        rotor = self.state[:, ROTOR_SPEED]
        eul = quat_to_euler(self.state[:, QUATERNION])
        cur = motor_current(self.spec, rotor, self.voltage)
        log = {"time": self.time.copy()}
        log.update({c: f[:, j] for j, c in enumerate(("ax", "ay", "az"))})
        log.update({c: om[:, j] for j, c in enumerate(("p", "q", "r"))})
        log.update({c: va[:, j] for j, c in enumerate(("u", "v", "w"))})
        log.update({f"omega_{i + 1}": rotor[:, i] for i in range(n)})
        log.update({c: eul[:, j] for j, c in enumerate(("roll", "pitch", "yaw"))})
        log.update({f"voltage_{i + 1}": np.clip(self.voltage[:, i], self.spec.voltage_min, self.spec.voltage_max)
                    for i in range(n)})  # fmt: skip
        log.update({f"current_{i + 1}": cur[:, i] for i in range(n)})
        return sensors.apply(log, n) if sensors is not None else log


def _rate_ratio(high: float, low: float, what: str) -> int:
    ratio = high / low
    k = int(round(ratio))
    if k < 1 or abs(ratio - k) > 1e-9 * ratio:
        raise ValueError(f"{what} must divide evenly, got {high} / {low} = {ratio}")
    return k


def fly_flight_test(
    spec: VehicleSpec,
    excitation: Callable[[np.ndarray], np.ndarray],
    duration: float,
    *,
    airspeed: float = 0.0,
    lead_in: float = 2.0,
    model: str = DEFAULT_MODEL,
    physics_hz: float = DEFAULT_PHYSICS_HZ,
    control_hz: float = 100.0,
    log_hz: float = DEFAULT_PHYSICS_HZ,
    wind=None,
    progress: Callable[[str], None] | None = None,
) -> FlightRecord:
    """Fly ``spec`` (physics ``model``, the truth) under `CascadedController` at level trim,
    ``airspeed`` [m/s] northwards at constant altitude (0: hover), with ``excitation(t)`` ->
    (len(t), 4) on (delta_a, delta_e, delta_r, delta_t) added to the virtual commands (module doc).

    The vehicle starts at the trim (`physics.trim`), flies ``lead_in`` seconds unexcited (the
    controller settles), then ``duration`` seconds excited, which are logged at ``log_hz``
    (a multiple of ``control_hz`` that divides ``physics_hz``). ``wind``: constant world NED
    wind [m/s] (the reference is then the ground speed airspeed + wind). Raises ValueError
    naming the argument that is out of range, and RuntimeError if the vehicle diverges.
    """
    from multirotor_gym.agents.controllers import CascadedController, forward_flight_reference

    check_model(model)
    if not (math.isfinite(airspeed) and 0.0 <= airspeed <= MAX_TRIM_AIRSPEED):
        raise ValueError(f"airspeed must be in [0, {MAX_TRIM_AIRSPEED}] m/s, got {airspeed}")
    if not (math.isfinite(duration) and duration > 0):
        raise ValueError(f"duration must be > 0 s, got {duration}")
    if not (math.isfinite(lead_in) and lead_in >= 0):
        raise ValueError(f"lead_in must be >= 0 s, got {lead_in}")
    sub_log = _rate_ratio(physics_hz, log_hz, "physics_hz / log_hz")
    per_ctrl = _rate_ratio(log_hz, control_hz, "log_hz / control_hz")
    wind = np.zeros(3) if wind is None else np.asarray(wind, dtype=np.float64).reshape(3)
    say = progress or (lambda _m: None)
    n = spec.num_rotors
    tr = trim(spec, airspeed, 0.0, model)
    x = tr.state.copy()
    x[VELOCITY] = x[VELOCITY] + quat_to_rotation(x[QUATERNION]).T @ wind  # same airspeed with wind
    ctrl = CascadedController(spec, control_hz=control_hz, model=model)
    ref = forward_flight_reference(airspeed, 0.0, 0.0)
    ref["velocity"] = ref["velocity"] + np.array([wind[0], wind[1], 0.0])
    pinv = np.linalg.pinv(mixer(spec))
    cols = [_MIXER_ROW[name] for name in VIRTUAL_INPUTS]
    dt_log = 1.0 / log_hz
    n_lead = int(round(lead_in * control_hz))
    n_ctrl = int(round(duration * control_hz))
    times, states, volts, excs = [], [], [], []
    lo, hi = ctrl.allocator.min_speed, ctrl.allocator.max_speed
    report_every = max(1, (n_lead + n_ctrl) // 10)
    for k in range(n_lead + n_ctrl):
        t_exc = (k - n_lead) / control_hz
        volt = ctrl(x, ref)
        if k >= n_lead:
            e = np.asarray(excitation(np.array([t_exc])), dtype=np.float64).reshape(4)
            d_omega = pinv[:, cols] @ e
            om_cmd = np.clip(ctrl.last["allocation"].rotor_speed[0] + d_omega, lo, hi)
            volt = ctrl.rotor_loop(om_cmd[None], x[None, ROTOR_SPEED], x[None, VELOCITY], x[None, RATES])[0]
        else:
            e = np.zeros(4)
        for j in range(per_ctrl):
            if k >= n_lead:
                times.append(t_exc + j * dt_log)
                states.append(x.copy())
                volts.append(volt.copy())
                excs.append(e)
            x = step(spec, x, volt, 1.0 / physics_hz, sub_log, wind, model)
        if not np.all(np.isfinite(x)):
            raise RuntimeError(f"{spec.name}: the vehicle diverged at t = {t_exc:.2f} s of the flight test")
        if (k + 1) % report_every == 0:
            say(f"flight at {airspeed:g} m/s: {100 * (k + 1) / (n_lead + n_ctrl):.0f} %")
    return FlightRecord(
        spec=spec,
        model=model,
        time=np.asarray(times),
        state=np.asarray(states),
        voltage=np.asarray(volts).reshape(-1, n),
        excitation=np.asarray(excs).reshape(-1, 4),
        wind=wind,
        airspeed=float(airspeed),
        log_hz=float(log_hz),
        physics_hz=float(physics_hz),
    )


def replay_voltages(
    spec: VehicleSpec,
    model: str,
    record: FlightRecord,
    starts,
    horizon: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop replay: from the recorded true state at each start index in ``starts`` fly
    ``spec`` (physics ``model``) for ``horizon`` seconds on the recorded voltages (and wind),
    all windows at once as a batch. Returns (t, states): t (L,) [s] from the window start and
    states (len(starts), L, 13+N), L = horizon * log_hz + 1 (the start state included)."""
    starts = np.asarray(starts, dtype=int)
    L = int(round(horizon * record.log_hz))
    if L < 1 or np.any(starts < 0) or np.any(starts + L >= record.time.size):
        raise ValueError(
            f"horizon {horizon} s from starts {starts.tolist()} runs past the record ({record.time.size} rows)"
        )
    sub = _rate_ratio(record.physics_hz, record.log_hz, "physics_hz / log_hz")
    x = record.state[starts].copy()
    out = [x]
    for k in range(L):
        x = step(spec, x, record.voltage[starts + k], 1.0 / record.physics_hz, sub, record.wind, model)
        out.append(x)
    return np.arange(L + 1) / record.log_hz, np.stack(out, axis=1)
