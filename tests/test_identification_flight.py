"""Flight tests in the simulator (identification.flight_test) and identification from their logs
(identification.flight_study), end to end through the CSV and the CLI."""

from __future__ import annotations

import math

import numpy as np
import pytest

from multirotor_gym.identification.flight_study import (
    fit_flight_logs,
    flight_data,
    flight_study,
    open_loop_comparison,
)
from multirotor_gym.identification.flight_test import (
    VIRTUAL_INPUTS,
    SensorModel,
    fly_flight_test,
    replay_voltages,
    virtual_amplitudes,
)
from multirotor_gym.identification.logs import read_csv, write_csv
from multirotor_gym.identification.multisine import design_multisine
from multirotor_gym.physics import mixer, rotor_wrench
from multirotor_gym.physics.models import coefficient_mask
from multirotor_gym.vehicles import presets
from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES

SPEC = presets.quad_x()
#: Model 3 coefficients acting on forces (which the accelerometer measures exactly).
FORCE_TERMS = ("CHmux", "CHmu0mux", "CHmuxmuz", "CT0", "CTmu0", "CTmux2", "CTmuz")


def _columns(log, names):
    return np.stack([log[c] for c in names], axis=1)


@pytest.fixture(scope="module")
def multisine():
    return design_multisine(4, 6.0, (0.2, 4.0), virtual_amplitudes(SPEC, 0.05), names=VIRTUAL_INPUTS)


@pytest.fixture(scope="module")
def model3_flights(multisine):
    """Model 3 truth (its wrench is exactly H theta), hover and 8 m/s, one period each."""
    return [fly_flight_test(SPEC, multisine, 6.0, airspeed=v, lead_in=1.0, model="model3") for v in (0.0, 8.0)]


def _truth_model3() -> dict[str, float]:
    values = SPEC.coefficients.to_array() * coefficient_mask("model3")
    return dict(zip(COEFFICIENT_NAMES, values))


def test_virtual_amplitudes_move_each_rotor_by_the_fraction():
    amps = virtual_amplitudes(SPEC, 0.05)
    pinv = np.linalg.pinv(mixer(SPEC))
    row = {"delta_t": 0, "delta_a": 1, "delta_e": 2, "delta_r": 3}
    om_h = 381.38  # hover speed of quad_x (tests/test_trim.py: 381.5 rad/s within 0.5 %)
    for name, a in zip(VIRTUAL_INPUTS, amps):
        e = np.zeros(4)
        e[row[name]] = a
        d_omega = pinv @ e
        assert np.max(np.abs(d_omega)) == pytest.approx(0.05 * om_h, rel=5e-3)
        np.testing.assert_allclose(mixer(SPEC) @ d_omega, e, atol=1e-9)  # it is that input and no other
    # delta_t is the mean rotor speed: every rotor moves by the same amount.
    np.testing.assert_allclose(amps[3], 0.05 * om_h, rtol=5e-3)
    with pytest.raises(ValueError, match="fraction"):
        virtual_amplitudes(SPEC, 1.5)


def test_excitation_reaches_its_own_virtual_actuator(model3_flights, multisine):
    """At hover the axes decouple: the mean rotor speed (delta_t of Eq. 30) carries the power of
    delta_t's harmonics and hardly any of the other inputs' harmonics."""
    rec = model3_flights[0]
    delta_t = rec.state[:, 13:].mean(axis=1)
    t = rec.time
    x = delta_t - delta_t.mean()

    def power(k):
        w = 2 * math.pi * k / multisine.period
        return np.abs(np.exp(-1j * np.outer(t, w)).T @ x) ** 2

    own = power(multisine.harmonics[3]).sum()
    others = sum(power(multisine.harmonics[j]).sum() for j in range(3))
    assert own > 30 * others


