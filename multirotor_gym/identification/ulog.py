"""PX4 ULog flight logs (read with pyulog) mapped onto the `logs` schema, on one uniform time base.

`load_ulog` reads the uORB topics below, converts them to SI body-axis quantities and resamples
every one of them by linear interpolation onto t = t0 + k / rate over the window where all of
them have data (t0 = the latest first sample, t1 = the earliest last sample); the result is
checked with `logs.validate_log`. docs/identification-ulog.md has the full table.

| schema columns | PX4 topic.field (first one logged wins) |
|---|---|
| ``ax, ay, az`` | sensor_combined.accelerometer_m_s2[0..2], vehicle_acceleration.xyz[0..2], sensor_accel.x/y/z |
| ``p, q, r`` | sensor_combined.gyro_rad[0..2], vehicle_angular_velocity.xyz[0..2], sensor_gyro.x/y/z |
| ``roll, pitch, yaw`` | vehicle_attitude.q[0..3] (w, x, y, z; body FRD -> NED) |
| ``u, v, w`` | R(q)^T (vehicle_local_position.vx/vy/vz - wind), wind from wind / wind_estimate / estimator_wind |
| ``omega_i`` | abs(esc_status.esc[s].esc_rpm) * 2 pi / 60, s the ESC of the PX4 motor of rotor i (`motor_order`) |
| ``voltage_i, current_i`` | esc_status.esc[s].esc_voltage / esc_current (when reported) |
| ``battery_voltage, battery_current`` | battery_status.voltage_v / current_a (extra columns) |

Times: ``timestamp_sample`` where a topic logs it, else ``timestamp`` (microseconds since boot),
plus sensor_combined's ``accelerometer_timestamp_relative`` for its accelerometer; the ``time``
column is in seconds since boot. The wind topics give the horizontal wind only (vertical wind 0);
without a wind topic (or with ``wind="none"``) the air is assumed still: airspeed = ground velocity.
Every error is one ValueError line naming the topic and field at fault.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from multirotor_gym.identification.logs import validate_log
from multirotor_gym.physics.state import quat_to_euler, quat_to_rotation
from multirotor_gym.vehicles.spec import VehicleSpec

RPM_TO_RAD_S = 2.0 * math.pi / 60.0
#: sensor_combined.accelerometer_timestamp_relative when the accelerometer sample is invalid.
RELATIVE_TIMESTAMP_INVALID = 2147483647
#: EscReport.actuator_function of Motor n is ACTUATOR_FUNCTION_MOTOR1 + n - 1 (PX4 >= 1.13).
ACTUATOR_FUNCTION_MOTOR1 = 101
MAX_PX4_MOTORS = 12
ESC_TOPIC = "esc_status"


@dataclass(frozen=True)
class Source:
    """A PX4 topic and the fields (named as pyulog flattens them) that give one quantity."""

    topic: str
    fields: tuple[str, ...]
    offset_field: str | None = None  # relative timestamp [us] added to the topic's time

    @property
    def label(self) -> str:
        return f"{self.topic}.{'/'.join(self.fields)}"


def _vec(name: str, n: int) -> tuple[str, ...]:
    return tuple(f"{name}[{i}]" for i in range(n))


_XYZ = ("x", "y", "z")
SPECIFIC_FORCE = (
    Source("sensor_combined", _vec("accelerometer_m_s2", 3), "accelerometer_timestamp_relative"),
    Source("vehicle_acceleration", _vec("xyz", 3)),
    Source("sensor_accel", _XYZ),
)
BODY_RATES = (
    Source("sensor_combined", _vec("gyro_rad", 3)),
    Source("vehicle_angular_velocity", _vec("xyz", 3)),
    Source("sensor_gyro", _XYZ),
)
ATTITUDE = (Source("vehicle_attitude", _vec("q", 4)),)
GROUND_VELOCITY = (Source("vehicle_local_position", ("vx", "vy", "vz")),)
_WIND_FIELDS = ("windspeed_north", "windspeed_east")
WIND = tuple(Source(t, _WIND_FIELDS) for t in ("wind", "wind_estimate", "estimator_wind"))
BATTERY = (Source("battery_status", ("voltage_v", "current_a")),)

#: PX4's default multicopter geometries: arm angle of Motor 1, 2, ... [deg], from forward
#: towards right (body FRD), from PX4's geometry files quad_x, quad_plus, hex_x, hex_plus.
PX4_GEOMETRIES: dict[str, tuple[float, ...]] = {
    "quad X": (45.0, 225.0, 315.0, 135.0),
    "quad +": (90.0, 270.0, 0.0, 180.0),
    "hex X": (90.0, 270.0, 330.0, 150.0, 30.0, 210.0),
    "hex +": (0.0, 180.0, 240.0, 60.0, 300.0, 120.0),
}
#: Largest arm-angle difference at which a PX4 motor counts as the same arm as a rotor [deg].
ANGLE_TOLERANCE_DEG = 15.0


@dataclass(frozen=True)
class ULogRead:
    """What `load_ulog` returns.

    Attributes:
        log: column -> array in the `logs` schema (plus roll/pitch/yaw and the optional columns).
        sources: quantity -> the PX4 topic.fields it came from.
        motor_order: the PX4 motor number of each rotor of the vehicle.
        window: (t0, t1) [s since boot], the overlap of the topics that was resampled.
        rate: the resampling rate [Hz].
        notes: assumptions taken and optional data left out (one line each).
    """

    log: dict[str, np.ndarray]
    sources: dict[str, str]
    motor_order: tuple[int, ...]
    window: tuple[float, float]
    rate: float
    notes: list[str] = field(default_factory=list)


def _arm_angles(xy: np.ndarray) -> np.ndarray:
    return np.degrees(np.arctan2(xy[:, 1], xy[:, 0])) % 360.0


def _match_arms(ours: np.ndarray, theirs: np.ndarray) -> tuple[int, ...] | None:
    """1-based index into ``theirs`` of the arm angle nearest each of ``ours``, if a bijection within tolerance."""
    diff = np.abs((ours[:, None] - theirs[None, :] + 180.0) % 360.0 - 180.0)
    best = np.argmin(diff, axis=1)
    if np.any(diff[np.arange(ours.size), best] > ANGLE_TOLERANCE_DEG) or np.unique(best).size != ours.size:
        return None
    return tuple(int(b) + 1 for b in best)


def _param_geometry(params: Mapping[str, float], n: int) -> np.ndarray | None:
    """(n, 2) PX4 motor positions (x fwd, y right) from CA_ROTOR{i}_PX/PY, if the log holds them for n motors."""
    if int(params.get("CA_ROTOR_COUNT", -1)) != n:
        return None
    keys = [(f"CA_ROTOR{i}_PX", f"CA_ROTOR{i}_PY") for i in range(n)]
    if not all(kx in params and ky in params for kx, ky in keys):
        return None
    return np.array([[float(params[kx]), float(params[ky])] for kx, ky in keys])


def px4_motor_order(spec: VehicleSpec, params: Mapping[str, float] | None = None) -> tuple[int, ...]:
    """The PX4 motor number (1-based) of each rotor of ``spec``, matched by arm angle.

    PX4's motor positions come from the log's control-allocation parameters
    (CA_ROTOR_COUNT, CA_ROTOR{i}_PX/PY for Motor i+1, PX4 >= 1.14) when ``params`` holds them,
    else from the default geometry with the vehicle's rotor count (`PX4_GEOMETRIES`).
    For the quad_x presets (rotor 1 front-right, numbered clockwise) this is (1, 4, 2, 3).

    Raises ValueError when no geometry matches every rotor within `ANGLE_TOLERANCE_DEG`."""
    n = spec.num_rotors
    ours = _arm_angles(spec.rotor_positions[:, :2])
    xy = _param_geometry(params or {}, n)
    if xy is not None:
        order = _match_arms(ours, _arm_angles(xy))
        if order is None:
            raise ValueError(
                f"motor_order='px4': the log's CA_ROTOR*_PX/PY arm angles {np.round(_arm_angles(xy), 1).tolist()} deg "
                f"do not match the vehicle's {np.round(ours, 1).tolist()} deg; give motor_order explicitly"
            )
        return order
    for angles in PX4_GEOMETRIES.values():
        if len(angles) == n:
            order = _match_arms(ours, np.array(angles))
            if order is not None:
                return order
    raise ValueError(
        f"motor_order='px4': the vehicle's arm angles {np.round(ours, 1).tolist()} deg match no PX4 default "
        f"geometry with {n} rotors ({', '.join(k for k, v in PX4_GEOMETRIES.items() if len(v) == n) or 'none'}) "
        f"and the log has no CA_ROTOR*_PX/PY; give motor_order as the PX4 motor number of each rotor"
    )


def parse_motor_order(motor_order, n_rotors: int) -> tuple[int, ...] | None:
    """``motor_order`` as a tuple of PX4 motor numbers, or None for "px4" (derived by `px4_motor_order`).

    Accepts "px4", a sequence of ints, or a comma-separated string ("1,4,2,3"); raises ValueError
    unless it lists ``n_rotors`` distinct motor numbers in 1..12."""
    if isinstance(motor_order, str):
        if motor_order.strip().lower() == "px4":
            return None
        try:
            motor_order = [int(s) for s in motor_order.split(",")]
        except ValueError:
            raise ValueError(
                f"motor_order must be 'px4' or {n_rotors} comma-separated PX4 motor numbers, got {motor_order!r}"
            ) from None
    try:
        order = tuple(int(m) for m in motor_order)
    except (TypeError, ValueError):
        raise ValueError(
            f"motor_order must be 'px4' or a sequence of {n_rotors} integers, got {motor_order!r}"
        ) from None
    if (
        len(order) != n_rotors
        or len(set(order)) != n_rotors
        or any(m < 1 or m > MAX_PX4_MOTORS for m in order)
        or any(m != x for m, x in zip(order, motor_order))
    ):
        raise ValueError(
            f"motor_order must list {n_rotors} distinct PX4 motor numbers in 1..{MAX_PX4_MOTORS} "
            f"(one per rotor of the vehicle), got {list(motor_order)}"
        )
    return order


@dataclass
class _Stream:
    label: str  # topic.fields, for messages
    topic: str
    fields: tuple[str, ...]
    t_us: np.ndarray  # int64 sample times [us]
    values: np.ndarray  # (n, k) float64


def _topic_times(data: dict[str, np.ndarray], offset_field: str | None) -> np.ndarray:
    t = data["timestamp"].astype(np.int64)
    if "timestamp_sample" in data and np.all(data["timestamp_sample"] > 0):
        t = data["timestamp_sample"].astype(np.int64)
    if offset_field is not None and offset_field in data:
        rel = data[offset_field].astype(np.int64)
        t = t + np.where(rel == RELATIVE_TIMESTAMP_INVALID, 0, rel)
    return t


def _stream(topics, src: Source, fields: Sequence[str] | None = None, label: str | None = None) -> _Stream:
    data = topics[src.topic]
    fields = tuple(src.fields if fields is None else fields)
    values = np.stack([np.asarray(data[f], dtype=np.float64) for f in fields], axis=1)
    return _Stream(label or src.label, src.topic, fields, _topic_times(data, src.offset_field), values)


def _lacking(topics, src: Source) -> list[str]:
    """What of ``src`` the log lacks ([] if nothing)."""
    if src.topic not in topics:
        return [f"{src.topic} (topic not logged)"]
    return [f"{src.topic}.{f}" for f in src.fields if f not in topics[src.topic]]


def _pick(topics, sources: Sequence[Source], what: str, missing: list[str]) -> Source | None:
    lacks = []
    for src in sources:
        lack = _lacking(topics, src)
        if not lack:
            return src
        lacks.append(", ".join(lack))
    missing.append(f"{what}: {' or '.join(lacks)}")
    return None


def _esc_slots(esc: dict[str, np.ndarray], motors: Sequence[int]) -> tuple[dict[int, int], str]:
    """PX4 motor number -> esc_status slot: by esc[s].actuator_function where ESCs report it, else slot = motor - 1."""
    by_function: dict[int, int] = {}
    s = 0
    while f"esc[{s}].esc_rpm" in esc:
        fn = esc.get(f"esc[{s}].actuator_function")
        if fn is not None:
            vals = np.unique(fn)
            m = int(vals[0]) - ACTUATOR_FUNCTION_MOTOR1 + 1
            if vals.size == 1 and 1 <= m <= MAX_PX4_MOTORS:
                by_function.setdefault(m, s)
        s += 1
    if by_function:
        return by_function, "esc[s].actuator_function"
    return {m: m - 1 for m in motors}, "slot s = motor - 1"


def _check_stream(path: str, st: _Stream) -> None:
    if st.t_us.size < 2:
        raise ValueError(f"{path}: topic {st.topic!r} has {st.t_us.size} sample(s), needs >= 2 to interpolate")
    dt = np.diff(st.t_us)
    if np.any(dt <= 0):
        k = int(np.flatnonzero(dt <= 0)[0]) + 1
        raise ValueError(
            f"{path}: topic {st.topic!r} timestamps must be strictly increasing; sample {k} "
            f"({int(st.t_us[k])} us) <= sample {k - 1} ({int(st.t_us[k - 1])} us)"
        )


def _used(st: _Stream, t: np.ndarray) -> slice:
    """The samples of ``st`` that linear interpolation at times ``t`` (inside its span) reads."""
    lo = max(int(np.searchsorted(st.t_us, t[0], side="right")) - 1, 0)
    hi = min(int(np.searchsorted(st.t_us, t[-1], side="left")), st.t_us.size - 1)
    return slice(lo, hi + 1)


def _check_finite(path: str, st: _Stream, t: np.ndarray) -> None:
    used = _used(st, t)
    bad = ~np.isfinite(st.values[used])
    if np.any(bad):
        k, j = (int(i) for i in np.argwhere(bad)[0])
        k += used.start
        raise ValueError(
            f"{path}: topic {st.topic!r} field {st.fields[j]!r} is NaN or inf at sample {k} "
            f"(t = {st.t_us[k] * 1e-6:.6f} s), inside the resampled window (must be finite)"
        )


def _interp(st: _Stream, t: np.ndarray) -> np.ndarray:
    """Linear interpolation of every field of ``st`` at times ``t`` [us] (times relative to the first sample)."""
    x = (st.t_us - st.t_us[0]).astype(np.float64)
    xi = t - float(st.t_us[0])
    return np.stack([np.interp(xi, x, st.values[:, j]) for j in range(st.values.shape[1])], axis=1)


def _sign_continuous(q: np.ndarray) -> np.ndarray:
    """Quaternion samples with signs flipped so that consecutive ones have a dot product >= 0
    (q and -q are the same attitude; interpolating across a flip would pass through zero)."""
    dots = np.einsum("ij,ij->i", q[1:], q[:-1])
    flips = np.concatenate([[1.0], np.where(dots < 0, -1.0, 1.0)])
    return q * np.cumprod(flips)[:, None]


def _spin_note(spec: VehicleSpec, params: Mapping[str, float], order: Sequence[int]) -> str | None:
    """A note when the log's CA_ROTOR*_KM signs (> 0: counter-clockwise) disagree with ``spec.spin_directions``."""
    keys = [f"CA_ROTOR{m - 1}_KM" for m in order]
    if not all(k in params for k in keys):
        return None
    px4_sigma = np.array([-1.0 if float(params[k]) > 0 else 1.0 for k in keys])
    wrong = [i + 1 for i in range(len(order)) if px4_sigma[i] != spec.spin_directions[i]]
    if not wrong:
        return None
    return (
        f"spin directions of rotor(s) {wrong} differ between the vehicle and the log's CA_ROTOR*_KM; "
        f"the fit uses the vehicle's (choose a vehicle whose spin_directions match the aircraft)"
    )


