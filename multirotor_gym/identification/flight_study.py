"""Identification from simulated flight tests, end to end (ours; the paper's Sec. V on flight data).

`flight_study` flies multisine flight tests (`multisine`, `flight_test`) of a truth vehicle at
several trim speeds, identifies a model from the logs the way one would from a real vehicle's
logs (`fit_flight_logs`), writes the vehicle TOML, and checks the identified vehicle against
the truth where it matters for simulation: flown open-loop on a held-out manoeuvre
(`open_loop_comparison`) and trimmed at 0-15 m/s (`trim_comparison`). The report (Markdown
and PNGs) is written by `identification.report.write_flight_report`.

Flight data pipeline (`fit_flight_logs`), per log:

1. forces and moments Z from the log: F = m (a - g), M = I omega_dot + omega x I omega
   (Eq. 25, `flight.rotor_wrench_from_log`, Savitzky-Golay derivative);
2. regressors H of the model (`workflow.regressors`, Eq. 44), plus constant bias columns for
   the axes in ``bias_axes`` (ours: an accelerometer bias is a constant force; it is kept out
   of Z, L, M, N by default, where a constant is nearly collinear with the C_T0 and C_Q0 terms
   at trim and the estimate would trade one for the other);
3. H and Z smoothed by the same linear filter (`flight.prefilter`), the edges (half a window)
   dropped, decimated;

then all logs stacked; stepwise regression per axis (`regression.stepwise`, partial F with
F_in = F_out = 4, the paper's stopping rule for flight data, Sec. V.A) picks the terms; MMR
(Eq. 48, `workflow.identify`) estimates the union of the terms picked on any axis.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from multirotor_gym.identification.flight import prefilter, rotor_wrench_from_log
from multirotor_gym.identification.logs import validate_log
from multirotor_gym.identification.regression import StepwiseResult, stepwise
from multirotor_gym.identification.workflow import AXES, Identification, identify, regressors
from multirotor_gym.physics.state import QUATERNION, RATES, VELOCITY, quat_to_euler
from multirotor_gym.vehicles.spec import VehicleSpec

__all__ = [
    "STATE_CHANNELS",
    "FlightFit",
    "fit_flight_logs",
    "flight_data",
    "flight_study",
    "open_loop_comparison",
    "trim_comparison",
]

#: States compared open-loop: body velocity [m/s], body rates [rad/s], Euler angles [rad].
STATE_CHANNELS = ("u", "v", "w", "p", "q", "r", "roll", "pitch", "yaw")


def _bias_name(axis: str) -> str:
    return f"bias_{axis}"


def flight_data(
    spec: VehicleSpec,
    log: dict[str, np.ndarray],
    *,
    model: str = "model3",
    window_s: float = 0.1,
    prefilter_s: float | None = 0.1,
    decimate: int = 5,
    bias_axes: Sequence[str] = ("X", "Y"),
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(H, Z, names) of one log (checked by `logs.validate_log`), steps 1-3 of the module doc.
    ``prefilter_s`` None: no filter."""
    log = validate_log(log, spec.num_rotors)
    bad = [a for a in bias_axes if a not in AXES]
    if bad:
        raise ValueError(f"bias_axes must be among {list(AXES)}, got {bad}")
    if int(decimate) != decimate or decimate < 1:
        raise ValueError(f"decimate must be an integer >= 1, got {decimate}")
    n = spec.num_rotors
    Z = rotor_wrench_from_log(spec, log, window_s=window_s, airframe=model != "model3")
    v_air = np.stack([log["u"], log["v"], log["w"]], axis=1)
    omega = np.stack([log["p"], log["q"], log["r"]], axis=1)
    rotor = np.stack([log[f"omega_{i + 1}"] for i in range(n)], axis=1)
    H, names = regressors(spec, v_air, omega, rotor, model=model)
    if bias_axes:
        B = np.zeros((H.shape[0], 6, len(bias_axes)))
        for j, a in enumerate(bias_axes):
            B[:, AXES.index(a), j] = 1.0
        H = np.concatenate([H, B], axis=2)
        names = names + [_bias_name(a) for a in bias_axes]
    if prefilter_s:
        H = prefilter(log["time"], H, prefilter_s)
        Z = prefilter(log["time"], Z, prefilter_s)
    h = float(np.mean(np.diff(log["time"])))
    edge = int(round(max(window_s, prefilter_s or 0.0) / h)) // 2 + 1
    if H.shape[0] <= 2 * edge:
        raise ValueError(f"log too short ({H.shape[0]} rows) for {window_s} s smoothing windows")
    keep = slice(edge, H.shape[0] - edge, int(decimate))
    return H[keep], Z[keep], names


