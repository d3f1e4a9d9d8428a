"""Flight logs: CSV schema checks and forces/moments from flight data."""

from __future__ import annotations

import numpy as np
import pytest

from multirotor_gym.identification.flight import body_wrench, rotor_wrench_from_log, smooth_derivative
from multirotor_gym.identification.logs import read_csv, required_columns, write_csv
from multirotor_gym.vehicles import presets


def _log(n=400, hz=200.0):
    t = np.arange(n) / hz
    log = {"time": t}
    for k, name in enumerate(("ax", "ay", "az", "u", "v", "w")):
        log[name] = np.sin((k + 1) * t) + (name == "az") * -9.8
    log["p"], log["q"], log["r"] = np.sin(2 * t), np.cos(3 * t), 0.5 * np.sin(t)
    for i in range(4):
        log[f"omega_{i + 1}"] = 400 + 50 * np.sin((i + 1) * t)
    return log


def test_csv_round_trip(tmp_path):
    log = _log(50)
    back = read_csv(write_csv(tmp_path / "a.csv", log), 4)
    for k, v in log.items():
        np.testing.assert_allclose(back[k], v, rtol=0, atol=0)


def test_malformed_logs_name_the_problem(tmp_path):
    log = _log(20)
    missing = {k: v for k, v in log.items() if k not in ("q", "omega_3")}
    with pytest.raises(ValueError, match=r"missing column\(s\) \['q', 'omega_3'\]"):
        read_csv(write_csv(tmp_path / "m.csv", missing), 4)
    bad = dict(log, w=log["w"].copy())
    bad["w"][7] = np.nan
    with pytest.raises(ValueError, match="column 'w' has NaN or inf at row 7"):
        read_csv(write_csv(tmp_path / "n.csv", bad), 4)
    back = dict(log, time=log["time"].copy())
    back["time"][5] = back["time"][3]
    with pytest.raises(ValueError, match="'time' must be strictly increasing; row 5"):
        read_csv(write_csv(tmp_path / "t.csv", back), 4)
    (tmp_path / "x.csv").write_text(",".join(required_columns(4)) + "\n" + ",".join(["1"] * 13) + ",abc\n")
    with pytest.raises(ValueError, match="line 2, column 'omega_4': 'abc' is not a number"):
        read_csv(tmp_path / "x.csv", 4)


def test_smoother_differentiates_a_cubic_exactly():
    t = np.linspace(0, 1, 201)
    x = 2 * t**3 - t + 1
    np.testing.assert_allclose(smooth_derivative(t, x, 0.05), 6 * t**2 - 1, atol=1e-9)
    with pytest.raises(ValueError, match="uniformly sampled"):
        smooth_derivative(np.r_[t[:10], t[10:] + 0.001], x)


def test_forces_and_moments_from_flight_data():
    """Against analytic derivatives: M = I omega_dot + omega x I omega (Euler), F = m f, and
    the rotor part adds back J_z sum sigma_i [q Omega_i, -p Omega_i, dOmega_i/dt] (Eq. 25)."""
    spec = presets.quad_x()
    log = _log()
    t = log["time"]
    om = np.stack([log["p"], log["q"], log["r"]], axis=1)
    om_dot = np.stack([2 * np.cos(2 * t), -3 * np.sin(3 * t), 0.5 * np.cos(t)], axis=1)
    I = spec.inertia
    expected_m = om_dot @ I.T + np.cross(om, om @ I.T)
    W = body_wrench(spec, log, window_s=0.05)
    inner = slice(10, -10)  # the smoother's edge rows are less accurate
    np.testing.assert_allclose(W[:, :3], spec.mass * np.stack([log["ax"], log["ay"], log["az"]], 1))
    np.testing.assert_allclose(W[inner, 3:], expected_m[inner], atol=1e-5)
    rotor = np.stack([log[f"omega_{i + 1}"] for i in range(4)], axis=1)
    rotor_dot = np.stack([50 * (i + 1) * np.cos((i + 1) * t) for i in range(4)], axis=1)
    sig = spec.spin_directions
    gyro = spec.spin_inertia * np.stack([om[:, 1] * (rotor @ sig), -om[:, 0] * (rotor @ sig), rotor_dot @ sig], 1)
    Wr = rotor_wrench_from_log(spec, log, window_s=0.05)
    np.testing.assert_allclose(Wr[inner, 3:], (expected_m + gyro)[inner], atol=1e-4)


def test_cli_reports_a_malformed_log(tmp_path, capsys):
    from multirotor_gym.identification import cli_main

    log = {k: v for k, v in _log(20).items() if k != "r"}
    assert cli_main(["csv", str(write_csv(tmp_path / "b.csv", log))]) == 2
    assert "missing column(s) ['r']" in capsys.readouterr().err
