"""Equation-error estimation of Section V: OLS with statistics, FSOA (Algorithm 1), stepwise
regression with a stopping rule, and multivariate multiple regression (Eqs. 43-48).

All models are linear in the parameters and have no intercept (the paper's Eq. 38: y = X theta).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import stats

from multirotor_gym.identification import metrics


def _check_xz(X, z) -> tuple[np.ndarray, np.ndarray]:
    X = np.asarray(X, dtype=np.float64)
    z = np.asarray(z, dtype=np.float64)
    if X.ndim != 2 or z.ndim != 1 or X.shape[0] != z.shape[0]:
        raise ValueError(f"X must be (N, p) and z (N,), got shapes {X.shape} and {z.shape}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(z))):
        raise ValueError("X and z must be finite (no NaN or inf)")
    return X, z


def _names(names: Sequence[str] | None, p: int) -> list[str]:
    names = [f"x{j}" for j in range(p)] if names is None else list(names)
    if len(names) != p:
        raise ValueError(f"names has {len(names)} entries for {p} regressors")
    return names


def _solve(X: np.ndarray, z: np.ndarray, names: list[str]) -> tuple[np.ndarray, np.ndarray]:
    """Least squares by QR with column scaling; returns (theta, (X'X)^-1). Raises on rank deficiency."""
    scale = np.linalg.norm(X, axis=0)
    zero = scale == 0
    if np.any(zero):
        raise ValueError(f"regressor column(s) {[names[j] for j in np.flatnonzero(zero)]} are identically zero")
    Xs = X / scale
    q, r = np.linalg.qr(Xs)
    d = np.abs(np.diag(r))
    if d.min() <= 1e-12 * d.max():
        raise ValueError(
            f"regressors are linearly dependent (condition > 1e12); the weakest is {names[int(np.argmin(d))]!r}"
        )
    theta_s = np.linalg.solve(r, q.T @ z)
    r_inv = np.linalg.inv(r)
    cov_s = r_inv @ r_inv.T
    return theta_s / scale, cov_s / np.outer(scale, scale)


@dataclass(frozen=True)
class OLSResult:
    """Ordinary least squares fit of z = X theta + noise (Eq. 38) with its statistics.

    Attributes: names; theta; std (sigma(theta_j) = sqrt(sigma2 [(X'X)^-1]_jj)); t (Eq. 49);
    p_values (Eq. 50, two-sided, N - p dof); sigma2 (Eq. 41); r2 (Eq. 39); nrmse (Eq. 40);
    tic (Eq. 51); dof; covariance; y_hat; residuals (z - y_hat).
    """

    names: list[str]
    theta: np.ndarray
    std: np.ndarray
    t: np.ndarray
    p_values: np.ndarray
    sigma2: float
    r2: float
    nrmse: float
    tic: float
    dof: int
    covariance: np.ndarray
    y_hat: np.ndarray
    residuals: np.ndarray

    def confidence_interval(self, level: float = 0.95) -> np.ndarray:
        """(p, 2) two-sided intervals theta +- t(1 - alpha/2, dof) std."""
        half = stats.t.ppf(0.5 + level / 2, self.dof) * self.std
        return np.stack([self.theta - half, self.theta + half], axis=1)

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.names, self.theta.tolist()))


def ols(X, z, names: Sequence[str] | None = None) -> OLSResult:
    """Equation-error OLS (Klein and Morelli Ch. 5; the paper's Section V.A), no intercept."""
    X, z = _check_xz(X, z)
    n, p = X.shape
    names = _names(names, p)
    if n <= p:
        raise ValueError(f"need more samples than regressors: N = {n}, p = {p}")
    theta, xtx_inv = _solve(X, z, names)
    y_hat = X @ theta
    res = z - y_hat
    dof = n - p
    sigma2 = float(res @ res) / dof
    cov = sigma2 * xtx_inv
    std = np.sqrt(np.diag(cov))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(std > 0, theta / np.where(std > 0, std, 1.0), np.inf)
    p_values = 2.0 * stats.t.sf(np.abs(t), dof)
    return OLSResult(
        names=names,
        theta=theta,
        std=std,
        t=t,
        p_values=p_values,
        sigma2=sigma2,
        r2=metrics.r_squared(z, y_hat),
        nrmse=metrics.nrmse(z, y_hat),
        tic=metrics.tic(z, y_hat),
        dof=dof,
        covariance=cov,
        y_hat=y_hat,
        residuals=res,
    )


