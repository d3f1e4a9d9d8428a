"""PX4 ULog flight logs: topic mapping, resampling, motor order, malformed logs, and the
`identify ulog` command on a simulated flight (logs written by tests/ulog_writer.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("pyulog")

from pyulog import ULog

from multirotor_gym.identification import cli_main
from multirotor_gym.identification.ulog import load_ulog, parse_motor_order, px4_motor_order
from multirotor_gym.vehicles import presets
from multirotor_gym.vehicles.presets import regular_layout
from tests.ulog_writer import PX4_FORMATS, write_ulog

RPM = 2 * math.pi / 60
ROLL, PITCH, YAW = 0.1, -0.2, 2.0
RATES = (0.1, -0.2, 0.3)
WIND_NE = (2.0, 1.0)
ESC_RPM = (4000, 4100, 4200, 4300)  # esc[0..3], i.e. PX4 motors 1..4
ESC_VOLT = (15.0, 15.1, 15.2, 15.3)
ESC_AMP = (10.0, 11.0, 12.0, 13.0)


def _qmul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _quaternion(roll, pitch, yaw):
    """Body FRD -> NED of yaw, then pitch, then roll, as a product of axis rotations."""
    qx = np.array([math.cos(roll / 2), math.sin(roll / 2), 0, 0])
    qy = np.array([math.cos(pitch / 2), 0, math.sin(pitch / 2), 0])
    qz = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    return _qmul(_qmul(qz, qy), qx)


def _rotation(roll, pitch, yaw):
    """The same attitude as a matrix: Rz(yaw) Ry(pitch) Rx(roll), body -> NED."""
    c, s = math.cos, math.sin
    rx = np.array([[1, 0, 0], [0, c(roll), -s(roll)], [0, s(roll), c(roll)]])
    ry = np.array([[c(pitch), 0, s(pitch)], [0, 1, 0], [-s(pitch), 0, c(pitch)]])
    rz = np.array([[c(yaw), -s(yaw), 0], [s(yaw), c(yaw), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _times(start_s, end_s, hz, jitter=(0,)):
    k = np.arange(int(round((end_s - start_s) * hz)) + 1)
    return np.rint(start_s * 1e6 + k * 1e6 / hz).astype(np.int64) + np.resize(np.array(jitter), k.size)


def _ground_velocity(t_s):
    return np.stack([np.full_like(t_s, 3.0), np.full_like(t_s, -1.0), 0.5 + (t_s - 1.0)], axis=1)


def _topics():
    """A known flight: constant rates and attitude, specific force and vertical ground speed
    linear in time, constant wind and rotor speeds. Topics start and end at different times;
    esc_status starts last (1.1 s) and ends first (2.9 s)."""
    gyro = _times(1.0, 3.0, 250, jitter=(0, 300, -200, 100))
    acc_rel = -1000  # the accelerometer sample is 1 ms older than the gyro's
    t_acc = (gyro + acc_rel) * 1e-6
    q = _quaternion(ROLL, PITCH, YAW)
    att = _times(1.0225, 3.0, 200)  # the 100 Hz grid falls midway between attitude samples
    sign = np.where(np.arange(att.size) % 2, -1.0, 1.0)  # q and -q alternate: the same attitude
    lpos = _times(1.05, 3.0, 50)
    wind = _times(0.5, 3.5, 10)
    esc = _times(1.1, 2.9, 100, jitter=(0, 700))
    bat = _times(0.5, 3.5, 10)
    v = _ground_velocity(lpos * 1e-6)
    topics = {
        "sensor_combined": {
            "timestamp": gyro,
            **{f"gyro_rad[{j}]": np.full(gyro.size, RATES[j]) for j in range(3)},
            "accelerometer_timestamp_relative": np.full(gyro.size, acc_rel),
            "accelerometer_m_s2[0]": 0.5 + 2.0 * (t_acc - 1.0),
            "accelerometer_m_s2[1]": np.full(gyro.size, -0.3),
            "accelerometer_m_s2[2]": -9.81 + 0.5 * (t_acc - 1.0),
        },
        "vehicle_attitude": {"timestamp": att, **{f"q[{j}]": sign * q[j] for j in range(4)}},
        "vehicle_local_position": {
            "timestamp": lpos + 2000,  # published 2 ms after the sample
            "timestamp_sample": lpos,
            "vx": v[:, 0],
            "vy": v[:, 1],
            "vz": v[:, 2],
        },
        "wind": {
            "timestamp": wind,
            "windspeed_north": np.full(wind.size, WIND_NE[0]),
            "windspeed_east": np.full(wind.size, WIND_NE[1]),
        },
        "esc_status": {"timestamp": esc, "esc_count": np.full(esc.size, 4)},
        "battery_status": {
            "timestamp": bat,
            "voltage_v": np.full(bat.size, 15.5),
            "current_a": np.full(bat.size, 42.0),
        },
    }
    for s in range(4):
        topics["esc_status"][f"esc[{s}].esc_rpm"] = np.full(esc.size, ESC_RPM[s])
        topics["esc_status"][f"esc[{s}].esc_voltage"] = np.full(esc.size, ESC_VOLT[s])
        topics["esc_status"][f"esc[{s}].esc_current"] = np.full(esc.size, ESC_AMP[s])
    return topics


def test_the_writer_produces_a_log_pyulog_reads(tmp_path):
    topics = _topics()
    ulog = ULog(str(write_ulog(tmp_path / "a.ulg", topics, params={"CA_ROTOR_COUNT": 4})))
    assert not ulog.file_corruption
    assert ulog.initial_parameters["CA_ROTOR_COUNT"] == 4
    esc = ulog.get_dataset("esc_status").data
    np.testing.assert_array_equal(esc["timestamp"], topics["esc_status"]["timestamp"])
    np.testing.assert_array_equal(esc["esc[3].esc_rpm"], topics["esc_status"]["esc[3].esc_rpm"])
    gyro = ulog.get_dataset("sensor_combined").data
    np.testing.assert_allclose(
        gyro["accelerometer_m_s2[0]"], topics["sensor_combined"]["accelerometer_m_s2[0]"], rtol=1e-6
    )


def test_reader_returns_the_known_flight_after_resampling(tmp_path):
    spec = presets.quad_x()
    read = load_ulog(write_ulog(tmp_path / "a.ulg", _topics()), spec, rate=100.0)
    log = read.log
    # Window: esc_status starts last (1.1 s) and ends first (2.9 s); a uniform 100 Hz grid.
    assert read.window == pytest.approx((1.1, 2.9), abs=1e-9)
    np.testing.assert_allclose(log["time"], 1.1 + 0.01 * np.arange(181), rtol=0, atol=1e-9)
    t = log["time"]
    # Linear in time -> linear interpolation is exact (float32 storage aside), at the accelerometer's own times.
    np.testing.assert_allclose(log["ax"], 0.5 + 2.0 * (t - 1.0), atol=2e-6)
    np.testing.assert_allclose(log["ay"], -0.3, atol=1e-6)
    np.testing.assert_allclose(log["az"], -9.81 + 0.5 * (t - 1.0), atol=2e-6)
    for c, rate in zip(("p", "q", "r"), RATES):
        np.testing.assert_allclose(log[c], rate, atol=1e-7)
    np.testing.assert_allclose(log["roll"], ROLL, atol=1e-6)
    np.testing.assert_allclose(log["pitch"], PITCH, atol=1e-6)
    np.testing.assert_allclose(log["yaw"], YAW, atol=1e-6)
    # Body airspeed: R^T (ground velocity at timestamp_sample - wind), R from elementary rotations.
    rel = _ground_velocity(t) - np.array([*WIND_NE, 0.0])
    body = rel @ _rotation(ROLL, PITCH, YAW)  # rows: R^T v
    for j, c in enumerate(("u", "v", "w")):
        np.testing.assert_allclose(log[c], body[:, j], atol=1e-5)
    # quad_x rotors (front-right, rear-right, rear-left, front-left) are PX4 motors 1, 4, 2, 3.
    assert read.motor_order == (1, 4, 2, 3)
    for i, slot in enumerate((0, 3, 1, 2)):
        assert log[f"omega_{i + 1}"] == pytest.approx(ESC_RPM[slot] * RPM, rel=1e-12)
        assert log[f"voltage_{i + 1}"] == pytest.approx(ESC_VOLT[slot], abs=1e-5)
        assert log[f"current_{i + 1}"] == pytest.approx(ESC_AMP[slot], abs=1e-5)
    np.testing.assert_allclose(log["battery_voltage"], 15.5)
    np.testing.assert_allclose(log["battery_current"], 42.0)
    assert read.sources["specific force"].startswith("sensor_combined.accelerometer_m_s2")
    assert read.sources["wind"].startswith("wind.")


def test_airspeed_by_hand_and_the_still_air_assumption(tmp_path):
    """Heading east (yaw 90 deg, level): forward is east and right is south, so the body
    airspeed of ground velocity (N 2, E 3) in wind (N 1, E 1) is u = 2, v = -1."""
    topics = _topics()
    q = _quaternion(0.0, 0.0, math.pi / 2)
    for j in range(4):
        topics["vehicle_attitude"][f"q[{j}]"] = np.full(topics["vehicle_attitude"]["timestamp"].size, q[j])
    n = topics["vehicle_local_position"]["timestamp"].size
    topics["vehicle_local_position"].update(vx=np.full(n, 2.0), vy=np.full(n, 3.0), vz=np.zeros(n))
    topics["wind"]["windspeed_north"][:] = 1.0
    path = write_ulog(tmp_path / "a.ulg", topics)
    log = load_ulog(path, presets.quad_x()).log
    np.testing.assert_allclose([log["u"][0], log["v"][0], log["w"][0]], [2.0, -1.0, 0.0], atol=1e-6)
    still = load_ulog(path, presets.quad_x(), wind="none")
    np.testing.assert_allclose([still.log["u"][0], still.log["v"][0]], [3.0, -2.0], atol=1e-6)
    assert any("still air" in note for note in still.notes)
    del topics["wind"]
    no_topic = load_ulog(write_ulog(tmp_path / "b.ulg", topics), presets.quad_x())
    np.testing.assert_allclose([no_topic.log["u"][0], no_topic.log["v"][0]], [3.0, -2.0], atol=1e-6)
    assert any("no wind topic" in note for note in no_topic.notes)


def test_px4_motor_order_of_the_presets():
    """From PX4's geometry files (arm angle of Motor 1, 2, ...): quad X 45, 225, 315, 135 deg;
    quad + 90, 270, 0, 180; hex X 90, 270, 330, 150, 30, 210. Our rotors start front-right
    (quad X, hex) or front (quad +) and number clockwise."""
    assert px4_motor_order(presets.quad_x()) == (1, 4, 2, 3)
    assert px4_motor_order(presets.quad_x_10in()) == (1, 4, 2, 3)
    assert px4_motor_order(presets.quad_plus()) == (3, 1, 4, 2)
    assert px4_motor_order(presets.hex_x()) == (5, 1, 4, 6, 2, 3)
    # The log's own geometry wins: motors numbered counter-clockwise from front-right.
    arm = 0.24
    params = {"CA_ROTOR_COUNT": 4}
    for i, (x, y) in enumerate([(arm, arm), (arm, -arm), (-arm, -arm), (-arm, arm)]):
        params[f"CA_ROTOR{i}_PX"], params[f"CA_ROTOR{i}_PY"] = x, y
    assert px4_motor_order(presets.quad_x(), params) == (1, 4, 3, 2)
    skewed = presets.quad_x().replace(rotor_positions=regular_layout(4, 0.34, 0.05, 65.0)[0])
    with pytest.raises(ValueError, match=r"motor_order='px4': the vehicle's arm angles .* match no PX4 default"):
        px4_motor_order(skewed)


def test_motor_order_permutes_the_rotors(tmp_path):
    spec = presets.quad_x()
    topics = _topics()
    path = write_ulog(tmp_path / "a.ulg", topics)
    log = load_ulog(path, spec, motor_order=(2, 3, 4, 1)).log
    for i, m in enumerate((2, 3, 4, 1)):
        assert log[f"omega_{i + 1}"][0] == pytest.approx(ESC_RPM[m - 1] * RPM)
    assert load_ulog(path, spec, motor_order="4,3,2,1").log["omega_1"][0] == pytest.approx(ESC_RPM[3] * RPM)
    # ESCs that report their actuator function (Motor n = 100 + n) are found by it, not by slot.
    for s in range(4):
        topics["esc_status"][f"esc[{s}].actuator_function"] = np.full(topics["esc_status"]["timestamp"].size, 104 - s)
    log = load_ulog(write_ulog(tmp_path / "b.ulg", topics), spec, motor_order=(1, 4, 2, 3)).log
    for i, m in enumerate((1, 4, 2, 3)):  # motor m sits in slot 4 - m
        assert log[f"omega_{i + 1}"][0] == pytest.approx(ESC_RPM[4 - m] * RPM)


@pytest.mark.parametrize("bad", ["1,2,3", "1,1,2,3", "0,1,2,3", "1,2,3,13", "a,b,c,d", [1, 2, 3, 4.5]])
def test_bad_motor_order_is_one_line_naming_it(bad):
    with pytest.raises(ValueError, match="motor_order must") as exc:
        parse_motor_order(bad, 4)
    assert "\n" not in str(exc.value)


def test_spin_directions_that_disagree_with_the_log_are_noted(tmp_path):
    """PX4's CA_ROTOR{i}_KM > 0 means counter-clockwise; PX4's quad X has Motor 1 (front-right)
    counter-clockwise, as quad_x_px4, while the paper's quad_x spins it clockwise."""
    params = {f"CA_ROTOR{m - 1}_KM": km for m, km in zip((1, 2, 3, 4), (0.05, 0.05, -0.05, -0.05))}
    path = write_ulog(tmp_path / "a.ulg", _topics(), params=params)
    assert not any("spin directions" in n for n in load_ulog(path, presets.quad_x(spin="px4")).notes)
    assert any("spin directions of rotor(s) [1, 2, 3, 4]" in n for n in load_ulog(path, presets.quad_x()).notes)


