"""Experiment design of Section IV: Table 2 factors, I-optimal blocks by coordinate exchange,
random and Latin-hypercube comparisons, integrated prediction variance.

A design is a set of test points in the cuboid of Table 2 (u, v, w, p, q, r, Omega_1..N).
For a model linear in its parameters, y = f(x)' theta, the prediction variance at x is
sigma^2 f(x)' (F'F)^-1 f(x), F the design's regressor matrix; its average over the cuboid is
the integrated prediction variance (IV, Montgomery's I-criterion)

    IV = trace((F'F)^-1 W),  W = mean over the cuboid of f(x) f(x)'

(sigma^2 = 1). An I-optimal design minimises it. `i_optimal_blocks` builds blocks by
coordinate exchange (Meyer and Nachtsheim, 1995): each coordinate of each point in turn is
moved to whichever of a few candidate levels lowers IV most, with rank-one updates of
(F'F)^-1, until a pass changes nothing. Each block is optimised with all earlier blocks held
fixed (augmentation, as the paper's three blocks of 300). W is estimated on a scrambled Sobol
sample. The paper used Design-Expert and a model "up to third order"; here the design model is
the postulated regressors themselves (Table 1), which is what the I-criterion is about.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.stats import qmc

FT = 0.3048  # m per ft


@dataclass(frozen=True)
class Factor:
    """One test factor: name, unit, range [low, high] in SI."""

    name: str
    unit: str
    low: float
    high: float


def table2_factors(n_rotors: int = 4) -> list[Factor]:
    """Table 2 in SI: u, v in +-60 ft/s; w in [-60, +8.7] ft/s (8.7 ft/s = nu0/2, below the
    vortex ring state); p, q, r in +-360 deg/s; Omega_i in [193, 711] rad/s."""
    rate = math.radians(360.0)
    return [
        Factor("u", "m/s", -60 * FT, 60 * FT),
        Factor("v", "m/s", -60 * FT, 60 * FT),
        Factor("w", "m/s", -60 * FT, 8.7 * FT),
        Factor("p", "rad/s", -rate, rate),
        Factor("q", "rad/s", -rate, rate),
        Factor("r", "rad/s", -rate, rate),
        *[Factor(f"Omega{i + 1}", "rad/s", 193.0, 711.0) for i in range(n_rotors)],
    ]


def decode(coded, factors: Sequence[Factor]) -> np.ndarray:
    """Coded [-1, 1] values to SI, (..., n_factors)."""
    lo = np.array([f.low for f in factors])
    hi = np.array([f.high for f in factors])
    return 0.5 * (lo + hi) + 0.5 * (hi - lo) * np.asarray(coded, dtype=np.float64)


def split_factors(x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(v_air, omega, rotor_speed) from SI factor rows (..., 6 + N) in Table 2 order."""
    x = np.asarray(x, dtype=np.float64)
    return x[..., 0:3], x[..., 3:6], x[..., 6:]


#: A design model: SI factor rows (n, n_factors) -> regressors (n, p).
DesignModel = Callable[[np.ndarray], np.ndarray]


def table1_terms(model: str = "model3") -> DesignModel:
    """The postulated regressors of Table 1 (union over the six responses, quadrotor_+ and _x
    terms included) for Model 3; ``model="model1"`` adds the inflow-slope terms of Eq. 31
    (v_x Omega_k, v_x u, v_x v with v_x = sqrt(u^2 + v^2)). Model 2 has Model 3's regressors."""
    if model not in ("model1", "model2", "model3"):
        raise ValueError(f"model must be model1, model2 or model3, got {model!r}")

    def f(x):
        x = np.asarray(x, dtype=np.float64)
        u, v, w, p, q = (x[:, k] for k in range(5))
        om = x[:, 6:]
        cols = [u, v, u * w, v * w, u * u, v * v, u * p, v * q, p * q]
        cols += [om, om**2, u[:, None] * om, v[:, None] * om, w[:, None] * om, p[:, None] * om, q[:, None] * om]
        if model == "model1":
            vx = np.hypot(u, v)
            cols += [vx[:, None] * om, vx * u, vx * v]
        return np.column_stack(cols)

    return f


def quadratic_terms(x) -> np.ndarray:
    """Full quadratic response surface (intercept, linear, two-factor and squared terms)."""
    x = np.asarray(x, dtype=np.float64)
    n, d = x.shape
    cols = [np.ones(n)] + [x[:, j] for j in range(d)]
    cols += [x[:, i] * x[:, j] for i in range(d) for j in range(i, d)]
    return np.column_stack(cols)


class _Scaled:
    """A design model with fixed column scaling (IV is invariant to it; conditioning is not)."""

    def __init__(self, model: DesignModel, factors: Sequence[Factor], seed: int):
        self.model = model
        self.factors = list(factors)
        sample = qmc.Sobol(len(self.factors), scramble=True, seed=seed).random(2**13)
        F = model(decode(2 * sample - 1, self.factors))
        self.scale = np.sqrt(np.mean(F**2, axis=0))
        if np.any(self.scale == 0):
            raise ValueError("design model has a column that is zero over the whole region")
        Fs = F / self.scale
        self.W = Fs.T @ Fs / Fs.shape[0]

    def __call__(self, coded):
        return self.model(decode(coded, self.factors)) / self.scale


def integrated_variance(
    design_coded, model: DesignModel, factors: Sequence[Factor], *, seed: int = 12345, _scaled=None
) -> float:
    """IV = trace((F'F)^-1 W) of a design (coded rows in [-1, 1]); inf if F'F is singular."""
    sm = _scaled or _Scaled(model, factors, seed)
    F = sm(np.atleast_2d(design_coded))
    M = F.T @ F
    try:
        c = np.linalg.cond(M)
        if not np.isfinite(c) or c > 1e14:
            return math.inf
        return float(np.trace(np.linalg.solve(M, sm.W)))
    except np.linalg.LinAlgError:
        return math.inf