def _r2_of(X: np.ndarray, z: np.ndarray, ss_t: float) -> float:
    theta, *_ = np.linalg.lstsq(X, z, rcond=None)
    res = z - X @ theta
    return 1.0 - float(res @ res) / ss_t


@dataclass(frozen=True)
class FSOAResult:
    """Forward selection ordering (Algorithm 1).

    Attributes:
        names: the candidate regressors, in input order.
        order: regressor names in the order added.
        table: (p, p) R^2 values, row k = iteration k + 1, column j = candidate ``names[j]``:
            R^2(I u {x_j}) for the candidates still in C at that iteration, NaN otherwise
            (the paper's Tables 3-6).
    """

    names: list[str]
    order: list[str]
    table: np.ndarray

    def markdown(self, percent: bool = True) -> str:
        """The table as Markdown, the selected entry of each iteration in bold."""
        head = "| Iter. | " + " | ".join(self.names) + " |\n|---|" + "---|" * len(self.names) + "\n"
        rows = []
        for k, row in enumerate(self.table):
            best = self.names.index(self.order[k])
            cells = []
            for j, value in enumerate(row):
                if np.isnan(value):
                    cells.append("-")
                else:
                    text = f"{100 * value:.1f}" if percent else f"{value:.4g}"
                    cells.append(f"**{text}**" if j == best else text)
            rows.append(f"| {k + 1} | " + " | ".join(cells) + " |")
        return head + "\n".join(rows) + "\n"


def fsoa(X, z, names: Sequence[str] | None = None) -> FSOAResult:
    """Forward selection ordering algorithm (Algorithm 1): add, one at a time, the regressor
    that maximises R^2 (Eq. 39) of the model holding the regressors already chosen; no stopping
    rule (every regressor is eventually added, ordered by importance)."""
    X, z = _check_xz(X, z)
    p = X.shape[1]
    names = _names(names, p)
    ss_t = float(np.sum((z - z.mean()) ** 2))
    if ss_t == 0:
        raise ValueError("z is constant: R^2 is undefined")
    chosen: list[int] = []
    remaining = list(range(p))
    table = np.full((p, p), np.nan)
    for k in range(p):
        for j in remaining:
            table[k, j] = _r2_of(X[:, chosen + [j]], z, ss_t)
        best = max(remaining, key=lambda j: table[k, j])
        chosen.append(best)
        remaining.remove(best)
    return FSOAResult(names=names, order=[names[j] for j in chosen], table=table)


@dataclass(frozen=True)
class StepwiseResult:
    """Stepwise regression (Klein and Morelli Sec. 5.4): the selected regressors, the final OLS
    fit on them, and a log of (action, name, statistic) steps."""

    selected: list[str]
    fit: OLSResult
    steps: list[tuple[str, str, float]] = field(default_factory=list)


