"""Report folder like the paper's Section V: Markdown tables (Tables 3-10 analogues, the paper's
numbers beside ours) and PNG plots (Figs. 5-7), and `truth_study`, the whole workflow on the
blade-element truth of the 14-inch quad.

matplotlib is imported only to draw (the "render" extra); the tables need only numpy.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from scipy import stats

from multirotor_gym.identification.workflow import AXES, Identification

#: Paper, Table 7 (Model 3 initial regression): R^2 [%], sigma^2 (the paper's units, lbf and
#: ft lbf), NRMSE [%].
PAPER_TABLE7 = {
    "X": (99.2, 1.28e-2, 2.50),
    "Y": (99.2, 1.30e-2, 2.43),
    "Z": (98.6, 5.31e-1, 2.29),
    "L": (97.4, 1.97e-1, 2.34),
    "M": (97.4, 1.90e-1, 2.15),
    "N": (74.7, 2.79e-2, 9.62),
}
#: Paper, Table 8 (MMR): NRMSE [%], TIC; and R^2_MMR = 98.4 %, NRMSE_MMR = 1.85 %.
PAPER_TABLE8 = {
    "X": (2.55, 0.046),
    "Y": (2.48, 0.046),
    "Z": (2.31, 0.035),
    "L": (3.77, 0.133),
    "M": (3.55, 0.135),
    "N": (9.64, 0.272),
}
PAPER_MMR = (98.4, 1.85)
#: Paper, Table 9 (Model 3 MMR estimates): estimate, std, |t|, P ("C_Tmuz^2" is CTmux2, errata 9).
PAPER_TABLE9 = {
    "CHmux": (6.38e-3, 1.08e-4, 59.10, 0.0),
    "CHmu0mux": (6.65e-2, 1.68e-3, 39.59, 0.0),
    "CHmuxmuz": (-1.05e-2, 3.16e-4, 33.14, 0.0),
    "CT0": (1.48e-2, 1.44e-4, 102.65, 0.0),
    "CTmu0": (3.29e-2, 3.53e-3, 9.33, 0.0),
    "CTmux2": (4.57e-2, 1.50e-3, 30.51, 0.0),
    "CTmuz": (-7.05e-2, 3.85e-4, 182.94, 0.0),
    "CRmux": (1.14e-2, 8.22e-4, 13.88, 0.0),
    "CQ0": (1.31e-3, 2.59e-4, 5.08, 3.91e-7),
    "CQmu0": (-5.12e-3, 7.70e-3, 0.67, 5.06e-1),
    "CQmuz": (-3.49e-4, 7.74e-4, 0.45, 6.51e-1),
    "CQmuz2": (6.22e-2, 1.06e-1, 0.59, 5.57e-1),
}
#: Paper, Table 10 (validation): sigma^2 (paper's units), NRMSE [%], TIC.
PAPER_TABLE10 = {
    "X": (1.04e-2, 2.26, 0.046),
    "Y": (9.50e-3, 2.00, 0.045),
    "Z": (3.97e-1, 2.84, 0.042),
    "L": (2.86e-1, 5.14, 0.158),
    "M": (2.76e-1, 4.68, 0.148),
    "N": (1.75e-2, 9.52, 0.291),
}


def _row(cells) -> str:
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _table(header, rows) -> str:
    lines = [_row(header), _row(["---"] * len(header))] + [_row(r) for r in rows]
    return "\n".join(lines) + "\n"


def table7(ident: Identification) -> str:
    """Per-axis OLS: R^2, sigma^2 (SI), NRMSE, with Table 7 beside."""
    rows = []
    for axis, fit in zip(AXES, ident.per_axis):
        p = PAPER_TABLE7[axis]
        rows.append(
            [axis, f"{100 * fit.r2:.1f}", f"{p[0]:.1f}", f"{fit.sigma2:.3g}", f"{100 * fit.nrmse:.2f}", f"{p[2]:.2f}"]
        )
    return _table(["Axis", "R^2 [%]", "paper", "sigma^2 [SI]", "NRMSE [%]", "paper"], rows)


def table8(ident: Identification) -> str:
    m = ident.mmr
    rows = []
    for axis, ax in zip(AXES, m.axes):
        p = PAPER_TABLE8[axis]
        rows.append([axis, f"{100 * ax['nrmse']:.2f}", f"{p[0]:.2f}", f"{ax['tic']:.3f}", f"{p[1]:.3f}"])
    text = _table(["Axis", "NRMSE [%]", "paper", "TIC", "paper"], rows)
    return text + (
        f"\nR^2_MMR = {100 * m.r2:.1f} % (paper {PAPER_MMR[0]} %), NRMSE_MMR = {100 * m.nrmse:.2f} % "
        f"(paper {PAPER_MMR[1]} %)\n"
    )


def table9(ident: Identification, truth: dict[str, float] | None = None) -> str:
    m = ident.mmr
    rows = []
    for j, name in enumerate(m.names):
        p = PAPER_TABLE9.get(name)
        cells = [name, f"{m.theta[j]:.3e}", f"{m.std[j]:.2e}", f"{abs(m.t[j]):.2f}", f"{m.p_values[j]:.2e}"]
        if truth is not None:
            cells.append(f"{truth[name]:.3e}" if name in truth else "")
        cells += [f"{p[0]:.2e}", f"{p[1]:.2e}", f"{p[2]:.2f}", f"{p[3]:.2e}"] if p else ["", "", "", ""]
        rows.append(cells)
    header = ["Parameter", "Estimate", "Std. dev.", "abs(t0)", "P"]
    if truth is not None:
        header.append("Eq. 13 value")
    header += ["paper est.", "paper std", "paper abs(t0)", "paper P"]
    return _table(header, rows)


def table10(ident: Identification) -> str:
    if ident.validation is None:
        return "(no validation data)\n"
    rows = []
    for axis, v in zip(AXES, ident.validation):
        p = PAPER_TABLE10[axis]
        rows.append(
            [axis, f"{100 * v['r2']:.1f}", f"{v['sigma2']:.3g}", f"{100 * v['nrmse']:.2f}", f"{p[1]:.2f}",
             f"{v['tic']:.3f}", f"{p[2]:.3f}"]
        )  # fmt: skip
    return _table(["Axis", "R^2 [%]", "sigma^2 [SI]", "NRMSE [%]", "paper", "TIC", "paper"], rows)


def fsoa_tables(ident: Identification) -> str:
    """Tables 3-6 analogues: one FSOA table per axis."""
    parts = []
    for axis, res in zip(AXES, ident.ordering):
        parts.append(f"**{axis}** (order: {', '.join(res.order)})\n\n{res.markdown()}")
    return "\n".join(parts)


def _plt():
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("plots need matplotlib: pip install 'multirotor_gym[render]' (the tables do not)") from exc
    return plt


def plot_residuals(ident: Identification, folder: Path) -> list[Path]:
    """Fig. 6 (residual histograms with a Gaussian fit) and Fig. 7 (ordered residuals against
    the normal ICDF Phi^-1(P(k)), P(k) = (k - 0.5) / N) of the per-axis fits."""
    plt = _plt()
    out = []
    fig, axs = plt.subplots(2, 3, figsize=(11, 6))
    for ax, axis, fit in zip(axs.flat, AXES, ident.per_axis):
        r = fit.residuals
        ax.hist(r, bins=40, density=True, alpha=0.6)
        x = np.linspace(r.min(), r.max(), 200)
        ax.plot(x, stats.norm.pdf(x, r.mean(), r.std(ddof=1)), "r")
        ax.set_title(f"{axis} residual")
    fig.tight_layout()
    out.append(folder / "fig6_residual_pdf.png")
    fig.savefig(out[-1], dpi=90)
    plt.close(fig)
    fig, axs = plt.subplots(2, 3, figsize=(11, 6))
    for ax, axis, fit in zip(axs.flat, AXES, ident.per_axis):
        r = np.sort(fit.residuals)
        q = stats.norm.ppf((np.arange(1, r.size + 1) - 0.5) / r.size)
        ax.plot(r, q, ".", ms=2)
        ax.set_title(f"{axis}: ordered residual vs ICDF")
    fig.tight_layout()
    out.append(folder / "fig7_residual_icdf.png")
    fig.savefig(out[-1], dpi=90)
    plt.close(fig)
    return out


def plot_design_slice(design, folder: Path, x: str = "u", y: str = "w") -> Path:
    """Fig. 5: a 2-D slice (two factors) of the blocks, cumulatively (<= 1, <= 2, <= 3)."""
    plt = _plt()
    names = [f.name for f in design.factors]
    i, j = names.index(x), names.index(y)
    n = len(design.si)
    fig, axs = plt.subplots(1, n, figsize=(4 * n, 3.6), squeeze=False)
    for k in range(n):
        ax = axs[0, k]
        for b in range(k + 1):
            pts = design.si[b]
            ax.plot(pts[:, i], pts[:, j], ".", ms=3, label=f"block {b + 1}")
        ax.set_title(f"blocks <= {k + 1}")
        ax.set_xlabel(f"{x} [{design.factors[i].unit}]")
        ax.set_ylabel(f"{y} [{design.factors[j].unit}]")
    axs[0, -1].legend(fontsize=7)
    fig.tight_layout()
    path = folder / "fig5_design_slice.png"
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def truth_study(
    out: str | Path,
    *,
    block_size: int = 300,
    n_blocks: int = 3,
    coverage_repeats: int = 200,
    plots: bool = True,
    time_1e5: bool = True,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> dict:
    """The paper's workflow on the blade-element truth of the 14-inch quad (`presets.quad_x`,
    `truth.paper_quad_blade`): I-optimal design (Table 1 Model 3 terms) in blocks plus a
    uniform validation block, truth queries, FSOA + per-axis OLS + MMR of Model 3, validation,
    Model 1 recovery checks, and a vehicle TOML. Writes ``report.md``, PNGs and
    ``identified_quad_x.toml`` into ``out``; returns the numbers (and stage times)."""
    from multirotor_gym.identification import design as D
    from multirotor_gym.identification.export import write_vehicle_toml
    from multirotor_gym.identification.truth import blade_element_wrench, model_truth, paper_quad_blade
    from multirotor_gym.identification.workflow import identify, regressors
    from multirotor_gym.vehicles import presets
    from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES

    say = progress or (lambda msg: print(msg, file=sys.stderr, flush=True))
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    times: dict[str, float] = {}
    spec = presets.quad_x()
    blade = paper_quad_blade()
    factors = D.table2_factors(spec.num_rotors)
    model_terms = D.table1_terms("model3")

    t0 = time.perf_counter()
    say("[1/6] experiment design")
    design = D.i_optimal_blocks(model_terms, factors, block_size=block_size, n_blocks=n_blocks, seed=seed, progress=say)
    iv = D.compare_designs(design, model_terms, seed=seed)
    val_coded = D.random_design(block_size, len(factors), seed=seed + 99)
    times["design"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    say("[2/6] truth queries (blade-element, Eq. 10 inflow)")
    fit_x = design.points()
    val_x = D.decode(val_coded, factors)
    Z = blade_element_wrench(spec, blade, *D.split_factors(fit_x))
    Zv = blade_element_wrench(spec, blade, *D.split_factors(val_x))
    times["truth_queries"] = time.perf_counter() - t0
    rng = np.random.default_rng(seed)
    if time_1e5:
        big = D.decode(D.random_design(100_000, len(factors), seed=seed + 7), factors)
        t0 = time.perf_counter()
        blade_element_wrench(spec, blade, *D.split_factors(big))
        times["truth_1e5"] = time.perf_counter() - t0
        say(f"      1e5 truth queries: {times['truth_1e5']:.1f} s")

    t0 = time.perf_counter()
    say("[3/6] Model 3: FSOA, per-axis OLS, MMR, validation")
    H, names = regressors(spec, *D.split_factors(fit_x), model="model3")
    Hv, _ = regressors(spec, *D.split_factors(val_x), model="model3")
    ident = identify(H, Z, names, H_val=Hv, Z_val=Zv, nonnegative=("CQ0",), progress=lambda m: say("      " + m))
    times["identify"] = time.perf_counter() - t0
    c_nux, c_nuz = 0.153, 0.143
    eq13 = blade.coefficients(spec.rotor_radius, c_nux, c_nuz).to_dict()

    t0 = time.perf_counter()
    say("[4/6] recovery: Model 1 noise-free, Model 3 interval coverage")
    H1, names1 = regressors(spec, *D.split_factors(fit_x), model="model1")
    true1 = blade.coefficients(spec.rotor_radius, c_nux, c_nuz)
    Z1 = model_truth(spec, "model1", true1)(*D.split_factors(fit_x))
    rec = identify(H1, Z1, names1, order=False)
    t1 = true1.to_array()[[COEFFICIENT_NAMES.index(c) for c in names1]]
    max_rel = float(np.max(np.abs(rec.mmr.theta - t1) / np.abs(t1)))
    t3 = (spec.coefficients.to_array())[[COEFFICIENT_NAMES.index(c) for c in names]]
    clean3 = model_truth(spec, "model3")(*D.split_factors(fit_x))
    scale = 0.03 * clean3.std(axis=0)
    cov = (0.7 * np.eye(6) + 0.3) * np.outer(scale, scale)
    hits = total = 0
    for k in range(coverage_repeats):
        Zn = clean3 + rng.multivariate_normal(np.zeros(6), cov, size=clean3.shape[0])
        lo, hi = identify(H, Zn, names, order=False).mmr.confidence_interval(0.95).T
        hits += int(np.sum((lo <= t3) & (t3 <= hi)))
        total += t3.size
        if (k + 1) % 50 == 0:
            say(f"      coverage repeats {k + 1}/{coverage_repeats}")
    coverage = hits / total if total else math.nan
    times["recovery"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    say("[5/6] vehicle TOML")
    toml = write_vehicle_toml(
        folder / "identified_quad_x.toml",
        spec,
        ident.coefficients(),
        fill="zero",
        name="quad_x_identified",
        description="quad_x with Model 3 coefficients identified on the blade-element truth (identification.report)",
    )
    times["export"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    say("[6/6] report")
    pngs = []
    if plots:
        pngs = plot_residuals(ident, folder) + [plot_design_slice(design, folder)]
    lines = [
        "# Model 3 identified on the blade-element truth of the 14-inch quad\n",
        f"Design: {n_blocks} I-optimal blocks of {block_size} + a uniform validation block of {block_size}.",
        f"Integrated prediction variance (Table 1 Model 3 terms, {n_blocks * block_size} points): "
        f"I-optimal {iv['i_optimal']:.4g}, random {iv['random']:.4g}, Latin hypercube {iv['latin_hypercube']:.4g}.\n",
        "## FSOA (Tables 3-6)\n",
        fsoa_tables(ident),
        "## Per-axis OLS (Table 7)\n",
        table7(ident),
        "## MMR (Table 8)\n",
        table8(ident),
        "## MMR estimates (Table 9)\n",
        table9(ident, eq13),
        "## Validation on the uniform block (Table 10)\n",
        table10(ident),
        "## Recovery\n",
        f"Model 1 as truth, noise-free: max relative coefficient error {max_rel:.2e} ({len(names1)} coefficients).",
        f"Model 3 as truth with correlated Gaussian noise: 95 % intervals cover the truth in "
        f"{100 * coverage:.1f} % of {coverage_repeats} x {len(names)} intervals.\n",
        "## Stage times [s]\n",
        _table(["stage", "s"], [[k, f"{v:.2f}"] for k, v in times.items()]),
    ]
    (folder / "report.md").write_text("\n".join(lines), encoding="utf-8")
    times["report"] = time.perf_counter() - t0
    say(f"wrote {folder / 'report.md'}")
    return {
        "identification": ident,
        "design": design,
        "iv": iv,
        "max_rel_model1": max_rel,
        "coverage": coverage,
        "toml": toml,
        "pngs": pngs,
        "times": times,
    }


# -- flight study report (identification.flight_study) ------------------------------------


def plot_multisine(ms, path: Path) -> Path:
    """The multisine inputs over one period (top) and their amplitude spectra (bottom):
    each input's harmonics are its own (distinct, interleaved)."""
    plt = _plt()
    t, u = ms.sample()
    fig, axs = plt.subplots(2, 1, figsize=(10, 6))
    for j, name in enumerate(ms.names):
        peak = np.max(np.abs(u[:, j]))
        axs[0].plot(t, u[:, j] / peak + 2.5 * (ms.n_inputs - 1 - j), lw=0.9, label=name)
        f = ms.frequencies(j)
        axs[1].stem(f, np.full(f.size, ms.amplitudes[j]) / peak, linefmt=f"C{j}-", markerfmt=f"C{j}o", basefmt=" ",
                    label=name)  # fmt: skip
    axs[0].set_xlabel("t [s]")
    axs[0].set_ylabel("input / its peak (offset)")
    axs[0].set_yticks([])
    axs[0].legend(fontsize=7, loc="upper right", ncol=4)
    rpf = ms.relative_peak_factors()
    axs[0].set_title(f"one period T = {ms.period:g} s; relative peak factors " + ", ".join(f"{r:.2f}" for r in rpf))
    axs[1].set_xlabel("frequency [Hz]")
    axs[1].set_ylabel("harmonic amplitude / peak")
    axs[1].legend(fontsize=7, ncol=4)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def plot_flights(records, path: Path) -> Path:
    """Logged true states of each flight test: body velocity, rates, attitude, rotor speeds."""
    from multirotor_gym.physics.state import QUATERNION, RATES, ROTOR_SPEED, VELOCITY, quat_to_euler

    plt = _plt()
    fig, axs = plt.subplots(4, len(records), figsize=(4.2 * len(records), 9), squeeze=False, sharex="col")
    for c, rec in enumerate(records):
        x, t = rec.state, rec.time
        eul = np.degrees(quat_to_euler(x[:, QUATERNION]))
        for k, lab in enumerate("uvw"):
            axs[0, c].plot(t, x[:, VELOCITY][:, k], lw=0.8, label=lab)
        for k, lab in enumerate("pqr"):
            axs[1, c].plot(t, x[:, RATES][:, k], lw=0.6, label=lab)
        for k, lab in enumerate(("roll", "pitch", "yaw")):
            axs[2, c].plot(t, eul[:, k], lw=0.8, label=lab)
        axs[3, c].plot(t, x[:, ROTOR_SPEED], lw=0.5)
        axs[0, c].set_title(f"multisine flight at {rec.airspeed:g} m/s")
        axs[3, c].set_xlabel("t [s]")
    for r, lab in enumerate(("body velocity [m/s]", "rates [rad/s]", "attitude [deg]", "rotor speeds [rad/s]")):
        axs[r, 0].set_ylabel(lab)
        if r < 3:
            axs[r, 0].legend(fontsize=7, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def plot_open_loop(ol: dict, record, path: Path, every: int = 2) -> Path:
    """Held-out manoeuvre: truth (black) and identified vehicle (red) flown open-loop on the
    recorded voltages from the truth's state at each window start (every ``every``-th window)."""
    from multirotor_gym.identification.flight_study import STATE_CHANNELS

    plt = _plt()
    units = ("m/s",) * 3 + ("rad/s",) * 3 + ("deg",) * 3
    fig, axs = plt.subplots(3, 3, figsize=(13, 8), sharex=True)
    scale = np.array([1.0] * 6 + [180.0 / math.pi] * 3)
    for w in range(0, len(ol["starts"]), every):
        t = ol["start_times"][w] + ol["t"]
        for k, ax in enumerate(axs.flat):
            ax.plot(t, ol["truth"][w, :, k] * scale[k], "k", lw=0.9, label="truth" if w == 0 else None)
            ax.plot(t, ol["ident"][w, :, k] * scale[k], "r", lw=0.9, label="identified" if w == 0 else None)
            ax.plot(t[0], ol["truth"][w, 0, k] * scale[k], "k.", ms=3)
    for k, ax in enumerate(axs.flat):
        ax.set_ylabel(f"{STATE_CHANNELS[k]} [{units[k]}]")
    for ax in axs[-1]:
        ax.set_xlabel("t [s] (held-out manoeuvre)")
    axs[0, 0].legend(fontsize=8)
    fig.suptitle(f"open loop on the recorded voltages, {ol['t'][-1]:g} s windows from the truth's state "
                 f"(held-out flight at {record.airspeed:g} m/s)")  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def plot_trims(trims: dict, path: Path, flown=()) -> Path:
    """Level trims at 0-15 m/s: pitch, mean rotor speed, mean voltage of truth and identified
    vehicle (and the reference, if any); the flown speeds marked."""
    plt = _plt()
    v = trims["speed"]
    fig, axs = plt.subplots(1, 3, figsize=(13, 3.8))
    styles = {
        "truth": ("k-o", "truth"),
        "ident": ("r--s", "identified"),
        "reference": ("b:^", "truth coefficients, fitted structure"),
    }
    for key, (fmt, label) in styles.items():
        if key not in trims:
            continue
        for ax, q in zip(axs, ("pitch_deg", "rotor_speed", "voltage")):
            ax.plot(v, trims[key][q], fmt, ms=3, lw=1, label=label)
    for ax, lab in zip(axs, ("trim pitch [deg]", "mean rotor speed [rad/s]", "mean voltage [V]")):
        ax.set_xlabel("airspeed [m/s]")
        ax.set_ylabel(lab)
        for f in flown:
            ax.axvline(f, color="0.8", lw=0.8, zorder=0)
    axs[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _orthogonality(ms) -> float:
    _, u = ms.sample()
    g = u.T @ u
    d = np.sqrt(np.diag(g))
    c = g / np.outer(d, d)
    return float(np.max(np.abs(c - np.eye(len(d)))))


def _flight_design_section(res: dict) -> list[str]:
    from multirotor_gym.identification.multisine import design_multisine

    s, ms = res["settings"], res["multisine"]
    schroeder = design_multisine(ms.n_inputs, ms.period, s["band"], 1.0, optimise=False).relative_peak_factors()
    rpf = ms.relative_peak_factors()
    _, u = ms.sample()
    rows = []
    for j, name in enumerate(ms.names):
        ks = ", ".join(str(int(k)) for k in ms.harmonics[j])
        rows.append([name, ks, f"{np.max(np.abs(u[:, j])):.3g}", f"{schroeder[j]:.3f}", f"{rpf[j]:.3f}"])
    return [
        "## Multisine design (Morelli)\n",
        _table(["input", "harmonics k (f = k / T)", "peak", "RPF Schroeder", "RPF optimised"], rows),
        f"Band {s['band'][0]:g}-{s['band'][1]:g} Hz, T = {ms.period:g} s; amplitudes: each input alone moves a "
        f"rotor by at most {100 * s['fraction']:g} % of the hover speed (units of Eq. 30: m rad/s for delta_a and "
        f"delta_e, rad/s for delta_r and delta_t). Largest |cos| between two inputs over a period: "
        f"{_orthogonality(ms):.1e}.\n",
    ]


def _flight_tests_section(res: dict) -> list[str]:
    rows = []
    for r in res["records"]:
        rates = ", ".join(f"{x:.2f}" for x in np.max(np.abs(r.state[:, 10:13]), axis=0))
        speeds = f"{r.state[:, 13:].min():.0f}-{r.state[:, 13:].max():.0f}"
        rows.append([f"{r.airspeed:g}", r.time.size, rates, speeds, f"{r.voltage.min():.2f}-{r.voltage.max():.2f}"])
    header = ["airspeed [m/s]", "rows", "max abs p, q, r [rad/s]", "rotor speed [rad/s]", "voltage [V]"]
    return ["## Flights\n", _table(header, rows)]


def _flight_fit_section(res: dict, model: str) -> list[str]:
    s, fit, truth = res["settings"], res["fits"][model]["fit"], res["truth_coefficients"]
    ident = fit.identification
    out = [f"## {model}: identification\n"]
    if fit.stepwise:
        rows = []
        for axis, st, offered in zip(AXES, fit.stepwise, fit.axis_candidates):
            dropped = ", ".join(c for c in offered if c not in st.selected) or "-"
            rows.append([axis, ", ".join(st.selected), dropped, f"{100 * st.fit.r2:.2f}"])
        out += [
            f"{fit.n_rows} samples (prefiltered, decimated). Stepwise regression (partial F, F_in = F_out = 4) "
            "per axis:\n",
            _table(["axis", "kept", "dropped", "R^2 [%]"], rows),
        ]
    rows = [[a, f"{100 * f.r2:.2f}", f"{100 * f.nrmse:.2f}"] for a, f in zip(AXES, ident.per_axis)]
    out += ["Per-axis OLS on the kept terms (Table 7 analogue):\n", _table(["Axis", "R^2 [%]", "NRMSE [%]"], rows)]
    rows = []
    m = ident.mmr
    for j, name in enumerate(m.names):
        tv = truth.get(name)
        rel = f"{(m.theta[j] - tv) / tv:+.3f}" if tv else "-"
        rows.append([name, f"{m.theta[j]:.4e}", f"{m.std[j]:.1e}", "-" if tv is None else f"{tv:.4e}", rel])
    if model == s["truth_model"]:
        note = "the truth flies the same structure, so the estimates should be the truth's values within the errors"
    else:
        note = (
            f"the truth flies {s['truth_model']}: what {model} lacks (for Model 3 also the airframe) is lumped into "
            "the other terms, so the estimates need not equal the truth's values"
        )
    out += [
        f"MMR estimates (Table 9 analogue) beside the truth's coefficients (`{s['vehicle']}`); {note}:\n",
        _table(["Parameter", "Estimate", "Std. dev.", "truth", "(est - truth) / truth"], rows),
        f"Dropped terms (0 in the TOML): {', '.join(fit.dropped) or 'none'}. The std assume white residuals; "
        "the prefiltered residuals are coloured, so they are optimistic. Vehicle TOML: "
        f"`{res['fits'][model]['toml'].name}`.\n",
    ]
    return out


def _channel_table(values: dict, fmt: str, scale: float = 1.0) -> str:
    from multirotor_gym.identification.flight_study import STATE_CHANNELS

    rows = [[f"{h:g}"] + [format(scale * x, fmt) for x in v] for h, v in values.items()]
    return _table(["h [s]"] + list(STATE_CHANNELS), rows)


def _flight_open_loop_section(res: dict, model: str) -> list[str]:
    s, ol, ref = res["settings"], res["fits"][model]["open_loop"], res["fits"][model]["open_loop_reference"]
    gap = ol["start_times"][1] - ol["start_times"][0] if len(ol["start_times"]) > 1 else 0.0
    out = [
        f"## {model}: open loop on a held-out manoeuvre\n",
        f"A different multisine (T = {res['holdout_multisine'].period:g} s) at {s['holdout_speed']:g} m/s, not "
        "used for fitting. Both vehicles are flown open-loop on the voltages the truth recorded, from the truth's "
        f"state at {len(ol['starts'])} start times {gap:g} s apart, for {s['horizon']:g} s each. A multirotor is "
        "open-loop unstable (attitude and speed diverge without feedback), so any error grows and only short "
        "horizons compare models; the truth replaying its own voltages reproduces its flight to "
        f"{ol['replay_error']:.1e}. NRMSE [%] = RMS(identified - truth) / range(truth) over all windows up to h "
        "(Eq. 40):\n",
        _channel_table(ol["nrmse"], ".1f", 100.0),
        "RMS error (m/s, rad/s, rad):\n",
        _channel_table(ol["rms"], ".3g"),
    ]
    if ref is not None:
        out += [
            f"Reference: the truth's own coefficients flown as {model} (what the structure alone costs), NRMSE [%]:\n",
            _channel_table(ref["nrmse"], ".1f", 100.0),
        ]
    return out


def _flight_trim_section(res: dict, model: str) -> list[str]:
    trims = res["fits"][model]["trims"]
    t_, i_ = trims["truth"], trims["ident"]
    rows = []
    for k, v in enumerate(trims["speed"]):
        ok = "yes" if t_["success"][k] and i_["success"][k] else "no"
        rows.append(
            [f"{v:g}", f"{t_['pitch_deg'][k]:.2f}", f"{i_['pitch_deg'][k]:.2f}", f"{t_['rotor_speed'][k]:.1f}",
             f"{i_['rotor_speed'][k]:.1f}", f"{t_['voltage'][k]:.2f}", f"{i_['voltage'][k]:.2f}", ok]
        )  # fmt: skip
    header = ["V [m/s]", "pitch truth [deg]", "pitch ident", "Omega truth [rad/s]", "Omega ident", "volt truth [V]",
              "volt ident", "both converged"]  # fmt: skip
    return [f"## {model}: trims at 0-15 m/s\n", _table(header, rows)]


def write_flight_report(folder: str | Path, res: dict, *, plots: bool = True) -> list[Path]:
    """``report.md`` (+ PNGs if ``plots``) of `identification.flight_study.flight_study`'s result."""
    folder = Path(folder)
    s = res["settings"]
    pngs: list[Path] = []
    models = list(res["fits"])
    if plots:
        pngs = [
            plot_multisine(res["multisine"], folder / "flight_multisine.png"),
            plot_flights(res["records"], folder / "flight_tests.png"),
        ]
        for model in models:
            f = res["fits"][model]
            pngs.append(plot_open_loop(f["open_loop"], res["holdout"], folder / f"flight_open_loop_{model}.png"))
            pngs.append(plot_trims(f["trims"], folder / f"flight_trims_{model}.png", flown=s["speeds"]))
    rec = res["records"][0]
    lines = [
        f"# {', '.join(models)} identified from simulated multisine flights of {s['vehicle']}\n",
        f"Truth: `{s['vehicle']}` flown with {s['truth_model']} under the cascaded controller; sensors: "
        f"{s['sensors']}; seed {s['seed']}. Flights at {', '.join(f'{v:g}' for v in s['speeds'])} m/s, "
        f"{s['cycles']} x {s['period']:g} s of excitation each (after an unexcited lead-in), logged at "
        f"{rec.log_hz:g} Hz.\n",
        *_flight_design_section(res),
        *_flight_tests_section(res),
    ]
    for model in models:
        lines += _flight_fit_section(res, model) + _flight_open_loop_section(res, model)
        lines += _flight_trim_section(res, model)
    lines += ["## Stage times [s]\n", _table(["stage", "s"], [[k, f"{v:.2f}"] for k, v in res["times"].items()])]
    if pngs:
        lines.append("Figures: " + ", ".join(f"`{p.name}`" for p in pngs) + "\n")
    (folder / "report.md").write_text("\n".join(lines), encoding="utf-8")
    return pngs


__all__ = [
    "PAPER_TABLE7",
    "PAPER_TABLE8",
    "PAPER_TABLE9",
    "PAPER_TABLE10",
    "fsoa_tables",
    "plot_design_slice",
    "plot_flights",
    "plot_multisine",
    "plot_open_loop",
    "plot_residuals",
    "plot_trims",
    "table7",
    "table8",
    "table9",
    "table10",
    "truth_study",
    "write_flight_report",
]