def test_unexcited_flight_stays_at_trim():
    from multirotor_gym.physics import trim

    rec = fly_flight_test(SPEC, lambda t: np.zeros((len(t), 4)), 1.0, airspeed=5.0, lead_in=2.0)
    assert np.max(np.abs(rec.state[:, 10:13])) < 1e-3
    np.testing.assert_allclose(rec.state[:, 3:6], np.broadcast_to(trim(SPEC, 5.0).body_velocity, (rec.time.size, 3)),
                               atol=0.02)  # fmt: skip
    np.testing.assert_allclose(np.diff(rec.time), 1 / 500)


def test_log_is_what_the_sensors_measure(model3_flights):
    """Specific force against F/m with F from the rotor-by-rotor wrench (Eqs. 15, 19-27) at the
    logged states; current against Eq. 16a; schema columns present and read back by logs.read_csv."""
    rec = model3_flights[1]
    log = rec.log()
    n = SPEC.num_rotors
    rotor = _columns(log, [f"omega_{i + 1}" for i in range(n)])
    force, _ = rotor_wrench(SPEC, _columns(log, "uvw"), _columns(log, "pqr"), rotor, np.zeros_like(rotor), "model3")
    np.testing.assert_allclose(_columns(log, ("ax", "ay", "az")), force / SPEC.mass, atol=1e-10)
    volts = _columns(log, [f"voltage_{i + 1}" for i in range(n)])
    current = _columns(log, [f"current_{i + 1}" for i in range(n)])
    np.testing.assert_allclose(current, (volts - SPEC.k_v * rotor) / SPEC.R_m, rtol=1e-12)
    assert -10.5 < np.mean(log["az"]) < -9.3  # about -g in near-level flight


def test_sensor_model_noise_and_bias():
    n = 20000
    log = {"time": np.arange(n) * 0.002, "ax": np.zeros(n), "p": np.ones(n), "omega_1": np.full(n, 1.0)}
    sens = SensorModel(std={"accel": 0.5, "rotor": 2.0}, bias={"accel": 0.1, "gyro": [0.01, 0.0, 0.0]}, seed=3)
    out = sens.apply(log, 1)
    assert np.mean(out["ax"]) == pytest.approx(0.1, abs=4 * 0.5 / math.sqrt(n))
    assert np.std(out["ax"]) == pytest.approx(0.5, rel=0.03)
    np.testing.assert_allclose(out["p"], 1.01)  # bias only
    assert np.min(out["omega_1"]) >= 0.0  # rotor speeds stay non-negative
    np.testing.assert_array_equal(out["time"], log["time"])
    np.testing.assert_array_equal(sens.apply(log, 1)["ax"], out["ax"])  # seeded
    with pytest.raises(ValueError, match="unknown sensor group 'baro'"):
        SensorModel(std={"baro": 1.0})
    with pytest.raises(ValueError, match=r"SensorModel.std\['gyro'\] must be >= 0"):
        SensorModel(std={"gyro": -1.0})