@dataclass(frozen=True)
class FlightFit:
    """Result of `fit_flight_logs`.

    Attributes:
        identification: the MMR fit on the selected terms (per-axis OLS, MMR; no FSOA).
        candidates: every term offered (model terms + bias columns).
        selected: the terms kept (picked by stepwise on at least one axis).
        stepwise: the stepwise result of each axis (X, Y, Z, L, M, N); empty without selection.
        axis_candidates: the terms offered to each axis (its nonzero columns of H).
        n_rows: samples used (after edges and decimation, all logs).
    """

    identification: Identification
    candidates: list[str]
    selected: list[str]
    stepwise: list[StepwiseResult]
    axis_candidates: list[list[str]]
    n_rows: int

    @property
    def dropped(self) -> list[str]:
        return [c for c in self.candidates if c not in self.selected]

    def coefficients(self) -> dict[str, float]:
        """Identified rotor coefficients (bias terms left out); dropped terms are 0."""
        est = self.identification.coefficients()
        out = {c: 0.0 for c in self.candidates if not c.startswith("bias_")}
        out.update({c: v for c, v in est.items() if not c.startswith("bias_")})
        return out

    def biases(self) -> dict[str, float]:
        return {c: v for c, v in self.identification.coefficients().items() if c.startswith("bias_")}


def fit_flight_logs(
    spec: VehicleSpec,
    logs: Sequence[dict[str, np.ndarray]],
    *,
    model: str = "model3",
    window_s: float = 0.1,
    prefilter_s: float | None = 0.1,
    decimate: int = 5,
    bias_axes: Sequence[str] = ("X", "Y"),
    select: bool = True,
    f_in: float = 4.0,
    progress: Callable[[str], None] | None = None,
) -> FlightFit:
    """Identify ``model`` from flight logs (module doc); ``select`` False skips stepwise."""
    if not logs:
        raise ValueError("logs must hold at least one flight log")
    say = progress or (lambda _m: None)
    parts = [
        flight_data(
            spec, log, model=model, window_s=window_s, prefilter_s=prefilter_s, decimate=decimate, bias_axes=bias_axes
        )
        for log in logs
    ]
    names = parts[0][2]
    H = np.concatenate([p[0] for p in parts])
    Z = np.concatenate([p[1] for p in parts])
    steps: list[StepwiseResult] = []
    chosen: set[str] = set()
    offered: list[list[str]] = []
    for i, axis in enumerate(AXES):
        cols = np.flatnonzero(np.any(H[:, i, :] != 0, axis=0))
        nm = [names[j] for j in cols]
        offered.append(nm)
        if select:
            res = stepwise(H[:, i, cols], Z[:, i], nm, criterion="F", f_in=f_in, f_out=f_in)
            say(f"axis {axis}: stepwise kept {len(res.selected)} of {len(nm)} ({', '.join(res.selected)})")
            steps.append(res)
            chosen.update(res.selected)
        else:
            chosen.update(nm)
    keep = [j for j, c in enumerate(names) if c in chosen]
    sel = [names[j] for j in keep]
    ident = identify(H[..., keep], Z, sel, order=False, nonnegative=("CQ0",), progress=say)
    return FlightFit(
        identification=ident,
        candidates=list(names),
        selected=sel,
        stepwise=steps,
        axis_candidates=offered,
        n_rows=H.shape[0],
    )