@dataclass(frozen=True)
class Design:
    """Blocks of test points. ``coded``: list of (n_k, n_factors) arrays in [-1, 1]; ``si``: the
    same in SI; ``iv``: IV after each block (cumulative); ``factors``; ``seconds`` per block."""

    coded: list[np.ndarray]
    si: list[np.ndarray]
    iv: list[float]
    factors: list[Factor]
    seconds: list[float]

    def points(self, upto: int | None = None) -> np.ndarray:
        """All SI points of blocks [0, upto)."""
        return np.concatenate(self.si[:upto], axis=0)


def _exchange_block(sm: _Scaled, fixed: np.ndarray, x: np.ndarray, levels: np.ndarray, max_passes: int, tol: float):
    d = x.shape[1]
    Ff = sm(fixed) if fixed.size else np.zeros((0, sm.W.shape[0]))
    F = sm(x)
    M = Ff.T @ Ff + F.T @ F
    p = M.shape[0]
    M += 1e-10 * np.trace(M) / p * np.eye(p)  # tiny ridge: a random start can be rank deficient
    A = np.linalg.inv(M)
    W = sm.W
    iv = float(np.sum(A * W))
    for _ in range(max_passes):
        improved = 0
        for i in range(x.shape[0]):
            f_o = F[i]
            Af = A @ f_o
            den = 1.0 - f_o @ Af
            if den <= 1e-9:
                continue
            A1 = A + np.outer(Af, Af) / den
            B1 = A1 @ W @ A1
            iv1 = float(np.sum(A1 * W))
            cand = np.repeat(x[i][None, :], d * levels.size, axis=0)
            cand[np.arange(cand.shape[0]), np.repeat(np.arange(d), levels.size)] = np.tile(levels, d)
            Fc = sm(cand)
            U = Fc @ A1
            denom = 1.0 + np.sum(U * Fc, axis=1)
            gain = np.sum((Fc @ B1) * Fc, axis=1) / denom
            new_iv = iv1 - gain
            k = int(np.argmin(new_iv))
            if new_iv[k] < iv * (1.0 - tol):
                u = U[k]
                A = A1 - np.outer(u, u) / denom[k]
                x[i] = cand[k]
                F[i] = Fc[k]
                iv = float(new_iv[k])
                improved += 1
        if improved == 0:
            break
    return x, iv


def i_optimal_blocks(
    model: DesignModel,
    factors: Sequence[Factor],
    *,
    block_size: int = 300,
    n_blocks: int = 3,
    n_levels: int = 7,
    max_passes: int = 6,
    tol: float = 1e-6,
    seed: int = 0,
    progress: Callable[[str], None] | None = None,
) -> Design:
    """I-optimal design by coordinate exchange in ``n_blocks`` blocks of ``block_size`` points,
    each block augmenting the previous ones (module doc). Candidate levels per coordinate:
    ``n_levels`` equally spaced in [-1, 1]."""
    import time

    say = progress or (lambda msg: print(msg, file=sys.stderr))
    rng = np.random.default_rng(seed)
    sm = _Scaled(model, factors, seed + 1)
    levels = np.linspace(-1.0, 1.0, n_levels)
    d = len(factors)
    coded: list[np.ndarray] = []
    ivs, secs = [], []
    for b in range(n_blocks):
        t0 = time.perf_counter()
        fixed = np.concatenate(coded, axis=0) if coded else np.zeros((0, d))
        start = rng.uniform(-1, 1, (block_size, d))
        x, _ = _exchange_block(sm, fixed, start, levels, max_passes, tol)
        coded.append(x)
        ivs.append(integrated_variance(np.concatenate(coded), model, factors, _scaled=sm))
        secs.append(time.perf_counter() - t0)
        say(f"design block {b + 1}/{n_blocks}: {block_size} points, IV {ivs[-1]:.4g}, {secs[-1]:.1f} s")
    return Design(coded=coded, si=[decode(c, factors) for c in coded], iv=ivs, factors=list(factors), seconds=secs)


def random_design(n: int, n_factors: int, seed: int = 0) -> np.ndarray:
    """Uniform random coded design (also the paper's validation block 4)."""
    return np.random.default_rng(seed).uniform(-1, 1, (n, n_factors))


def latin_hypercube(n: int, n_factors: int, seed: int = 0) -> np.ndarray:
    """Latin-hypercube coded design (scipy.stats.qmc.LatinHypercube)."""
    return 2.0 * qmc.LatinHypercube(n_factors, seed=seed).random(n) - 1.0


def compare_designs(design: Design, model: DesignModel, seed: int = 0) -> dict[str, float]:
    """IV of the I-optimal design against a uniform random and a Latin-hypercube design of
    the same size (one draw each, ``seed``)."""
    pts = np.concatenate(design.coded)
    n, d = pts.shape
    sm = _Scaled(model, design.factors, 12345)
    return {
        "i_optimal": integrated_variance(pts, model, design.factors, _scaled=sm),
        "random": integrated_variance(random_design(n, d, seed), model, design.factors, _scaled=sm),
        "latin_hypercube": integrated_variance(latin_hypercube(n, d, seed), model, design.factors, _scaled=sm),
    }


__all__ = [
    "FT",
    "Design",
    "DesignModel",
    "Factor",
    "compare_designs",
    "decode",
    "i_optimal_blocks",
    "integrated_variance",
    "latin_hypercube",
    "quadratic_terms",
    "random_design",
    "split_factors",
    "table1_terms",
    "table2_factors",
]