def _error(tmp_path, topics, **options) -> str:
    with pytest.raises(ValueError) as exc:
        load_ulog(write_ulog(tmp_path / "bad.ulg", topics), presets.quad_x(), **options)
    message = str(exc.value)
    assert "\n" not in message
    return message


def test_missing_topics_and_fields_are_all_named_in_one_line(tmp_path):
    topics = _topics()
    del topics["esc_status"]
    for name in ("accelerometer_timestamp_relative", *(f"accelerometer_m_s2[{j}]" for j in range(3))):
        del topics["sensor_combined"][name]
    formats = dict(PX4_FORMATS)  # a sensor_combined without the accelerometer
    formats["sensor_combined"] = [f for f in formats["sensor_combined"] if not f[1].startswith("accelerometer_")]
    with pytest.raises(ValueError) as exc:
        load_ulog(write_ulog(tmp_path / "m.ulg", topics, formats=formats), presets.quad_x())
    message = str(exc.value)
    assert "\n" not in message
    assert "missing PX4 topic(s)/field(s)" in message
    assert "specific force: sensor_combined.accelerometer_m_s2[0], sensor_combined.accelerometer_m_s2[1]" in message
    assert "vehicle_acceleration (topic not logged) or sensor_accel (topic not logged)" in message
    assert "rotor speeds: esc_status (topic not logged)" in message


