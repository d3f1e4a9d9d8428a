"""The paper's Section V workflow on force/moment data: per-axis OLS with FSOA ordering, then MMR,
then validation.

Regressors are `multirotor_gym.physics.compact.compact_regressors` (Eq. 44: wrench = H theta),
restricted to the coefficients a model contains and that act on the body wrench: Model 3 has
the 12 of Table 9, Model 1 adds CHmux2, CTmux and CQmux (15). Coefficients that act only on
rotor speeds (Eq. 34) cannot be identified from forces and moments.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from multirotor_gym.identification import metrics
from multirotor_gym.identification.regression import (
    FSOAResult,
    MMRResult,
    OLSResult,
    fsoa,
    mmr,
    noise_covariance,
    ols,
)
from multirotor_gym.physics.compact import compact_regressors
from multirotor_gym.physics.models import check_model, coefficient_mask
from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES
from multirotor_gym.vehicles.spec import VehicleSpec

AXES = ("X", "Y", "Z", "L", "M", "N")


def identifiable(spec: VehicleSpec, model: str = "model3") -> list[str]:
    """Coefficients of ``model`` whose column of H is not identically zero for ``spec``
    (probed at random states in the Table 2 ranges)."""
    check_model(model)
    rng = np.random.default_rng(0)
    n = spec.num_rotors
    H = compact_regressors(
        spec,
        rng.uniform(-18, 18, (64, 3)),
        rng.uniform(-6, 6, (64, 3)),
        rng.uniform(200, 700, (64, n)),
    )
    used = np.any(H != 0, axis=(0, 1)) & (coefficient_mask(model) > 0)
    return [name for name, keep in zip(COEFFICIENT_NAMES, used) if keep]


def regressors(spec: VehicleSpec, v_air, omega, rotor_speed, model: str = "model3") -> tuple[np.ndarray, list[str]]:
    """(H, names): H of shape (N, 6, n_theta) over the identifiable coefficients of ``model``."""
    names = identifiable(spec, model)
    cols = [COEFFICIENT_NAMES.index(c) for c in names]
    H = compact_regressors(spec, v_air, omega, rotor_speed)
    return H[..., cols], names


@dataclass(frozen=True)
class Identification:
    """Result of `identify`.

    Attributes:
        names: identified coefficients (columns of H).
        per_axis: OLS fit of each axis on its own nonzero columns (Table 7).
        axis_names: the regressor names of each axis.
        ordering: FSOA of each axis (Tables 3-6).
        mmr: the multivariate fit (Tables 8-9).
        validation: per-axis metrics of the MMR model on the validation data (Table 10), or None.
    """

    names: list[str]
    per_axis: list[OLSResult]
    axis_names: list[list[str]]
    ordering: list[FSOAResult]
    mmr: MMRResult
    validation: list[dict[str, float]] | None

    def coefficients(self) -> dict[str, float]:
        return self.mmr.as_dict()


def identify(
    H, Z, names, *, H_val=None, Z_val=None, order: bool = True, nonnegative=(), progress=None
) -> Identification:
    """Per-axis OLS (+ FSOA if ``order``), MMR with R from the per-axis residuals (Eq. 46b),
    and validation metrics if validation data are given.

    Args:
        H: (N, 6, n_theta) regressors; Z: (N, 6) measured wrench (rotor-derived part).
        names: the n_theta coefficient names.
        H_val, Z_val: validation block (same layout), optional.
        nonnegative: coefficients that must be >= 0 (e.g. "CQ0": `RotorCoefficients`
            requires it). If the MMR estimate of one is negative it is fixed at 0 and the MMR
            is repeated without it (the solution of the bound-constrained problem when that
            bound alone is active); its std, t and P are then NaN.
        progress: optional callable(str) told each stage.
    """
    H = np.asarray(H, dtype=np.float64)
    Z = np.asarray(Z, dtype=np.float64)
    say = progress or (lambda _msg: None)
    per_axis, axis_names, ordering = [], [], []
    residuals = np.zeros_like(Z)
    for i, axis in enumerate(AXES):
        cols = np.flatnonzero(np.any(H[:, i, :] != 0, axis=0))
        nm = [names[j] for j in cols]
        say(f"axis {axis}: OLS on {len(nm)} regressors" + (" + FSOA" if order else ""))
        fit = ols(H[:, i, cols], Z[:, i], nm)
        per_axis.append(fit)
        axis_names.append(nm)
        residuals[:, i] = fit.residuals
        if order:
            ordering.append(fsoa(H[:, i, cols], Z[:, i], nm))
    say("MMR (Eq. 48)")
    R = noise_covariance(residuals)
    result = mmr(H, Z, R, names)
    names = list(names)
    negative = [c for c in nonnegative if c in names and result.theta[names.index(c)] < 0]
    if negative:
        say(f"MMR again with {negative} fixed at 0 (negative estimates)")
        keep = [j for j, c in enumerate(names) if c not in negative]
        sub = mmr(H[..., keep], Z, R, [names[j] for j in keep])
        full = {f: np.full(len(names), np.nan) for f in ("theta", "std", "t", "p_values")}
        for f in full:
            full[f][keep] = getattr(sub, f)
        full["theta"][[names.index(c) for c in negative]] = 0.0
        full["covariance"] = np.full((len(names), len(names)), np.nan)
        full["covariance"][np.ix_(keep, keep)] = sub.covariance
        result = dataclasses.replace(sub, names=names, **full)
    validation = None
    if H_val is not None and Z_val is not None:
        y = np.asarray(H_val) @ result.theta
        Zv = np.asarray(Z_val, dtype=np.float64)
        validation = [metrics.fit_metrics(Zv[:, i], y[:, i], len(axis_names[i])) for i in range(len(AXES))]
    return Identification(
        names=list(names),
        per_axis=per_axis,
        axis_names=axis_names,
        ordering=ordering,
        mmr=result,
        validation=validation,
    )


__all__ = ["AXES", "Identification", "identifiable", "identify", "regressors"]