def test_noise_free_flights_recover_model3(model3_flights):
    """Model 3 truth, exact sensors. Forces come from the accelerometer exactly, and the prefilter
    is linear, so the force-axis coefficients come back to round-off of the solve (1e-6). Moments
    need omega_dot from the Savitzky-Golay smoother; its error (asserted first: under 1 % of the
    moments' spread) bounds the moment-only coefficients, which come back within 2 %."""
    logs = [r.log() for r in model3_flights]
    truth = _truth_model3()
    for log in logs:
        _, Z, _ = flight_data(SPEC, log, model="model3", prefilter_s=None, decimate=1, bias_axes=())
        n = SPEC.num_rotors
        rotor = _columns(log, [f"omega_{i + 1}" for i in range(n)])
        om = _columns(log, "pqr")
        _, m = rotor_wrench(SPEC, _columns(log, "uvw"), om, rotor, np.zeros_like(rotor), "model3")
        h = rotor @ SPEC.spin_directions  # remove the gyroscopic reaction (Eq. 25) the wrench includes
        m = m + SPEC.spin_inertia * np.stack([om[:, 1] * h, -om[:, 0] * h, 0 * h], axis=1)
        edge = (len(log["time"]) - Z.shape[0]) // 2
        err = Z[:, 3:] - m[edge : edge + Z.shape[0]]
        assert np.all(np.sqrt(np.mean(err**2, axis=0)) < 0.01 * np.std(Z[:, 3:], axis=0))
    fit = fit_flight_logs(SPEC, logs, model="model3", bias_axes=())
    est = fit.coefficients()
    for name in FORCE_TERMS:
        assert est[name] == pytest.approx(truth[name], rel=1e-6), name
    for name in ("CRmux", "CQ0"):
        assert est[name] == pytest.approx(truth[name], rel=0.02), name
    # CQmuz and CQmuz2 multiply small regressors at these trims (w dr - Delta_nu_N, Delta_nu_N^2), so
    # the same moment error moves them more: 5 % and 15 %.
    assert est["CQmuz"] == pytest.approx(truth["CQmuz"], rel=0.05)
    assert est["CQmuz2"] == pytest.approx(truth["CQmuz2"], rel=0.15)
    # CQmu0 is 0 in the truth and collinear with CQ0 at near-constant rotor speed: its share of the
    # hover torque, CQmu0 nu0 / (CQ0 R Omega_h), stays below 2 %.
    share = est.get("CQmu0", 0.0) * SPEC.nu0 / (truth["CQ0"] * SPEC.rotor_radius * 381.4)
    assert abs(share) < 0.02


def test_accelerometer_noise_estimates_cover_the_truth(model3_flights):
    """White accelerometer noise enters only the measured force (not the regressors), so the
    per-axis OLS of Z is the textbook case: over 12 noise draws its 95 % intervals cover the Model 3
    truth about 95 % of the time and the errors divided by their std have unit spread."""
    truth = _truth_model3()
    t_values, hits, total = [], 0, 0
    for draw in range(12):
        logs = [r.log(SensorModel(std={"accel": 0.05}, seed=100 * draw + k)) for k, r in enumerate(model3_flights)]
        fit = fit_flight_logs(SPEC, logs, model="model3", prefilter_s=None, decimate=1, bias_axes=(), select=False)
        z_fit = fit.identification.per_axis[2]
        true = np.array([truth[c] for c in z_fit.names])
        lo, hi = z_fit.confidence_interval(0.95).T
        hits += int(np.sum((lo <= true) & (true <= hi)))
        total += true.size
        t_values.append((z_fit.theta - true) / z_fit.std)
    assert hits >= 0.83 * total, (hits, total)  # 95 % expected; 83 % is 4 binomial sd below at 48 intervals
    spread = np.std(np.concatenate(t_values))
    assert 0.6 < spread < 1.5, spread


def test_identify_csv_on_a_simulated_flight(tmp_path, model3_flights):
    """`multirotor-gym identify csv` on a simulated flight log end to end: the TOML loads in an env
    and its force coefficients are the truth's (exact accelerometer, see above)."""
    import gymnasium as gym

    import multirotor_gym  # noqa: F401  (registers the ids)
    from multirotor_gym.identification import cli_main
    from multirotor_gym.vehicles.spec import VehicleSpec

    log = model3_flights[1].log()  # the 8 m/s flight
    path = write_csv(tmp_path / "flight.csv", log)
    assert set(read_csv(path, 4)) >= {"roll", "voltage_1", "current_4"}
    out = tmp_path / "ident.toml"
    assert cli_main(["csv", str(path), "--vehicle", "quad_x", "--out", str(out)]) == 0
    spec = VehicleSpec.from_toml(out)
    truth = _truth_model3()
    got = spec.coefficients.to_dict()
    for name in FORCE_TERMS:
        assert got[name] == pytest.approx(truth[name], rel=1e-6), name
    for name in ("CRmux", "CQ0"):  # through the smoother (test_noise_free_flights_recover_model3)
        assert got[name] == pytest.approx(truth[name], rel=0.02), name
    env = gym.make("multirotor_gym/Hover-v0", vehicle=str(out))
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(env.action_space.sample())
    assert np.all(np.isfinite(obs))
    env.close()