def test_nan_inside_the_window_is_named_and_outside_is_ignored(tmp_path):
    topics = _topics()
    topics["vehicle_local_position"]["vx"][10] = np.nan
    message = _error(tmp_path, topics)
    assert "topic 'vehicle_local_position' field 'vx' is NaN or inf at sample 10" in message
    topics = _topics()
    topics["wind"]["windspeed_east"][0] = np.nan  # at 0.5 s, before the window opens at 1.1 s
    assert load_ulog(write_ulog(tmp_path / "ok.ulg", topics), presets.quad_x()).window[0] == pytest.approx(1.1)


def test_non_monotonic_timestamps_are_named(tmp_path):
    topics = _topics()
    ts = topics["vehicle_attitude"]["timestamp"]
    ts[[20, 21]] = ts[[21, 20]]
    message = _error(tmp_path, topics)
    assert f"topic 'vehicle_attitude' timestamps must be strictly increasing; sample 21 ({ts[21]} us)" in message


def test_too_short_an_overlap_is_named(tmp_path):
    topics = _topics()
    keep = topics["esc_status"]["timestamp"] >= 2_500_000
    topics["esc_status"] = {k: v[keep] for k, v in topics["esc_status"].items()}
    message = _error(tmp_path, topics)
    assert "the topics overlap for 0.400 s only (esc_status starts at 2.500 s, esc_status ends at 2.900 s)" in message
    assert "need >= 1.0 s" in message