def _channels(states: np.ndarray) -> np.ndarray:
    """(..., 9) of `STATE_CHANNELS` from states (..., 13+N)."""
    eul = quat_to_euler(states[..., QUATERNION])
    return np.concatenate([states[..., VELOCITY], states[..., RATES], eul], axis=-1)


def open_loop_comparison(
    truth: VehicleSpec,
    truth_model: str,
    ident: VehicleSpec,
    ident_model: str,
    record,
    *,
    horizon: float = 1.5,
    spacing: float = 0.5,
    horizons: Sequence[float] = (0.5, 1.0, 1.5),
) -> dict:
    """Both vehicles flown open-loop on the recorded voltages of ``record`` (a held-out
    `flight_test.FlightRecord` of the truth), from the recorded true state at start times
    ``spacing`` apart, ``horizon`` seconds each (`flight_test.replay_voltages`).

    Per channel and for each h in ``horizons``, over all windows and times up to h: NRMSE
    (Eq. 40: RMS(identified - truth) / range(truth)) and the RMS error in the channel's units.
    Returns {"t", "truth", "ident" (channels, (W, L + 1, 9)), "nrmse" {h: (9,)}, "rms" {h: (9,)},
    "starts", "start_times", "replay_error" (max |truth replay - record|, a check of the replay
    itself: 0 when the truth replays its own flight)}.
    """
    from multirotor_gym.identification.flight_test import replay_voltages

    L = int(round(horizon * record.log_hz))
    step_idx = max(1, int(round(spacing * record.log_hz)))
    starts = np.arange(0, record.time.size - L - 1, step_idx)
    if starts.size == 0:
        raise ValueError(f"record ({record.time[-1]:.2f} s) shorter than the horizon {horizon} s")
    t, xs_truth = replay_voltages(truth, truth_model, record, starts, horizon)
    _, xs_ident = replay_voltages(ident, ident_model, record, starts, horizon)
    rec_windows = record.state[starts[:, None] + np.arange(L + 1)[None, :]]
    ct, ci = _channels(xs_truth), _channels(xs_ident)
    err = ci - ct
    err[..., 8] = np.angle(np.exp(1j * err[..., 8]))  # yaw difference wrapped to (-pi, pi]
    nr, rms = {}, {}
    for h in horizons:
        k = int(round(h * record.log_hz)) + 1
        span = np.ptp(ct[:, :k].reshape(-1, ct.shape[-1]), axis=0)
        rms[float(h)] = np.sqrt(np.mean(err[:, :k] ** 2, axis=(0, 1)))
        nr[float(h)] = rms[float(h)] / np.where(span > 0, span, np.nan)
    return {
        "t": t,
        "truth": ct,
        "ident": ci,
        "nrmse": nr,
        "rms": rms,
        "starts": starts,
        "start_times": record.time[starts],
        "replay_error": float(np.max(np.abs(xs_truth - rec_windows))),
    }


def trim_comparison(
    truth: VehicleSpec,
    truth_model: str,
    ident: VehicleSpec,
    ident_model: str,
    speeds=tuple(range(16)),
    reference: tuple[VehicleSpec, str] | None = None,
) -> dict:
    """Level trims (`physics.trim`) of both vehicles (and of an optional ``reference`` (spec,
    model)) at ``speeds`` [m/s]: pitch [deg], mean rotor speed [rad/s], mean voltage [V], total
    thrust [N], success flags, under the keys "truth", "ident" (and "reference")."""
    from multirotor_gym.physics.trim import trim

    out: dict = {"speed": np.asarray(speeds, dtype=np.float64)}
    cases = [("truth", truth, truth_model), ("ident", ident, ident_model)]
    if reference is not None:
        cases.append(("reference", *reference))
    for label, spec, model in cases:
        rows = [trim(spec, float(v), 0.0, model) for v in speeds]
        out[label] = {
            "pitch_deg": np.array([math.degrees(r.pitch) for r in rows]),
            "rotor_speed": np.array([float(np.mean(r.rotor_speed)) for r in rows]),
            "voltage": np.array([float(np.mean(r.voltage)) for r in rows]),
            "thrust": np.array([r.thrust for r in rows]),
            "success": np.array([r.success for r in rows]),
        }
    return out


