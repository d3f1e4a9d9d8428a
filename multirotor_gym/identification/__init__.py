"""System identification as the paper does it (Sections IV-V); see docs/identification.md.

Modules: `truth` (blade-element truth, Models 1-3 as truths), `design` (Table 2, I-optimal
blocks), `regression` (OLS, FSOA, stepwise, MMR), `metrics` (Eqs. 39-41, 51), `workflow`
(the Section V pipeline on `compact_regressors`), `flight` (forces/moments from logs),
`logs` (CSV schema), `ulog` (PX4 ULog logs onto that schema), `export` (VehicleSpec TOML),
`report` (tables, plots, `truth_study`), `multisine` (Morelli's orthogonal multisines),
`flight_test` (flight tests in the simulator, sensor models), `flight_study` (the flight-data
pipeline, open-loop and trim checks).
"""

from __future__ import annotations

import argparse
import sys

from multirotor_gym.cli_common import Parser, UsageError


def _fit_arguments(p: argparse.ArgumentParser) -> None:
    """The options of `_fit_log`, shared by the csv and ulog subcommands."""
    p.add_argument("--vehicle", default="quad_x", help="preset or TOML giving mass, inertia, layout (default quad_x)")
    p.add_argument("--model", default="model3", choices=["model1", "model2", "model3"])
    p.add_argument("--window", type=float, default=0.1, help="Savitzky-Golay window for derivatives [s]")
    p.add_argument(
        "--pipeline",
        default="flight",
        choices=["flight", "equation"],
        help="flight: smoothed regressors, bias terms, stepwise; equation: every model term (default: %(default)s)",
    )
    p.add_argument("--out", default="identified.toml", help="vehicle TOML to write (default: %(default)s)")