def test_bad_options_and_files(tmp_path):
    path = write_ulog(tmp_path / "a.ulg", _topics())
    with pytest.raises(ValueError, match="rate must be a finite number > 0 Hz, got 0"):
        load_ulog(path, presets.quad_x(), rate=0)
    with pytest.raises(ValueError, match="wind must be 'auto' or 'none'"):
        load_ulog(path, presets.quad_x(), wind="estimate")
    (tmp_path / "junk.ulg").write_bytes(b"not a log at all")
    with pytest.raises(ValueError, match="not a readable ULog file"):
        load_ulog(tmp_path / "junk.ulg", presets.quad_x())
    with pytest.raises(FileNotFoundError, match="log file not found"):
        load_ulog(tmp_path / "none.ulg", presets.quad_x())


def test_cli_reports_a_malformed_ulog_in_one_line(tmp_path, capsys):
    topics = _topics()
    del topics["vehicle_attitude"]
    path = write_ulog(tmp_path / "a.ulg", topics)
    assert cli_main(["ulog", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0
    assert "attitude: vehicle_attitude (topic not logged)" in err
    assert cli_main(["ulog", str(path), "--motor-order", "1,2"]) == 2
    assert "motor_order must list 4 distinct PX4 motor numbers" in capsys.readouterr().err


def _simulated_flight(spec, seconds: float, wind):
    """A closed-loop flight of ``spec`` under Model 3 physics (cascaded controller tracking a
    velocity sweep, random voltage dither): states and state derivatives at 400 Hz."""
    from multirotor_gym.agents.controllers import CascadedController
    from multirotor_gym.physics import make_state, state_derivative, step
    from multirotor_gym.physics.trim import hover_speed_estimate

    ctrl = CascadedController(spec, control_hz=100.0, model="model3")
    x = make_state(spec.num_rotors, rotor_speed=hover_speed_estimate(spec))
    rng = np.random.default_rng(1)
    dither = np.zeros(spec.num_rotors)
    states, derivs = [], []
    for k in range(int(seconds * 100)):
        t = k / 100
        ref = {
            "velocity": [4 + 4 * np.sin(0.3 * t), 3 * np.sin(0.7 * t + 1), np.sin(1.1 * t)],
            "yaw": 0.5 * np.sin(0.4 * t),
        }
        dither = 0.9 * dither + 0.1 * rng.normal(0.0, 2.5, spec.num_rotors)
        volt = np.clip(ctrl(x, ref, wind=wind) + dither, spec.voltage_min, spec.voltage_max)
        for _ in range(4):
            states.append(x)
            derivs.append(state_derivative(spec, x, volt, wind, "model3"))
            x = step(spec, x, volt, 0.0025, 1, wind, "model3")
    return np.arange(len(states)) * 0.0025, np.array(states), np.array(derivs)


def test_identify_ulog_recovers_model3_from_a_simulated_flight(tmp_path, capsys):
    """The sensors a simulated flight implies, logged as PX4 would (IMU 200 Hz, attitude 100 Hz,
    local position 50 Hz, ESC 200 Hz with integer rpm, each topic on its own clock phase, wind
    estimate 1 Hz), fitted by `identify ulog`: the identified Model 3 coefficients are the
    vehicle's own. Not checked: CQmu0, CQmuz, CQmuz2, weakly excited by this flight (vertical
    speed within 1 m/s)."""
    from multirotor_gym.physics import quat_to_rotation
    from multirotor_gym.vehicles.spec import VehicleSpec

    spec = presets.quad_x(spin="px4")
    wind = np.array([2.0, -1.0, 0.0])
    t, X, DX = _simulated_flight(spec, 12.0, wind)
    R = quat_to_rotation(X[:, 6:10])
    v, om = X[:, 3:6], X[:, 10:13]
    f = DX[:, 3:6] - spec.gravity * R[:, 2, :] + np.cross(om, v)  # specific force: dv/dt = f + R^T g - om x v
    v_ned = np.einsum("nij,nj->ni", R, v)
    us = np.rint(t * 1e6).astype(np.int64) + 5_000_000
    imu, att, lpos, esc, wnd = (
        slice(0, None, 2),
        slice(1, None, 4),
        slice(3, None, 8),
        slice(1, None, 2),
        slice(0, None, 400),
    )
    topics = {
        "sensor_combined": {
            "timestamp": us[imu],
            **{f"gyro_rad[{j}]": om[imu, j] for j in range(3)},
            **{f"accelerometer_m_s2[{j}]": f[imu, j] for j in range(3)},
        },
        "vehicle_attitude": {"timestamp": us[att], **{f"q[{j}]": X[att, 6 + j] for j in range(4)}},
        "vehicle_local_position": {
            "timestamp": us[lpos],
            "vx": v_ned[lpos, 0],
            "vy": v_ned[lpos, 1],
            "vz": v_ned[lpos, 2],
        },
        "wind": {
            "timestamp": us[wnd],
            "windspeed_north": np.full(us[wnd].size, 2.0),
            "windspeed_east": np.full(us[wnd].size, -1.0),
        },
        "esc_status": {"timestamp": us[esc]},
    }
    for i, m in enumerate((1, 4, 2, 3)):  # rotor i is PX4 motor m, reported in ESC slot m - 1
        topics["esc_status"][f"esc[{m - 1}].esc_rpm"] = np.rint(X[esc, 13 + i] / RPM)
    path = write_ulog(tmp_path / "flight.ulg", topics)
    out = tmp_path / "identified.toml"
    assert cli_main(["ulog", str(path), "--vehicle", "quad_x_px4", "--model", "model3", "--out", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    got = VehicleSpec.from_toml(out).coefficients.to_dict()
    truth = spec.coefficients.to_dict()
    for name in ("CHmux", "CHmu0mux", "CHmuxmuz", "CT0", "CTmux2", "CTmuz"):
        assert got[name] == pytest.approx(truth[name], rel=0.01), name
    assert got["CTmu0"] == pytest.approx(truth["CTmu0"], rel=0.03)
    # Moment-only terms carry the error of the 0.1 s Savitzky-Golay derivative of the rates
    # (the same few percent as a fit of the exact states sampled at 100 Hz).
    assert got["CRmux"] == pytest.approx(truth["CRmux"], rel=0.1)
    assert got["CQ0"] == pytest.approx(truth["CQ0"], rel=0.1)