def _optional(path, topics, slots, order, t, log, sources, notes) -> None:
    """Per-rotor ESC voltages/currents and the battery pack's, where logged, finite and covering the window."""
    esc = topics[ESC_TOPIC]
    for col, name in (("voltage", "esc_voltage"), ("current", "esc_current")):
        fields = tuple(f"esc[{slots[m]}].{name}" for m in order)
        if not all(f in esc for f in fields):
            continue
        st = _stream(topics, Source(ESC_TOPIC, fields))
        used = st.values[_used(st, t)]
        if not np.all(np.isfinite(used)) or not np.any(used):
            notes.append(f"{ESC_TOPIC} {name} left out (not reported: zero, NaN or inf)")
            continue
        values = _interp(st, t)
        for i in range(len(order)):
            log[f"{col}_{i + 1}"] = values[:, i]
        sources[f"rotor {col}s"] = st.label
    src = BATTERY[0]
    if _lacking(topics, src):
        return
    st = _stream(topics, src)
    covers = st.t_us.size >= 2 and np.all(np.diff(st.t_us) > 0) and st.t_us[0] <= t[0] and st.t_us[-1] >= t[-1]
    if not covers or not np.all(np.isfinite(st.values[_used(st, t)])):
        notes.append(f"{src.topic} left out (does not cover the window, is not increasing in time, or is not finite)")
        return
    values = _interp(st, t)
    log["battery_voltage"], log["battery_current"] = values[:, 0], values[:, 1]
    sources["battery"] = src.label