def _parser() -> argparse.ArgumentParser:
    ap = Parser(
        prog="multirotor-gym identify",
        description="System identification (paper Sec. IV-V)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    sub = ap.add_subparsers(dest="source", required=True, parser_class=Parser)
    t = sub.add_parser("truth", help="the paper's workflow on the blade-element truth of the 14-inch quad")
    t.add_argument("--out", default="runs/identification", help="report folder (default: %(default)s)")
    t.add_argument("--block-size", type=int, default=300)
    t.add_argument("--blocks", type=int, default=3)
    t.add_argument("--coverage-repeats", type=int, default=200)
    t.add_argument("--no-plots", action="store_true")
    t.add_argument("--seed", type=int, default=0)
    c = sub.add_parser("csv", help="fit a flight log in the CSV schema of identification.logs")
    c.add_argument("log", help="CSV flight log")
    _fit_arguments(c)
    u = sub.add_parser("ulog", help="fit a PX4 ULog flight log (topics mapped by identification.ulog)")
    u.add_argument("log", help="PX4 .ulg flight log")
    _fit_arguments(u)
    u.add_argument("--motor-order", default="px4", help="'px4' or each rotor's PX4 motor, e.g. 1,4,2,3 (default: px4)")
    u.add_argument("--rate", type=float, default=100.0, help="resampling rate [Hz] (default: %(default)s)")
    u.add_argument("--wind", default="auto", choices=["auto", "none"], help="wind estimate or still air (default auto)")
    f = sub.add_parser("flight", help="multisine flight tests in the simulator, identified and checked open-loop")
    f.add_argument("--out", default="runs/identification_flight", help="report folder (default: %(default)s)")
    f.add_argument("--vehicle", default="quad_x", help="truth vehicle: preset or TOML (default: %(default)s)")
    f.add_argument("--truth-model", default="model1", choices=["model1", "model2", "model3"])
    f.add_argument("--models", default="model3,model1", help="models to fit, comma-separated (default: %(default)s)")
    f.add_argument("--speeds", default="0,5,10", help="trim airspeeds of the flights [m/s] (default: %(default)s)")
    f.add_argument("--period", type=float, default=10.0, help="multisine period T [s] (default: %(default)s)")
    f.add_argument("--cycles", type=int, default=2, help="periods flown per flight (default: %(default)s)")
    f.add_argument("--sensors", default="typical", choices=["typical", "none"], help="sensor noise and bias")
    f.add_argument("--horizon", type=float, default=1.5, help="open-loop window [s] (default: %(default)s)")
    f.add_argument("--no-plots", action="store_true")
    f.add_argument("--seed", type=int, default=0)
    return ap


def _fit_log(spec, log, args) -> int:
    """The fit shared by the csv and ulog subcommands, writing the TOML at ``args.out``.

    ``--pipeline flight`` (default): `flight_study.fit_flight_logs`, the flight-data pipeline
    (regressors and wrench smoothed by one filter, X/Y bias terms, stepwise selection, MMR);
    ``--pipeline equation``: every term of the model at once (`workflow.identify`: per-axis OLS,
    FSOA ordering, MMR), the wind-tunnel workflow of the truth study."""
    import numpy as np

    from multirotor_gym.identification import report
    from multirotor_gym.identification.export import write_vehicle_toml

    say = lambda m: print(m, file=sys.stderr)  # noqa: E731
    try:
        if args.pipeline == "flight":
            from multirotor_gym.identification.flight_study import fit_flight_logs

            fit = fit_flight_logs(spec, [log], model=args.model, window_s=args.window, progress=say)
            ident, coefficients = fit.identification, fit.coefficients()
            if fit.biases():
                say("bias terms: " + ", ".join(f"{k} = {v:.4g}" for k, v in fit.biases().items()))
        else:
            from multirotor_gym.identification.flight import rotor_wrench_from_log
            from multirotor_gym.identification.workflow import identify, regressors

            Z = rotor_wrench_from_log(spec, log, window_s=args.window, airframe=args.model != "model3")
            v_air = np.stack([log["u"], log["v"], log["w"]], axis=1)
            omega = np.stack([log["p"], log["q"], log["r"]], axis=1)
            rotor = np.stack([log[f"omega_{i + 1}"] for i in range(spec.num_rotors)], axis=1)
            H, names = regressors(spec, v_air, omega, rotor, model=args.model)
            ident = identify(H, Z, names, nonnegative=("CQ0",), progress=say)
            coefficients = ident.coefficients()
        path = write_vehicle_toml(args.out, spec, coefficients, fill="zero" if args.model != "model1" else "base")
    except (OSError, ValueError) as exc:
        print(f"multirotor-gym identify: error: {exc}", file=sys.stderr)
        return 2
    print(report.table7(ident))
    print(report.table9(ident))
    print(f"wrote {path}")
    return 0


def _flight(args) -> int:
    """``identify flight``: `flight_study.flight_study` with the parsed options."""
    from multirotor_gym.identification.flight_study import flight_study

    try:
        speeds = [float(v) for v in args.speeds.split(",") if v.strip()]
        models = [m.strip() for m in args.models.split(",") if m.strip()]
    except ValueError:
        print(f"multirotor-gym identify: error: --speeds must be numbers, got {args.speeds!r}", file=sys.stderr)
        return 2
    try:
        res = flight_study(
            args.out,
            vehicle=args.vehicle,
            truth_model=args.truth_model,
            fit_models=models,
            speeds=speeds,
            period=args.period,
            cycles=args.cycles,
            sensors=args.sensors,
            horizon=args.horizon,
            plots=not args.no_plots,
            seed=args.seed,
        )
    except (OSError, ValueError) as exc:
        print(f"multirotor-gym identify: error: {exc}", file=sys.stderr)
        return 2
    print(next(iter(res["fits"].values()))["toml"].parent / "report.md")
    return 0


def cli_main(argv: list[str]) -> int:
    """Entry point of ``multirotor-gym identify``; returns the exit status (2 with one
    line on stderr for a user error)."""
    try:
        args = _parser().parse_args(argv)
    except UsageError as exc:  # the (sub)command's name, and "(see ... --help)"
        print(f"{exc.prog}: error: {exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    if args.source == "truth":
        from multirotor_gym.identification.report import truth_study

        res = truth_study(
            args.out,
            block_size=args.block_size,
            n_blocks=args.blocks,
            coverage_repeats=args.coverage_repeats,
            plots=not args.no_plots,
            seed=args.seed,
        )
        print(res["toml"].parent / "report.md")
        return 0
    if args.source == "flight":
        return _flight(args)
    from multirotor_gym.vehicles import get_vehicle

    try:
        spec = get_vehicle(args.vehicle)
        if args.source == "ulog":
            from multirotor_gym.identification.ulog import load_ulog

            read = load_ulog(args.log, spec, motor_order=args.motor_order, rate=args.rate, wind=args.wind)
            for line in [f"{k}: {v}" for k, v in read.sources.items()] + read.notes:
                print(line, file=sys.stderr)
            log = read.log
        else:
            from multirotor_gym.identification.logs import read_csv

            log = read_csv(args.log, spec.num_rotors)
    except (OSError, ValueError, ImportError) as exc:
        print(f"multirotor-gym identify: error: {exc}", file=sys.stderr)
        return 2
    return _fit_log(spec, log, args)


__all__ = ["cli_main"]
