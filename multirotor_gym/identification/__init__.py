"""System identification as the paper does it (Sections IV-V); see docs/identification.md.

Modules: `truth` (blade-element truth, Models 1-3 as truths), `design` (Table 2, I-optimal
blocks), `regression` (OLS, FSOA, stepwise, MMR), `metrics` (Eqs. 39-41, 51), `workflow`
(the Section V pipeline on `compact_regressors`), `flight` (forces/moments from logs),
`logs` (CSV schema), `ulog` (PX4 ULog logs onto that schema), `export` (VehicleSpec TOML),
`report` (tables, plots, `truth_study`).
"""

from __future__ import annotations

import argparse
import sys


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line and exit 2 (cli_main), not argparse's usage + message
        raise _UsageError(message)


def _parser() -> argparse.ArgumentParser:
    ap = _Parser(
        prog="multirotor-gym identify",
        description="System identification (paper Sec. IV-V)",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    sub = ap.add_subparsers(dest="source", required=True, parser_class=_Parser)
    t = sub.add_parser("truth", help="the paper's workflow on the blade-element truth of the 14-inch quad")
    t.add_argument("--out", default="runs/identification", help="report folder (default: %(default)s)")
    t.add_argument("--block-size", type=int, default=300)
    t.add_argument("--blocks", type=int, default=3)
    t.add_argument("--coverage-repeats", type=int, default=200)
    t.add_argument("--no-plots", action="store_true")
    t.add_argument("--seed", type=int, default=0)
    c = sub.add_parser("csv", help="fit a flight log in the CSV schema of identification.logs")
    c.add_argument("log", help="CSV flight log")
    c.add_argument("--vehicle", default="quad_x", help="preset or TOML giving mass, inertia, layout (default quad_x)")
    c.add_argument("--model", default="model3", choices=["model1", "model2", "model3"])
    c.add_argument("--window", type=float, default=0.1, help="Savitzky-Golay window for derivatives [s]")
    c.add_argument("--out", default="identified.toml", help="vehicle TOML to write (default: %(default)s)")
    u = sub.add_parser("ulog", help="fit a PX4 ULog flight log (topics mapped by identification.ulog)")
    u.add_argument("log", help="PX4 .ulg flight log")
    u.add_argument("--vehicle", default="quad_x", help="preset or TOML giving mass, inertia, layout (default quad_x)")
    u.add_argument("--model", default="model3", choices=["model1", "model2", "model3"])
    u.add_argument("--motor-order", default="px4", help="'px4' or each rotor's PX4 motor, e.g. 1,4,2,3 (default: px4)")
    u.add_argument("--rate", type=float, default=100.0, help="resampling rate [Hz] (default: %(default)s)")
    u.add_argument("--wind", default="auto", choices=["auto", "none"], help="wind estimate or still air (default auto)")
    u.add_argument("--window", type=float, default=0.1, help="Savitzky-Golay window for derivatives [s]")
    u.add_argument("--out", default="identified.toml", help="vehicle TOML to write (default: %(default)s)")
    return ap


def _fit_log(spec, log, args) -> int:
    """The fit shared by the csv and ulog subcommands: rotor wrench of ``log`` (`flight`), the
    model's regressors, per-axis OLS + FSOA and MMR (`workflow.identify`), the TOML at ``args.out``."""
    import numpy as np

    from multirotor_gym.identification import report
    from multirotor_gym.identification.export import write_vehicle_toml
    from multirotor_gym.identification.flight import rotor_wrench_from_log
    from multirotor_gym.identification.workflow import identify, regressors

    try:
        Z = rotor_wrench_from_log(spec, log, window_s=args.window, airframe=args.model != "model3")
        v_air = np.stack([log["u"], log["v"], log["w"]], axis=1)
        omega = np.stack([log["p"], log["q"], log["r"]], axis=1)
        rotor = np.stack([log[f"omega_{i + 1}"] for i in range(spec.num_rotors)], axis=1)
        H, names = regressors(spec, v_air, omega, rotor, model=args.model)
        ident = identify(H, Z, names, nonnegative=("CQ0",), progress=lambda m: print(m, file=sys.stderr))
        path = write_vehicle_toml(
            args.out, spec, ident.coefficients(), fill="zero" if args.model != "model1" else "base"
        )
    except (OSError, ValueError) as exc:
        print(f"multirotor-gym identify: error: {exc}", file=sys.stderr)
        return 2
    print(report.table7(ident))
    print(report.table9(ident))
    print(f"wrote {path}")
    return 0


def cli_main(argv: list[str]) -> int:
    """Entry point of ``multirotor-gym identify``; returns the exit status (2 with one
    line on stderr for a user error)."""
    try:
        args = _parser().parse_args(argv)
    except _UsageError as exc:
        print(f"multirotor-gym identify: error: {exc} (see multirotor-gym identify --help)", file=sys.stderr)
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