def test_open_loop_replay(model3_flights):
    """The truth replays its own recorded voltages to its own states exactly; a vehicle 3 % heavier
    does not, and its error grows with the horizon (open loop, no feedback)."""
    rec = model3_flights[0]
    t, xs = replay_voltages(SPEC, "model3", rec, [0, 500], 0.5)
    np.testing.assert_allclose(t[-1], 0.5)
    np.testing.assert_array_equal(xs[1, -1], rec.state[500 + 250])
    heavy = SPEC.replace(mass=SPEC.mass * 1.03)
    ol = open_loop_comparison(SPEC, "model3", heavy, "model3", rec, horizon=1.0, spacing=1.0, horizons=(0.25, 1.0))
    assert ol["replay_error"] == 0.0
    w = list(ol["nrmse"])
    assert ol["rms"][w[1]][2] > 3 * ol["rms"][w[0]][2] > 0  # w: heavier sinks faster and faster
    same = open_loop_comparison(SPEC, "model3", SPEC, "model3", rec, horizon=0.5, horizons=(0.5,))
    np.testing.assert_array_equal(same["rms"][0.5], 0.0)


def test_malformed_flight_data_give_clear_errors(model3_flights):
    log = model3_flights[0].log()
    bent = dict(log, time=log["time"] * np.linspace(1.0, 1.01, log["time"].size))
    with pytest.raises(ValueError, match="uniformly sampled"):
        flight_data(SPEC, bent)
    short = {k: v[:20] for k, v in log.items()}
    with pytest.raises(ValueError, match="log too short"):
        flight_data(SPEC, short)
    with pytest.raises(ValueError, match=r"missing column\(s\) \['omega_2'\]"):
        flight_data(SPEC, {k: v for k, v in log.items() if k != "omega_2"})
    with pytest.raises(ValueError, match="bias_axes must be among"):
        flight_data(SPEC, log, bias_axes=("Q",))
    with pytest.raises(ValueError, match="logs must hold at least one"):
        fit_flight_logs(SPEC, [])
    with pytest.raises(ValueError, match="airspeed must be in"):
        fly_flight_test(SPEC, lambda t: np.zeros((len(t), 4)), 1.0, airspeed=25.0)
    with pytest.raises(ValueError, match="speeds must be in"):
        flight_study("unused", speeds=(0.0, 30.0))


def test_cli_flight_reports_bad_options(capsys):
    from multirotor_gym.identification import cli_main

    assert cli_main(["flight", "--speeds", "0,fast"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--speeds must be numbers" in err[0]


@pytest.mark.slow
def test_flight_study_writes_its_report(tmp_path):
    """A tiny study (one short period, two speeds, Model 3 only): report, figures, TOML that loads."""
    from multirotor_gym.vehicles.spec import VehicleSpec

    res = flight_study(
        tmp_path,
        fit_models=("model3",),
        speeds=(0.0, 6.0),
        period=4.0,
        cycles=1,
        holdout_period=3.0,
        horizon=1.0,
        progress=lambda _m: None,
    )
    text = (tmp_path / "report.md").read_text()
    for heading in ("Multisine design", "model3: identification", "model3: open loop", "model3: trims", "Stage times"):
        assert heading in text
    for png in ("flight_multisine.png", "flight_tests.png", "flight_open_loop_model3.png", "flight_trims_model3.png"):
        assert (tmp_path / png).stat().st_size > 10_000
    VehicleSpec.from_toml(res["fits"]["model3"]["toml"])
    trims = res["fits"]["model3"]["trims"]
    assert trims["truth"]["success"].all()
    # Hover trims of the identified vehicle within 1 % of the truth's rotor speed (the hover flight was fitted).
    assert trims["ident"]["rotor_speed"][0] == pytest.approx(trims["truth"]["rotor_speed"][0], rel=0.01)
