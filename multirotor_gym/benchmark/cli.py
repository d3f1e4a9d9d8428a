"""``multirotor-gym benchmark``: run the controller benchmark, write JSON and a report, compare results.

Examples::

    multirotor-gym benchmark --controller cascaded lqr --vehicle quad_x hex --out bench/
    multirotor-gym benchmark --controller runs/hover_ppo_quad_x --scenarios hover-hold step-lateral-1m
    multirotor-gym benchmark --compare bench/cascaded_quad_x.json bench/lqr_quad_x.json --out cmp/
    multirotor-gym benchmark --list
"""

from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

from multirotor_gym.cli_common import Parser, UsageError
from multirotor_gym.training.config import ConfigError


def _parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="multirotor-gym benchmark",
        description="Controller benchmark: a versioned scenario suite, metrics, JSON results and a report.",
    )
    p.add_argument("--suite", default="standard-v0", help="suite name (default standard-v0)")
    p.add_argument(
        "--controller",
        nargs="+",
        default=["cascaded"],
        metavar="C",
        help="cascaded, lqr, mppi, or a training run folder (PATH, PATH@final, PATH@<steps>)",
    )
    p.add_argument("--vehicle", nargs="+", default=["quad_x"], metavar="V", help="vehicle preset(s)")
    p.add_argument("--scenarios", nargs="+", default=None, metavar="S", help="run only these scenarios")
    p.add_argument("--repeats", type=int, default=8, help="seeded repeats per scenario (default 8)")
    p.add_argument("--seed", type=int, default=0, help="seed of repeat 0 (repeat i: seed + i)")
    p.add_argument("--out", default="benchmark_results", help="folder for the JSON files and report.md")
    p.add_argument("--no-plots", action="store_true", help="report tables only")
    p.add_argument("--compare", nargs=2, metavar=("A.json", "B.json"), help="compare two results files")
    p.add_argument("--report", nargs="+", metavar="R.json", help="write a report from results files (no run)")
    p.add_argument("--list", action="store_true", help="print the suite's scenarios and exit")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    return p


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", text).strip("_") or "controller"


def _main(argv: list[str]) -> int:
    from multirotor_gym.benchmark import report as R
    from multirotor_gym.benchmark.runner import load_results, run_suite, save_results
    from multirotor_gym.benchmark.suite import describe_suite, get_suite, select

    args = _parser().parse_args(argv)
    if args.list:
        print(describe_suite(args.suite))
        return 0
    out = Path(args.out)
    if args.compare:
        a, b = (load_results(p) for p in args.compare)
        if a["suite"] != b["suite"]:
            raise ConfigError(f"{args.compare[0]} is suite {a['suite']!r}, {args.compare[1]} is {b['suite']!r}")
        table = R.compare_table(a, b)
        print(table)
        path = R.write_report([a, b], out, plots=not args.no_plots)
        path.write_text(path.read_text() + "\n## Comparison (B - A)\n\n" + table + "\n")
        print(f"report: {path}")
        return 0
    if args.report:
        results = [load_results(p) for p in args.report]
        path = R.write_report(results, out, plots=not args.no_plots)
        print(f"report: {path}")
        return 0
    get_suite(args.suite)
    select(args.suite, args.scenarios)  # unknown names: an error before anything runs
    if args.repeats < 1:
        raise ConfigError(f"--repeats must be >= 1, got {args.repeats}")
    if args.seed < 0:
        raise ConfigError(f"--seed must be >= 0, got {args.seed}")
    from multirotor_gym import list_vehicles
    from multirotor_gym.benchmark.protocol import make_controller

    for v in args.vehicle:
        if v not in list_vehicles() and not Path(v).is_file():
            raise ConfigError(f"unknown vehicle {v!r}; presets: {list_vehicles()} (or a TOML file)")
    controllers = [make_controller(c) for c in args.controller]
    results = []
    for controller in controllers:
        for vehicle in args.vehicle:
            r = run_suite(
                controller,
                vehicle,
                args.suite,
                args.scenarios,
                args.repeats,
                args.seed,
                progress=not args.quiet,
            )
            path = out / f"{_slug(controller.name)}_{_slug(Path(vehicle).stem)}.json"
            save_results(r, path)
            if not args.quiet:
                print(f"{controller.name} on {vehicle}: {r['timing']['wall_s']:.0f} s -> {path}", flush=True)
            results.append(r)
    path = R.write_report(results, out, plots=not args.no_plots)
    print(R.results_table(results))
    print(f"report: {path}")
    return 0


def cli_main(argv: list[str] | None = None) -> int:
    """Entry point of ``multirotor-gym benchmark`` (``argv`` without the subcommand).
    Returns the exit status: 0, or 2 with one line on stderr for a user error
    (unknown suite, scenario, controller or vehicle, a bad results file, bad options)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    try:
        return _main(argv)
    except SystemExit as exc:  # --help
        return int(exc.code or 0)
    except (UsageError, ValueError, FileNotFoundError) as exc:  # ConfigError is a ValueError
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        print(f"multirotor-gym benchmark: error: {msg}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("multirotor-gym benchmark: interrupted", file=sys.stderr)
        return 130