def flight_study(
    out: str | Path,
    *,
    vehicle: str | VehicleSpec = "quad_x",
    truth_model: str = "model1",
    fit_models: Sequence[str] = ("model3", "model1"),
    speeds: Sequence[float] = (0.0, 5.0, 10.0),
    period: float = 10.0,
    cycles: int = 2,
    band: tuple[float, float] = (0.2, 4.0),
    fraction: float = 0.05,
    holdout_speed: float = 7.5,
    holdout_period: float = 7.0,
    horizon: float = 1.5,
    sensors: str = "typical",
    plots: bool = True,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """Multisine flight tests of ``vehicle`` (flown with ``truth_model``) at ``speeds``; each of
    ``fit_models`` identified from the same logs, written as a TOML, flown open-loop on a held-out
    manoeuvre beside the truth and trimmed at 0-15 m/s. Writes ``report.md``, PNGs, the logs as
    CSV and ``identified_<vehicle>_<model>.toml`` into ``out``. ``sensors``: "typical"
    (`flight_test.SensorModel.typical`) or "none". Returns the numbers and the stage times.

    Model 3 is the paper's choice (Sec. IV: airframe lumped into the rotors, constant inflow);
    Model 1 is the truth's own structure, fitted with the airframe wrench of the base vehicle
    taken as known (subtracted from the data, Assumption 5), so it shows what the pipeline
    recovers when the structure is right."""
    from multirotor_gym.identification.export import write_vehicle_toml
    from multirotor_gym.identification.flight_test import (
        VIRTUAL_INPUTS,
        SensorModel,
        fly_flight_test,
        virtual_amplitudes,
    )
    from multirotor_gym.identification.logs import write_csv
    from multirotor_gym.identification.multisine import design_multisine
    from multirotor_gym.identification.report import write_flight_report
    from multirotor_gym.physics.models import check_model
    from multirotor_gym.vehicles import get_vehicle
    from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES

    if sensors not in ("typical", "none"):
        raise ValueError(f"sensors must be 'typical' or 'none', got {sensors!r}")
    if int(cycles) != cycles or cycles < 1:
        raise ValueError(f"cycles must be an integer >= 1, got {cycles}")
    if not fit_models:
        raise ValueError("fit_models must name at least one model")
    if not speeds:
        raise ValueError("speeds must hold at least one airspeed")
    for name, v in [("speeds", x) for x in speeds] + [("holdout_speed", holdout_speed)]:
        if not (math.isfinite(v) and 0.0 <= v <= 18.0):
            raise ValueError(f"{name} must be in [0, 18] m/s (the trim envelope), got {v}")
    if not (math.isfinite(horizon) and horizon > 0 and horizon < 2 * holdout_period):
        raise ValueError(f"horizon must be in (0, {2 * holdout_period:g}) s (the held-out flight), got {horizon}")
    for m in (truth_model, *fit_models):
        check_model(m)
    say = progress or (lambda msg: print(msg, file=sys.stderr, flush=True))
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    spec = get_vehicle(vehicle)
    times: dict[str, float] = {}
    n_stages = 4 + 3 * len(fit_models)
    stage = iter(range(1, n_stages + 1))

    def tick(msg: str) -> float:
        say(f"[{next(stage)}/{n_stages}] {msg}")
        return time.perf_counter()

    t0 = tick("multisine design (Morelli: orthogonal, phase-optimised)")
    amps = virtual_amplitudes(spec, fraction)
    ms = design_multisine(4, period, band, amps, names=VIRTUAL_INPUTS)
    ms_hold = design_multisine(4, holdout_period, band, amps, names=VIRTUAL_INPUTS)
    times["design"] = time.perf_counter() - t0

    t0 = tick(f"flight tests at {', '.join(f'{v:g}' for v in speeds)} m/s ({cycles} x {period:g} s each)")
    records, logs = [], []
    for k, v in enumerate(speeds):
        rec = fly_flight_test(
            spec, ms, cycles * period, airspeed=float(v), model=truth_model, progress=lambda m: say("      " + m)
        )
        noise = SensorModel.typical(seed=seed + k) if sensors == "typical" else None
        log = rec.log(noise)
        write_csv(folder / f"flight_{v:g}ms.csv", log)
        records.append(rec)
        logs.append(log)
    times["flights"] = time.perf_counter() - t0

    t0 = tick(f"held-out manoeuvre at {holdout_speed:g} m/s (T = {holdout_period:g} s multisine)")
    hold = fly_flight_test(spec, ms_hold, 2 * holdout_period, airspeed=holdout_speed, model=truth_model)
    horizons = tuple(h for h in (0.5, 1.0, 1.5, 2.0) if h <= horizon + 1e-9) or (horizon,)
    times["holdout_flight"] = time.perf_counter() - t0

    fits: dict[str, dict] = {}
    for model in fit_models:
        t0 = tick(f"{model}: stepwise per axis, MMR, TOML")
        fit = fit_flight_logs(spec, logs, model=model, progress=lambda m: say("      " + m))
        toml = write_vehicle_toml(
            folder / f"identified_{spec.name}_{model}.toml",
            spec,
            fit.coefficients(),
            fill="zero" if model != "model1" else "base",
            airframe=model != "model3",
            name=f"{spec.name}_{model}_flight_identified",
            description=f"{spec.name} with {model} coefficients identified from simulated multisine flights",
        )
        ident_spec = VehicleSpec.from_toml(toml)
        times[f"identify_{model}"] = time.perf_counter() - t0

        t0 = tick(f"{model}: open-loop replay of the held-out manoeuvre ({horizon:g} s windows)")
        ol = open_loop_comparison(spec, truth_model, ident_spec, model, hold, horizon=horizon, horizons=horizons)
        # Reference: the truth's own coefficients in the fitted structure (what the structure
        # alone costs); none when the fitted model is the truth's.
        reference = (spec, model) if model != truth_model else None
        ol_ref = None
        if reference is not None:
            ol_ref = open_loop_comparison(spec, truth_model, spec, model, hold, horizon=horizon, horizons=horizons)
        times[f"open_loop_{model}"] = time.perf_counter() - t0

        t0 = tick(f"{model}: trims at 0-15 m/s")
        trims = trim_comparison(spec, truth_model, ident_spec, model, reference=reference)
        times[f"trims_{model}"] = time.perf_counter() - t0
        fits[model] = {"fit": fit, "toml": toml, "open_loop": ol, "open_loop_reference": ol_ref, "trims": trims}

    t0 = tick("report")
    result = {
        "spec": spec,
        "multisine": ms,
        "holdout_multisine": ms_hold,
        "records": records,
        "logs": logs,
        "holdout": hold,
        "fits": fits,
        "truth_coefficients": dict(zip(COEFFICIENT_NAMES, spec.coefficients.to_array())),
        "times": times,
        "settings": dict(
            vehicle=spec.name,
            truth_model=truth_model,
            fit_models=list(fit_models),
            speeds=list(speeds),
            period=period,
            cycles=cycles,
            band=band,
            fraction=fraction,
            holdout_speed=holdout_speed,
            holdout_period=holdout_period,
            horizon=horizon,
            sensors=sensors,
            seed=seed,
        ),
    }
    result["pngs"] = write_flight_report(folder, result, plots=plots)
    times["report"] = time.perf_counter() - t0
    say(f"wrote {folder / 'report.md'}")
    return result