def _read_topics(path: Path, instance: int) -> tuple[dict[str, dict[str, np.ndarray]], dict[str, float], bool]:
    """Topic name -> field -> samples (instance ``instance``), the initial parameters, and pyulog's corruption flag."""
    try:
        from pyulog import ULog
        from pyulog.exceptions import ULogException
    except ImportError:
        raise ImportError("reading ULog files needs pyulog: pip install 'multirotor-gym[identify]'") from None

    groups = (SPECIFIC_FORCE, BODY_RATES, ATTITUDE, GROUND_VELOCITY, WIND, BATTERY)
    names = sorted({s.topic for group in groups for s in group} | {ESC_TOPIC})
    try:
        ulog = ULog(str(path), message_name_filter_list=names)
    except ULogException as exc:
        raise ValueError(f"{path}: not a readable ULog file ({exc})") from None
    topics = {d.name: d.data for d in ulog.data_list if d.multi_id == instance}
    return topics, dict(ulog.initial_parameters), bool(ulog.file_corruption)


def load_ulog(
    path: str | Path,
    spec: VehicleSpec,
    *,
    motor_order: str | Sequence[int] = "px4",
    rate: float = 100.0,
    wind: str = "auto",
    min_duration: float = 1.0,
    instance: int = 0,
) -> ULogRead:
    """Read a PX4 ULog, map its topics to the `logs` schema for ``spec`` and resample it uniformly.

    Args:
        spec: the vehicle (its rotor count and layout set the rotor columns and ``motor_order``).
        motor_order: "px4" (`px4_motor_order`), or the PX4 motor number of each rotor of ``spec``
            in its rotor order, e.g. (1, 4, 2, 3) for quad_x: omega_i comes from PX4 motor
            ``motor_order[i - 1]``.
        rate: resampling rate [Hz], > 0.
        wind: "auto" (use wind / wind_estimate / estimator_wind if logged, else still air) or
            "none" (still air: airspeed = ground velocity).
        min_duration: shortest overlap of the topics accepted [s], > 0.
        instance: the multi-instance id of every topic read (0: the first one).

    Raises FileNotFoundError, or ValueError (one line) for: an unreadable file, missing topics or
    fields (all named), a topic whose timestamps are not strictly increasing, NaN/inf in a sample
    used, an overlap shorter than ``min_duration``, and the checks of `logs.validate_log`.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"log file not found: {path}")
    if isinstance(rate, bool) or not isinstance(rate, (int, float)) or not (math.isfinite(rate) and rate > 0):
        raise ValueError(f"rate must be a finite number > 0 Hz, got {rate!r}")
    if wind not in ("auto", "none"):
        raise ValueError(f"wind must be 'auto' or 'none', got {wind!r}")
    if not (isinstance(min_duration, (int, float)) and math.isfinite(min_duration) and min_duration > 0):
        raise ValueError(f"min_duration must be a finite number > 0 s, got {min_duration!r}")
    n = spec.num_rotors
    order = parse_motor_order(motor_order, n)
    src = str(path)
    topics, params, corrupt = _read_topics(path, instance)
    notes: list[str] = ["pyulog found the file corrupt in places: data may be missing"] if corrupt else []
    if order is None:
        order = px4_motor_order(spec, params)
        origin = "the log's CA_ROTOR*_PX/PY" if _param_geometry(params, n) is not None else "PX4's default geometry"
        notes.append(f"motor_order {list(order)} (PX4 motor of rotors 1..{n}) from {origin}")
    spin = _spin_note(spec, params, order)
    if spin:
        notes.append(spin)

    missing: list[str] = []
    picks = {
        "specific force": _pick(topics, SPECIFIC_FORCE, "specific force", missing),
        "body rates": _pick(topics, BODY_RATES, "body rates", missing),
        "attitude": _pick(topics, ATTITUDE, "attitude", missing),
        "ground velocity": _pick(topics, GROUND_VELOCITY, "ground velocity", missing),
    }
    slots: dict[int, int] = {}
    slot_rule = ""
    if ESC_TOPIC not in topics:
        missing.append(f"rotor speeds: {ESC_TOPIC} (topic not logged)")
    else:
        esc = topics[ESC_TOPIC]
        slots, slot_rule = _esc_slots(esc, order)
        fn = ACTUATOR_FUNCTION_MOTOR1 - 1
        lack = [f"motor {m} (no ESC has actuator_function {fn + m})" for m in order if m not in slots]
        lack += [f"{ESC_TOPIC}.{f}" for m in order if m in slots and (f := f"esc[{slots[m]}].esc_rpm") not in esc]
        if lack:
            missing.append(f"rotor speeds: {', '.join(lack)}")
    if missing:
        raise ValueError(f"{src}: missing PX4 topic(s)/field(s): {'; '.join(missing)}")

    streams = {k: _stream(topics, s) for k, s in picks.items()}
    streams["rotor speeds"] = _stream(topics, Source(ESC_TOPIC, tuple(f"esc[{slots[m]}].esc_rpm" for m in order)))
    wind_src = next((s for s in WIND if not _lacking(topics, s)), None) if wind == "auto" else None
    if wind_src is not None:
        streams["wind"] = _stream(topics, wind_src)
    else:
        why = "no wind topic logged" if wind == "auto" else "wind='none'"
        notes.append(f"{why}: still air assumed (airspeed = ground velocity)")
    for st in streams.values():
        _check_stream(src, st)

    starts = {k: int(st.t_us[0]) for k, st in streams.items()}
    ends = {k: int(st.t_us[-1]) for k, st in streams.items()}
    t0, t1 = max(starts.values()), min(ends.values())
    if (t1 - t0) * 1e-6 < min_duration:
        late, early = max(starts, key=starts.get), min(ends, key=ends.get)
        raise ValueError(
            f"{src}: the topics overlap for {max(t1 - t0, 0) * 1e-6:.3f} s only ({streams[late].topic} starts at "
            f"{t0 * 1e-6:.3f} s, {streams[early].topic} ends at {t1 * 1e-6:.3f} s), need >= {min_duration} s"
        )
    step_us = 1e6 / rate
    t = t0 + np.arange(int(math.floor((t1 - t0) / step_us + 1e-9)) + 1) * step_us  # [us], float
    streams["attitude"].values = _sign_continuous(streams["attitude"].values)
    res = {}
    for k, st in streams.items():
        _check_finite(src, st, t)
        res[k] = _interp(st, t)

    q = res["attitude"]
    norm = np.linalg.norm(q, axis=1)
    if np.any(norm < 1e-6):
        k = int(np.flatnonzero(norm < 1e-6)[0])
        raise ValueError(f"{src}: topic 'vehicle_attitude' field 'q' is a zero quaternion at t = {t[k] * 1e-6:.6f} s")
    q = q / norm[:, None]
    v_rel = res["ground velocity"].copy()
    if "wind" in res:
        v_rel[:, :2] -= res["wind"]
    v_body = np.einsum("nji,nj->ni", quat_to_rotation(q), v_rel)  # R^T (v - wind): NED -> body FRD
    euler = quat_to_euler(q)
    rotor = np.abs(res["rotor speeds"]) * RPM_TO_RAD_S

    log: dict[str, np.ndarray] = {"time": t * 1e-6}
    for j, c in enumerate(("ax", "ay", "az")):
        log[c] = res["specific force"][:, j]
    for j, c in enumerate(("p", "q", "r")):
        log[c] = res["body rates"][:, j]
    for j, c in enumerate(("u", "v", "w")):
        log[c] = v_body[:, j]
    for i in range(n):
        log[f"omega_{i + 1}"] = rotor[:, i]
    for j, c in enumerate(("roll", "pitch", "yaw")):
        log[c] = euler[:, j]
    sources = {k: st.label for k, st in streams.items()}
    sources["rotor order"] = f"rotors 1..{n} <- PX4 motors {list(order)}; ESC slot by {slot_rule}"
    _optional(src, topics, slots, order, t, log, sources, notes)
    return ULogRead(
        log=validate_log(log, n, source=src),
        sources=sources,
        motor_order=tuple(order),
        window=(t0 * 1e-6, t1 * 1e-6),
        rate=float(rate),
        notes=notes,
    )


def read_ulog(path: str | Path, spec: VehicleSpec, **options) -> dict[str, np.ndarray]:
    """`load_ulog`'s log only (column -> array, as `logs.read_csv` returns)."""
    return load_ulog(path, spec, **options).log


__all__ = [
    "PX4_GEOMETRIES",
    "RPM_TO_RAD_S",
    "ULogRead",
    "load_ulog",
    "parse_motor_order",
    "px4_motor_order",
    "read_ulog",
]
