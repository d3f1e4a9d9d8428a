"""Packing a `VehicleSpec` (and a model choice) into the flat float64 parameter
vector that the compiled kernels read.

One row per vehicle: batched simulations stack rows, so every vehicle of a
batch may carry its own parameters (domain randomization, identified
coefficients) while sharing the rotor count N. The model switch (see
`multirotor_gym.physics.models`) is applied here, once, by masking
coefficients and zeroing the airframe terms: the kernels have a single code path.
"""

from __future__ import annotations

import numpy as np

from multirotor_gym.physics.models import airframe_active, coefficient_mask
from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES
from multirotor_gym.vehicles.spec import VehicleSpec

MASS, GRAVITY, RHO, RADIUS, NU0, KV, KT, RM, JZ, VMIN, VMAX = range(11)
INERTIA = 11  # 9 entries, row-major
INV_INERTIA = 20  # 9 entries, row-major
DRAG_AREA = 29  # 3 entries
RATE_DAMPING = 32  # 3 entries
COEF = 35  # 23 entries, COEFFICIENT_NAMES order
ROTORS = COEF + len(COEFFICIENT_NAMES)  # x(N), y(N), z(N), sigma(N)

#: Index of each coefficient inside a parameter row.
COEF_INDEX: dict[str, int] = {name: COEF + i for i, name in enumerate(COEFFICIENT_NAMES)}


def param_size(num_rotors: int) -> int:
    return ROTORS + 4 * num_rotors


def pack_params(spec: VehicleSpec, model: str = "model1") -> np.ndarray:
    """Parameter row (1-D float64) of ``spec`` under ``model``."""
    n = spec.num_rotors
    row = np.zeros(param_size(n))
    row[MASS] = spec.mass
    row[GRAVITY] = spec.gravity
    row[RHO] = spec.air_density
    row[RADIUS] = spec.rotor_radius
    row[NU0] = spec.nu0
    row[KV] = spec.k_v
    row[KT] = spec.k_t
    row[RM] = spec.R_m
    row[JZ] = spec.spin_inertia
    row[VMIN] = spec.voltage_min
    row[VMAX] = spec.voltage_max
    row[INERTIA : INERTIA + 9] = spec.inertia.ravel()
    row[INV_INERTIA : INV_INERTIA + 9] = np.linalg.inv(spec.inertia).ravel()
    if airframe_active(model):
        row[DRAG_AREA : DRAG_AREA + 3] = spec.drag_area
        row[RATE_DAMPING : RATE_DAMPING + 3] = spec.rate_damping
    row[COEF:ROTORS] = spec.coefficients.to_array() * coefficient_mask(model)
    row[ROTORS : ROTORS + n] = spec.rotor_positions[:, 0]
    row[ROTORS + n : ROTORS + 2 * n] = spec.rotor_positions[:, 1]
    row[ROTORS + 2 * n : ROTORS + 3 * n] = spec.rotor_positions[:, 2]
    row[ROTORS + 3 * n : ROTORS + 4 * n] = spec.spin_directions
    return row


def batch_params(params: np.ndarray, batch: int) -> np.ndarray:
    """A C-contiguous (batch, P) array from one row or a (batch, P) stack."""
    params = np.asarray(params, dtype=np.float64)
    if params.ndim == 1:
        return np.ascontiguousarray(np.broadcast_to(params, (batch, params.shape[0])))
    if params.ndim != 2 or params.shape[0] != batch:
        raise ValueError(f"params must have shape (P,) or ({batch}, P), got {params.shape}")
    return np.ascontiguousarray(params)


def params_of(spec: VehicleSpec, model: str = "model1") -> np.ndarray:
    """`pack_params`, memoised on the (immutable) spec instance; read-only result."""
    cache = spec.__dict__.setdefault("_packed_params", {})
    row = cache.get(model)
    if row is None:
        row = pack_params(spec, model)
        row.setflags(write=False)
        cache[model] = row
    return row
