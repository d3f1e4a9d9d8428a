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

from multirotor_gym.layout import Field, Layout
from multirotor_gym.physics.models import airframe_active, coefficient_mask
from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES
from multirotor_gym.vehicles.spec import VehicleSpec
from multirotor_gym.vehicles.validation import hover_inflow  # noqa: F401  (re-exported: Eq. 9 for parameter rows)

#: The parameter row, declared once: the kernels' offsets below, `pack_params` and
#: the documentation are derived from it. ``N`` is the rotor count.
PARAMETERS = Layout(
    [
        Field("mass", 1, "kg", "vehicle mass m"),
        Field("gravity", 1, "m/s^2", "g"),
        Field("air_density", 1, "kg/m^3", "rho"),
        Field("rotor_radius", 1, "m", "R"),
        Field("nu0", 1, "m/s", "hover induced inflow, Eq. 9 (recomputed when mass or density are randomized)"),
        Field("k_v", 1, "V s/rad", "motor back-EMF constant (Eq. 17)"),
        Field("k_t", 1, "N m/A", "motor torque constant (Eq. 17; equals k_v in SI)"),
        Field("R_m", 1, "ohm", "motor winding resistance (Eq. 17)"),
        Field("spin_inertia", 1, "kg m^2", "J_z of one rotor and motor about its spin axis"),
        Field("voltage_min", 1, "V", "lowest commanded motor voltage"),
        Field("voltage_max", 1, "V", "highest commanded motor voltage (battery)"),
        Field("inertia", 9, "kg m^2", "airframe inertia tensor I, row-major (body FRD)"),
        Field("inv_inertia", 9, "1/(kg m^2)", "I^-1, row-major"),
        Field("drag_area", 3, "m^2", "airframe drag areas (x, y, z body); zero under Models 2 and 3"),
        Field("rate_damping", 3, "N m s", "airframe rate damping (p, q, r); zero under Models 2 and 3"),
        Field(
            "coefficients",
            len(COEFFICIENT_NAMES),
            "-",
            "rotor coefficients in COEFFICIENT_NAMES order, masked by the model (Models 2 and 3 zero some)",
        ),
        Field("rotor_x", "N", "m", "hub positions x_i (body FRD, from the CG)"),
        Field("rotor_y", "N", "m", "hub positions y_i"),
        Field("rotor_z", "N", "m", "hub positions z_i"),
        Field("spin", "N", "-", "spin direction sigma_i (+1 or -1, errata note)"),
        Field(
            "rotor_effectiveness",
            "N",
            "-",
            "ours: factor on rotor i's aerodynamic loads (1 healthy; "
            "0.7 a rotor that gives 70 % of its forces, moments and drag torque)",
        ),
    ]
)

# Offsets as plain module constants: the compiled kernels read them (numba freezes
# globals at compile time; kernels.py refreshes its on-disk cache when they change).
MASS, GRAVITY, RHO, RADIUS, NU0, KV, KT, RM, JZ, VMIN, VMAX = (
    PARAMETERS.start(name)
    for name in (
        "mass",
        "gravity",
        "air_density",
        "rotor_radius",
        "nu0",
        "k_v",
        "k_t",
        "R_m",
        "spin_inertia",
        "voltage_min",
        "voltage_max",
    )
)
INERTIA = PARAMETERS.start("inertia")  # 9 entries, row-major
INV_INERTIA = PARAMETERS.start("inv_inertia")
DRAG_AREA = PARAMETERS.start("drag_area")
RATE_DAMPING = PARAMETERS.start("rate_damping")
COEF = PARAMETERS.start("coefficients")
ROTORS = PARAMETERS.start("rotor_x")  # then y(N), z(N), sigma(N), effectiveness(N), each N entries long

#: Index of each coefficient inside a parameter row.
COEF_INDEX: dict[str, int] = {name: COEF + i for i, name in enumerate(COEFFICIENT_NAMES)}


def refresh_stale_kernels(namespace: dict, compiled_stamp, stamp: tuple) -> bool:
    """Drop a module's on-disk numba cache if it was compiled with another stamp.

    numba keys its cache by a kernel's own source file, not by the globals the kernel
    reads; the offsets above are such globals, so after a change to `PARAMETERS` the
    cached kernels of an unchanged module would index the old layout (and a kernel
    that inlines another file's kernels would keep their old code). Each kernel
    module has a cached ``compiled_stamp()`` returning the stamp (offsets, a source
    checksum) it was compiled with; when it differs from ``stamp``, every numba
    function of ``namespace`` is recompiled on its next call (``Dispatcher.recompile``
    flushes its cache). Returns whether it did."""
    if tuple(compiled_stamp()) == tuple(stamp):
        return False
    for value in list(namespace.values()):
        if hasattr(value, "recompile") and hasattr(value, "py_func"):
            value.recompile()
    return True


def param_size(num_rotors: int) -> int:
    return PARAMETERS.sized(N=num_rotors).size


#: Per-rotor fields of the row (each N entries, after the fixed ones).
PER_ROTOR_FIELDS = sum(1 for f in PARAMETERS if f.size == "N")


def rotors_of(row_size: int) -> int:
    """The rotor count N of a parameter row of ``row_size`` entries."""
    return (row_size - ROTORS) // PER_ROTOR_FIELDS


def pack_params(spec: VehicleSpec, model: str = "model1") -> np.ndarray:
    """Parameter row (1-D float64) of ``spec`` under ``model``."""
    layout = PARAMETERS.sized(N=spec.num_rotors)
    masked = airframe_active(model)
    values = {
        "mass": spec.mass,
        "gravity": spec.gravity,
        "air_density": spec.air_density,
        "rotor_radius": spec.rotor_radius,
        "nu0": spec.nu0,
        "k_v": spec.k_v,
        "k_t": spec.k_t,
        "R_m": spec.R_m,
        "spin_inertia": spec.spin_inertia,
        "voltage_min": spec.voltage_min,
        "voltage_max": spec.voltage_max,
        "inertia": spec.inertia.ravel(),
        "inv_inertia": np.linalg.inv(spec.inertia).ravel(),
        "drag_area": spec.drag_area if masked else 0.0,
        "rate_damping": spec.rate_damping if masked else 0.0,
        "coefficients": spec.coefficients.to_array() * coefficient_mask(model),
        "rotor_x": spec.rotor_positions[:, 0],
        "rotor_y": spec.rotor_positions[:, 1],
        "rotor_z": spec.rotor_positions[:, 2],
        "spin": spec.spin_directions,
        "rotor_effectiveness": 1.0,
    }
    row = layout.fill(values)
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
