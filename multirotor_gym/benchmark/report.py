"""Benchmark reports: Markdown tables and matplotlib figures from results files.

* `results_table`: one row per (scenario, controller), the headline metrics
  (mean over repeats), one table per vehicle.
* `compare_table`: two results side by side (A, B, B - A) for every scenario and metric both have.
* `plot_traces`: per vehicle, one panel per scenario with each controller's
  first repeat over the reference (the top view for paths, the step signal
  against time for steps, the position error otherwise).
* `plot_metric_bars`: per vehicle, grouped bars of a few metrics across scenarios and controllers.
* `write_report`: all of it into a folder (report.md and the PNGs it links).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from multirotor_gym.benchmark.suite import get_suite

#: Columns of the main table: (metric, header, scale, format).
COLUMNS = (
    ("success", "success", 100.0, "{:.0f} %"),
    ("crash", "crash", 100.0, "{:.0f} %"),
    ("position_rmse", "pos. RMSE [m]", 1.0, "{:.3f}"),
    ("position_max", "pos. max [m]", 1.0, "{:.2f}"),
    ("rise_time", "rise [s]", 1.0, "{:.2f}"),
    ("settling_time", "settle [s]", 1.0, "{:.2f}"),
    ("overshoot", "overshoot [%]", 1.0, "{:.1f}"),
    ("steady_state_error", "steady err.", 1.0, "{:.3f}"),
    ("tilt_rms", "tilt RMS [deg]", 1.0, "{:.1f}"),
    ("energy", "energy [J]", 1.0, "{:.0f}"),
    ("peak_current", "peak I [A]", 1.0, "{:.1f}"),
    ("saturation", "sat. [%]", 1.0, "{:.1f}"),
    ("smoothness", "smooth.", 1.0, "{:.3f}"),
)
BAR_METRICS = ("success", "position_rmse", "settling_time", "energy", "saturation", "smoothness")


def _mean(result: dict, scenario: str, metric: str) -> float:
    m = result["scenarios"].get(scenario, {}).get("metrics", {}).get(metric, {})
    v = m.get("mean")
    return math.nan if v is None else float(v)


def _fmt(value: float, scale: float, fmt: str) -> str:
    return "-" if not math.isfinite(value) else fmt.format(value * scale)


def _scenario_order(results: list[dict]) -> list[str]:
    names: list[str] = []
    suite = results[0].get("suite")
    try:
        order = [s.name for s in get_suite(suite)]
    except ValueError:
        order = []
    for r in results:
        for name in list(r["scenarios"]) + list(r.get("skipped", {})):
            if name not in names:
                names.append(name)
    return sorted(names, key=lambda n: order.index(n) if n in order else len(order))


def results_table(results: list[dict[str, Any]], vehicle: str | None = None) -> str:
    """Markdown table of the headline metrics (means over repeats) of ``results``
    (those of ``vehicle`` when given), with the controller's compute time per step."""
    rows = [r for r in results if vehicle is None or r["vehicle"] == vehicle]
    if not rows:
        return ""
    head = ["scenario", "controller", *[c[1] for c in COLUMNS], "compute [ms/step]"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name in _scenario_order(rows):
        for r in rows:
            label = r["controller"] if vehicle is not None else f"{r['controller']} ({r['vehicle']})"
            if name in r["scenarios"]:
                cells = [_fmt(_mean(r, name, m), s, f) for m, _, s, f in COLUMNS]
                ms = r["scenarios"][name]["timing"]["compute_ms_per_step"]
                lines.append(f"| `{name}` | {label} | " + " | ".join(cells) + f" | {ms:.2f} |")
            elif name in r.get("skipped", {}):
                why = r["skipped"][name]
                short = "needs set_parameter" if "set_parameter" in why else why
                lines.append(f"| `{name}` | {label} | " + " | ".join(["-"] * len(COLUMNS)) + f" | ({short}) |")
    return "\n".join(lines)


def compact_table(results: list[dict[str, Any]], vehicle: str) -> str:
    """Markdown: one row per scenario, one column per controller, each cell "success %,
    position RMSE [m] (2 % settling time [s] for the step scenarios)"; the last row is
    the controller's mean compute time per control step (all repeats in one call)."""
    rows = [r for r in results if r["vehicle"] == vehicle]
    if not rows:
        return ""
    try:
        stepped = {s.name for s in get_suite(rows[0]["suite"]) if s.step is not None}
    except ValueError:
        stepped = set()
    lines = ["| scenario | " + " | ".join(r["controller"] for r in rows) + " |", "|---" * (len(rows) + 1) + "|"]
    for name in _scenario_order(rows):
        cells = []
        for r in rows:
            if name not in r["scenarios"]:
                why = r.get("skipped", {}).get(name, "")
                cells.append("needs set_parameter" if "set_parameter" in why else "n/a")
                continue
            success = _fmt(_mean(r, name, "success"), 100.0, "{:.0f} %")
            cell = f"{success}, {_fmt(_mean(r, name, 'position_rmse'), 1.0, '{:.3f}')}"
            crash = _mean(r, name, "crash")
            if math.isfinite(crash) and crash > 0:
                cell += f", {100 * crash:.0f} % crash"
            if name in stepped:
                cell += f" ({_fmt(_mean(r, name, 'settling_time'), 1.0, '{:.2f} s')})"
            cells.append(cell)
        lines.append(f"| `{name}` | " + " | ".join(cells) + " |")
    ms = []
    for r in rows:
        t = [s["timing"]["compute_ms_per_step"] for s in r["scenarios"].values()]
        ms.append(f"{np.mean(t):.2f} ms" if t else "-")
    lines.append("| compute per control step | " + " | ".join(ms) + " |")
    return "\n".join(lines)


def compare_table(a: dict[str, Any], b: dict[str, Any]) -> str:
    """Markdown table: for each scenario both ran, every headline metric of A, B and B - A."""
    la = f"{a['controller']} ({a['vehicle']})"
    lb = f"{b['controller']} ({b['vehicle']})"
    if la == lb:
        la, lb = f"A: {la}", f"B: {lb}"
    lines = [f"| scenario | metric | {la} | {lb} | B - A |", "|---|---|---|---|---|"]
    common = [n for n in _scenario_order([a, b]) if n in a["scenarios"] and n in b["scenarios"]]
    for name in common:
        for metric, header, scale, fmt in COLUMNS:
            va, vb = _mean(a, name, metric), _mean(b, name, metric)
            if not (math.isfinite(va) or math.isfinite(vb)):
                continue
            diff = vb - va
            d = "-" if not math.isfinite(diff) else ("+" if diff >= 0 else "") + fmt.format(diff * scale)
            lines.append(f"| `{name}` | {header} | {_fmt(va, scale, fmt)} | {_fmt(vb, scale, fmt)} | {d} |")
    only = sorted(set(a["scenarios"]) ^ set(b["scenarios"]))
    if only:
        lines.append("")
        lines.append(f"Not in both: {', '.join(only)}.")
    return "\n".join(lines)


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _arr(x) -> np.ndarray:
    return (
        np.array([[math.nan if v is None else v for v in row] for row in x], dtype=float)
        if x and isinstance(x[0], list)
        else np.array([math.nan if v is None else v for v in x], dtype=float)
    )


def plot_traces(results: list[dict[str, Any]], vehicle: str, path: str | Path) -> Path | None:
    """One panel per scenario: each controller's first repeat against the reference."""
    plt = _plt()
    rows = [r for r in results if r["vehicle"] == vehicle]
    names = [n for n in _scenario_order(rows) if any(n in r["scenarios"] for r in rows)]
    if not names:
        return None
    by_name = {s.name: s for s in get_suite(rows[0]["suite"])} if rows[0].get("suite") else {}
    cols = 4
    nrows = math.ceil(len(names) / cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.2 * nrows), squeeze=False)
    for ax, name in zip(axes.flat, names):
        scenario = by_name.get(name)
        drawn_ref = False
        for r in rows:
            tr = r["scenarios"].get(name, {}).get("trace")
            if not tr:
                continue
            t, pos, ref = _arr(tr["t"]), _arr(tr["position"]), _arr(tr["reference"])
            if scenario is not None and scenario.kind == "trajectory":
                ax.plot(pos[:, 1], pos[:, 0], label=r["controller"])
                if not drawn_ref:
                    ax.plot(ref[:, 1], ref[:, 0], "k--", lw=1, label="reference")
                ax.set_xlabel("east [m]")
                ax.set_ylabel("north [m]")
                ax.set_aspect("equal", adjustable="datalim")
            elif scenario is not None and scenario.step is not None:
                signal, _, _, yf = scenario.step
                y = {
                    "east": pos[:, 1],
                    "altitude": -pos[:, 2],
                    "yaw": np.degrees(np.unwrap(_arr(tr["yaw"]))),
                    "airspeed": _arr(tr["airspeed"]),
                }[signal]
                ax.plot(t, y, label=r["controller"])
                if not drawn_ref:
                    if signal == "airspeed":
                        ax.plot(t, scenario.airspeed_command(t), "k--", lw=1, label="reference")
                    else:
                        ax.axhline(math.degrees(yf) if signal == "yaw" else yf, color="k", ls="--", lw=1)
                unit = {"east": "east [m]", "altitude": "altitude [m]", "yaw": "heading [deg]"}
                ax.set_ylabel(unit.get(signal, "airspeed [m/s]"))
                ax.set_xlabel("t [s]")
            else:
                err = np.sqrt(np.nansum((ref - pos) ** 2, axis=1))
                ax.plot(t, err, label=r["controller"])
                ax.set_ylabel("|position error| [m]")
                ax.set_xlabel("t [s]")
            drawn_ref = True
        ax.set_title(name, fontsize=10)
        ax.grid(alpha=0.3)
    for ax in list(axes.flat)[len(names) :]:
        ax.axis("off")
    axes.flat[0].legend(fontsize=8)
    fig.suptitle(f"{rows[0]['suite']} on {vehicle}: first repeat of each scenario", fontsize=11)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def plot_metric_bars(results: list[dict[str, Any]], vehicle: str, path: str | Path) -> Path | None:
    """Grouped bars: per metric of `BAR_METRICS`, the mean of each controller per scenario."""
    plt = _plt()
    rows = [r for r in results if r["vehicle"] == vehicle]
    names = [n for n in _scenario_order(rows) if any(n in r["scenarios"] for r in rows)]
    if not names:
        return None
    fig, axes = plt.subplots(
        len(BAR_METRICS), 1, figsize=(min(18.0, max(8.0, 0.22 * len(names) * len(rows) + 3.0)), 2.2 * len(BAR_METRICS))
    )
    x = np.arange(len(names))
    width = 0.8 / len(rows)
    units = {c[0]: c[1] for c in COLUMNS}
    for ax, metric in zip(axes, BAR_METRICS):
        scale = 100.0 if metric in ("success",) else 1.0
        for k, r in enumerate(rows):
            v = np.array([_mean(r, n, metric) * scale for n in names])
            ax.bar(x + (k - (len(rows) - 1) / 2) * width, np.nan_to_num(v), width, label=r["controller"])
        ax.set_ylabel(units.get(metric, metric), fontsize=8)
        ax.set_xticks(x)
        ax.set_xticklabels(names if ax is axes[-1] else [], rotation=40, ha="right", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes[0].legend(fontsize=8, ncol=len(rows))
    fig.suptitle(f"{rows[0]['suite']} on {vehicle}: mean over repeats", fontsize=11)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def header(results: list[dict[str, Any]]) -> str:
    r0 = results[0]
    controllers = sorted({r["controller"] for r in results})
    vehicles = sorted({r["vehicle"] for r in results})
    m = r0.get("machine", {})
    lines = [
        f"Suite `{r0['suite']}`, controllers {', '.join(controllers)}, vehicles {', '.join(vehicles)}; "
        f"{r0['repeats']} seeded repeats per scenario (seed {r0['seed']}); means over repeats.",
        f"Machine: {m.get('processor', '?')}, {m.get('cpus', '?')} CPUs, {m.get('platform', '?')}, "
        f"multirotor_gym {m.get('multirotor_gym', '?')}.",
        "Wall time per run: "
        + ", ".join(f"{r['controller']} on {r['vehicle']} {r['timing']['wall_s']:.0f} s" for r in results)
        + ".",
    ]
    return "\n".join(lines)


def write_report(results: list[dict[str, Any]], out: str | Path, plots: bool = True) -> Path:
    """report.md (and its PNGs, with ``plots``) for ``results`` in folder ``out``; returns the report's path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    suites = {r["suite"] for r in results}
    if len(suites) != 1:
        raise ValueError(f"results of different suites cannot share a report: {sorted(suites)}")
    parts = [f"# Controller benchmark: {results[0]['suite']}", "", header(results), ""]
    for vehicle in sorted({r["vehicle"] for r in results}):
        parts += [f"## {vehicle}", "", compact_table(results, vehicle), "", results_table(results, vehicle), ""]
        if plots:
            traces = plot_traces(results, vehicle, out / f"traces_{vehicle}.png")
            bars = plot_metric_bars(results, vehicle, out / f"metrics_{vehicle}.png")
            if traces is not None:
                parts += [f"![first repeat of each scenario on {vehicle}]({traces.name})", ""]
            if bars is not None:
                parts += [f"![metrics on {vehicle}]({bars.name})", ""]
    names = results[0].get("metrics", {})
    if names:
        parts += ["## Metrics", "", "| metric | unit | meaning |", "|---|---|---|"]
        parts += [f"| `{k}` | {v['unit']} | {v['meaning']} |" for k, v in names.items()]
        parts.append("")
    path = out / "report.md"
    path.write_text("\n".join(parts))
    return path