def stepwise(
    X,
    z,
    names: Sequence[str] | None = None,
    *,
    criterion: str = "F",
    f_in: float = 4.0,
    f_out: float = 4.0,
    max_steps: int = 200,
) -> StepwiseResult:
    """Stepwise regression for flight data, with a stopping rule.

    ``criterion="F"``: forward-backward selection with partial F statistics; a regressor enters
    if its partial F = (SS_R(without) - SS_R(with)) / sigma2(with) exceeds ``f_in`` and leaves
    if its partial F drops below ``f_out`` (Klein and Morelli recommend F_in = F_out = 4).
    ``criterion="pse"``: forward selection while the predicted squared error
    PSE = SS_R / N + sigma2_max p / N decreases, sigma2_max = var(z) (Morelli's PSE, a
    conservative upper bound on the noise variance).
    """
    X, z = _check_xz(X, z)
    n, p = X.shape
    names = _names(names, p)
    if criterion not in ("F", "pse"):
        raise ValueError(f"criterion must be 'F' or 'pse', got {criterion!r}")
    if f_out > f_in:
        raise ValueError(f"f_out ({f_out}) must be <= f_in ({f_in}) or the selection can cycle")

    def ssr(cols: list[int]) -> float:
        if not cols:
            return float(z @ z)
        theta, *_ = np.linalg.lstsq(X[:, cols], z, rcond=None)
        res = z - X[:, cols] @ theta
        return float(res @ res)

    chosen: list[int] = []
    steps: list[tuple[str, str, float]] = []
    if criterion == "pse":
        s2max = float(np.var(z))
        pse = ssr([]) / n
        while len(chosen) < min(p, n - 1):
            cands = [j for j in range(p) if j not in chosen]
            scores = {j: ssr(chosen + [j]) / n + s2max * (len(chosen) + 1) / n for j in cands}
            best = min(scores, key=scores.get)
            if scores[best] >= pse:
                break
            pse = scores[best]
            chosen.append(best)
            steps.append(("add", names[best], pse))
    else:
        for _ in range(max_steps):
            changed = False
            cands = [j for j in range(p) if j not in chosen]
            if cands and len(chosen) + 1 < n:
                base = ssr(chosen)
                f_vals = {}
                for j in cands:
                    s = ssr(chosen + [j])
                    s2 = s / (n - len(chosen) - 1)
                    f_vals[j] = (base - s) / s2 if s2 > 0 else np.inf
                best = max(f_vals, key=f_vals.get)
                if f_vals[best] > f_in:
                    chosen.append(best)
                    steps.append(("add", names[best], float(f_vals[best])))
                    changed = True
            if len(chosen) > 1:
                full = ssr(chosen)
                s2 = full / (n - len(chosen))
                f_rm = {j: (ssr([c for c in chosen if c != j]) - full) / s2 if s2 > 0 else np.inf for j in chosen}
                worst = min(f_rm, key=f_rm.get)
                if f_rm[worst] < f_out:
                    chosen.remove(worst)
                    steps.append(("remove", names[worst], float(f_rm[worst])))
                    changed = True
            if not changed:
                break
    if not chosen:
        raise ValueError("stepwise selected no regressor (no partial F above f_in)")
    chosen_sorted = sorted(chosen)
    fit = ols(X[:, chosen_sorted], z, [names[j] for j in chosen_sorted])
    return StepwiseResult(selected=[names[j] for j in chosen_sorted], fit=fit, steps=steps)


def inverse_variance_average(estimates, std) -> tuple[float, float]:
    """Eq. 43: theta = sum(beta_j theta_j) / sum(beta_j), beta_j = 1 / sigma_j^2;
    returns (theta, sigma) with sigma^2 = 1 / sum(beta_j)."""
    est = np.asarray(estimates, dtype=np.float64)
    sd = np.asarray(std, dtype=np.float64)
    if est.shape != sd.shape or est.ndim != 1 or est.size == 0:
        raise ValueError(f"estimates and std must be 1-D of equal, nonzero length, got {est.shape}, {sd.shape}")
    if np.any(~(sd > 0)):
        raise ValueError("std must be > 0")
    beta = 1.0 / sd**2
    return float(beta @ est / beta.sum()), float(1.0 / np.sqrt(beta.sum()))


@dataclass(frozen=True)
class MMRResult:
    """Multivariate multiple regression (Eqs. 44-50).

    Attributes: names; theta (Eq. 48); std; t (Eq. 49); p_values (Eq. 50, dof = N m - n_theta
    with N points and m outputs); covariance (H' R^-1 H)^-1; noise covariance ``R`` (m, m)
    (Eq. 46b); dof; y_hat (N, m); r2 and nrmse of the whole fit (R^2_MMR, NRMSE_MMR: computed
    on the outputs whitened by R^-1/2, so that each axis counts by its noise level); the
    per-axis metrics in ``axes`` (list of dicts from `metrics.fit_metrics`).
    """

    names: list[str]
    theta: np.ndarray
    std: np.ndarray
    t: np.ndarray
    p_values: np.ndarray
    covariance: np.ndarray
    R: np.ndarray
    dof: int
    y_hat: np.ndarray
    r2: float
    nrmse: float
    axes: list[dict[str, float]]

    def confidence_interval(self, level: float = 0.95) -> np.ndarray:
        half = stats.t.ppf(0.5 + level / 2, self.dof) * self.std
        return np.stack([self.theta - half, self.theta + half], axis=1)

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.names, self.theta.tolist()))


