"""Batched 6-DOF flight dynamics with DC motors: derivative and RK4 stepping.

The equations are in `multirotor_gym.physics.kernels.derivative`; these
wrappers check inputs, broadcast leading batch axes and choose the serial or
the multi-threaded kernel.
"""

from __future__ import annotations

import threading

import numpy as np

from multirotor_gym.physics import kernels
from multirotor_gym.physics._batch import as_float_array, flatten_batch
from multirotor_gym.physics.models import DEFAULT_MODEL
from multirotor_gym.physics.params import batch_params, param_size, params_of
from multirotor_gym.physics.state import N_BODY
from multirotor_gym.vehicles.spec import VehicleSpec

#: Default physics rate: 500 Hz RK4 (tests/test_integration.py states the accuracy).
DEFAULT_PHYSICS_HZ = 500.0
#: Batches at least this large use the multi-threaded kernel.
PARALLEL_THRESHOLD = 128
# One parallel kernel at a time: numba's workqueue threading layer (the default,
# see multirotor_gym.threads) aborts the process when two threads launch parallel
# kernels at once; a caller that finds the kernel busy runs the serial one, which
# computes the same rows with the same code (the same result to the bit).
_PARALLEL_LOCK = threading.Lock()
_STILL_AIR = np.zeros(3)


def _prepare(spec, state, voltage, wind, model, params):
    n = spec.num_rotors
    state = np.asarray(state, dtype=np.float64)
    if state.ndim == 0 or state.shape[-1] != N_BODY + n:
        raise ValueError(f"state must have last axis {N_BODY + n} for {n} rotors, got shape {state.shape}")
    voltage = as_float_array("voltage", voltage, n)
    wind = as_float_array("wind", _STILL_AIR if wind is None else wind, 3)
    if state.ndim == 1 and voltage.ndim == 1 and wind.ndim == 1:  # one vehicle: skip broadcasting
        batch, x, volt, wnd = (), state.reshape(1, -1), voltage.reshape(1, -1), wind.reshape(1, -1)
    else:
        batch, (x, volt, wnd) = flatten_batch({"state": state, "voltage": voltage, "wind": wind})
    prm = batch_params(params_of(spec, model) if params is None else params, x.shape[0])
    if prm.shape[1] != param_size(n):
        raise ValueError(f"params rows must have {param_size(n)} entries, got {prm.shape[1]}")
    return batch, x, volt, wnd, prm


def state_derivative(
    spec: VehicleSpec,
    state,
    voltage,
    wind=None,
    model: str = DEFAULT_MODEL,
    *,
    params: np.ndarray | None = None,
) -> np.ndarray:
    """d(state)/dt, same shape as ``state`` (see `multirotor_gym.physics.state`).

    Args:
        voltage: (..., N) motor voltages [V], clipped to the spec's limits.
        wind: (..., 3) wind velocity in the world frame, NED [m/s]; None = still air.
    """
    batch, x, volt, wnd, prm = _prepare(spec, state, voltage, wind, model, params)
    dx = np.empty_like(x)
    kernels.derivative_batch(x, volt, wnd, prm, dx)
    return dx.reshape(batch + (x.shape[1],))


def step(
    spec: VehicleSpec,
    state,
    voltage,
    dt: float,
    substeps: int = 1,
    wind=None,
    model: str = DEFAULT_MODEL,
    *,
    params: np.ndarray | None = None,
) -> np.ndarray:
    """Advance ``state`` by ``substeps`` RK4 steps of ``dt`` seconds (voltage and wind
    held constant); returns the new state, input untouched.

    The quaternion is renormalised after every step and rotor speeds are
    clamped to >= 0. A state that has diverged comes back non-finite: callers
    check `numpy.isfinite` (the environments end such episodes with a reason).
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt must be finite and > 0, got {dt}")
    if int(substeps) != substeps or substeps < 1:
        raise ValueError(f"substeps must be an integer >= 1, got {substeps}")
    batch, x, volt, wnd, prm = _prepare(spec, state, voltage, wind, model, params)
    x = np.array(x, dtype=np.float64, order="C")  # never integrate the caller's array in place
    step_inplace(x, volt, wnd, prm, float(dt), int(substeps))
    return x.reshape(batch + (x.shape[1],))


def step_inplace(
    x: np.ndarray,
    volt: np.ndarray,
    wind: np.ndarray,
    prm: np.ndarray,
    dt: float,
    substeps: int,
    work: np.ndarray | None = None,
) -> None:
    """Low-level in-place RK4 on already-checked C-contiguous float64 arrays:
    x (B, 13+N), volt (B, N), wind (B, 3), prm (B, P). For hot loops (the
    vector environment); ``work`` (B, 5, 13+N) may be passed to avoid allocation."""
    if work is None:
        work = np.empty((x.shape[0], 5, x.shape[1]))
    if x.shape[0] >= PARALLEL_THRESHOLD and _PARALLEL_LOCK.acquire(blocking=False):
        try:
            kernels.rk4_batch_parallel(x, volt, wind, prm, dt, substeps, work)
        finally:
            _PARALLEL_LOCK.release()
    else:
        kernels.rk4_batch_serial(x, volt, wind, prm, dt, substeps, work)