def noise_covariance(residuals) -> np.ndarray:
    """Eq. 46b: R = sum w w' / (N - 1) from residuals w (N, m) of the per-axis fits."""
    w = np.asarray(residuals, dtype=np.float64)
    if w.ndim != 2 or w.shape[0] < 2:
        raise ValueError(f"residuals must be (N >= 2, m), got {w.shape}")
    return w.T @ w / (w.shape[0] - 1)


def mmr(H, Z, R=None, names: Sequence[str] | None = None, *, axes_params: Sequence[int] | None = None) -> MMRResult:
    """Weighted least squares over all outputs at once, Eq. 48:
    theta = (sum_k H_k' R^-1 H_k)^-1 sum_k H_k' R^-1 z_k, covariance (sum_k H_k' R^-1 H_k)^-1.

    Args:
        H: (N, m, n_theta) regressor matrices H(v(k), omega(k), Omega(k)) (Eq. 44).
        Z: (N, m) measured outputs (Eq. 45).
        R: (m, m) noise covariance (Eq. 46b, e.g. `noise_covariance` of the per-axis OLS
            residuals); default: estimated from per-axis OLS on the nonzero columns of H.
            A near-singular R (noise-free data) is floored at 1e-12 of each axis' output
            variance so that the weights stay finite.
        names: the n_theta parameter names.
        axes_params: per-axis parameter counts for the per-axis sigma^2 (default: the
            number of nonzero columns of that axis).
    """
    H = np.asarray(H, dtype=np.float64)
    Z = np.asarray(Z, dtype=np.float64)
    if H.ndim != 3 or Z.shape != H.shape[:2]:
        raise ValueError(f"H must be (N, m, n_theta) and Z (N, m), got {H.shape} and {Z.shape}")
    if not (np.all(np.isfinite(H)) and np.all(np.isfinite(Z))):
        raise ValueError("H and Z must be finite (no NaN or inf)")
    n, m, k = H.shape
    names = _names(names, k)
    active = [np.flatnonzero(np.any(H[:, i, :] != 0, axis=0)) for i in range(m)]
    if R is None:
        res = np.zeros((n, m))
        for i in range(m):
            if active[i].size:
                fit = ols(H[:, i, active[i]], Z[:, i])
                res[:, i] = fit.residuals
            else:
                res[:, i] = Z[:, i]
        R = noise_covariance(res)
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (m, m):
        raise ValueError(f"R must be ({m}, {m}), got {R.shape}")
    R = R + np.diag(1e-12 * np.maximum(np.var(Z, axis=0), np.finfo(float).tiny))  # floor (noise-free data)
    evals, evecs = np.linalg.eigh(0.5 * (R + R.T))
    if evals.min() <= 0:
        raise ValueError("noise covariance R is not positive definite")
    w_half = evecs @ np.diag(evals**-0.5) @ evecs.T  # R^-1/2
    Hw = np.einsum("ij,njk->nik", w_half, H).reshape(n * m, k)
    Zw = (Z @ w_half.T).reshape(n * m)
    theta, cov = _solve(Hw, Zw, names)
    dof = n * m - k
    std = np.sqrt(np.diag(cov))
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(std > 0, theta / np.where(std > 0, std, 1.0), np.inf)
    p_values = 2.0 * stats.t.sf(np.abs(t), dof)
    y_hat = H @ theta
    yw = y_hat @ w_half.T
    zw = Z @ w_half.T
    ss_r = float(np.sum((zw - yw) ** 2))
    ss_t = float(np.sum((zw - zw.mean(axis=0)) ** 2))
    rms = np.sqrt(np.mean((zw - yw) ** 2))
    nrm = float(rms / np.mean(np.ptp(zw, axis=0)))
    counts = [a.size for a in active] if axes_params is None else list(axes_params)
    axes = [metrics.fit_metrics(Z[:, i], y_hat[:, i], counts[i]) for i in range(m)]
    return MMRResult(
        names=names,
        theta=theta,
        std=std,
        t=t,
        p_values=p_values,
        covariance=cov,
        R=R,
        dof=dof,
        y_hat=y_hat,
        r2=1.0 - ss_r / ss_t,
        nrmse=nrm,
        axes=axes,
    )


__all__ = [
    "FSOAResult",
    "MMRResult",
    "OLSResult",
    "StepwiseResult",
    "fsoa",
    "inverse_variance_average",
    "mmr",
    "noise_covariance",
    "ols",
    "stepwise",
]
