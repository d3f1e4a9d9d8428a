"""`BatchedSimulation`: B vehicles, their wind and per-env parameters, stepped
at the control rate through the compiled physics.

It is the shared engine of the single environment (B = 1) and the native vector
environment (B = num_envs), so both produce the same trajectories.
"""

from __future__ import annotations

import copy
import math
import numbers
import zlib
from pathlib import Path

import numba as nb
import numpy as np

from multirotor_gym.envs.randomization import Randomization
from multirotor_gym.envs.rng import BatchRandom
from multirotor_gym.physics import kernels
from multirotor_gym.physics import params as P
from multirotor_gym.physics.dynamics import step_inplace
from multirotor_gym.physics.kernels import motor_current, rotation
from multirotor_gym.physics.models import check_model
from multirotor_gym.physics.params import PARAMETERS, params_of, refresh_stale_kernels
from multirotor_gym.physics.state import N_BODY
from multirotor_gym.physics.trim import hover_speed_estimate
from multirotor_gym.vehicles import get_vehicle
from multirotor_gym.vehicles.spec import VehicleSpec
from multirotor_gym.vehicles.validation import hover_inflow

#: Allowed ranges of the env arguments (checked at construction).
CONTROL_HZ_RANGE = (1.0, 1000.0)  # Hz
PHYSICS_HZ_RANGE = (50.0, 20000.0)  # Hz: RK4 needs a step well below the motors' ~20-70 ms time constants
MAX_NUM_ENVS = 1 << 20


def check_number(name: str, value, low: float, high: float, unit: str = "", low_open: bool = False) -> float:
    """``value`` as a float if it is a real number (not a bool) in [low, high]
    (or (low, high] with ``low_open``); else ValueError naming ``name`` and the range."""
    interval = f"{'(' if low_open else '['}{low:g}, {high:g}]{' ' + unit if unit else ''}"
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{name} must be a number in {interval}, got {type(value).__name__} {value!r}")
    x = float(value)
    if not (math.isfinite(x) and (x > low if low_open else x >= low) and x <= high):
        raise ValueError(f"{name} must be a number in {interval}, got {value!r}")
    return x


def check_rates(control_hz, physics_hz) -> tuple[float, float]:
    """(control_hz, physics_hz) as floats, each in its range and physics an integer multiple of control."""
    control_hz = check_number("control_hz", control_hz, *CONTROL_HZ_RANGE, "Hz")
    physics_hz = check_number("physics_hz", physics_hz, *PHYSICS_HZ_RANGE, "Hz")
    ratio = physics_hz / control_hz
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ValueError(
            f"physics_hz ({physics_hz:g}) must be an integer multiple (>= 1) of control_hz ({control_hz:g})"
        )
    return control_hz, physics_hz


def check_num_envs(num_envs) -> int:
    """``num_envs`` as an int in [1, MAX_NUM_ENVS] (not a bool); else ValueError."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral) or not 1 <= num_envs <= MAX_NUM_ENVS:
        raise ValueError(f"num_envs must be an integer in [1, {MAX_NUM_ENVS}], got {num_envs!r}")
    return int(num_envs)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _derived(x, volt, wind, prm, rot, heading, v_world, v_air, current, power):
    """Per env: rotation matrix (body->world, row-major), cos and sin of the yaw,
    world velocity, body-axis airspeed vector, motor currents (Eq. 16a at steady
    state) and electrical power."""
    n = volt.shape[1]
    for b in range(x.shape[0]):
        r = rot[b]
        r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7], r[8] = rotation(x[b, 6], x[b, 7], x[b, 8], x[b, 9])
        # Yaw from the nose axis projected on the horizontal; nose straight up or down: yaw 0.
        level = math.sqrt(r[0] * r[0] + r[3] * r[3])
        heading[b, 0] = r[0] / level if level > 1e-9 else 1.0
        heading[b, 1] = r[3] / level if level > 1e-9 else 0.0
        u, v, w = x[b, 3], x[b, 4], x[b, 5]
        for i in range(3):
            v_world[b, i] = r[3 * i] * u + r[3 * i + 1] * v + r[3 * i + 2] * w
            v_air[b, i] = x[b, 3 + i] - (r[i] * wind[b, 0] + r[3 + i] * wind[b, 1] + r[6 + i] * wind[b, 2])
        total = 0.0
        for i in range(n):
            vm, cur = motor_current(prm[b], x[b, N_BODY + i], volt[b, i])
            current[b, i] = cur
            total += vm * cur
        power[b] = total


# _derived inlines kernels from kernels.py, which numba's cache of this file does not
# track: the stamp (kernels.py's source and the parameter offsets) refreshes it.
_STAMP = (*kernels.STAMP, zlib.crc32(Path(kernels.__file__).read_bytes()))


@nb.njit(cache=True)
def _compiled_stamp():
    return _STAMP


refresh_stale_kernels(globals(), _compiled_stamp, _STAMP)


#: set_parameter: fields computed from others, and the allowed range of the rest
#: (default [0, inf); _POSITIVE ones also > 0).
_DERIVED = {"nu0": "mass", "inv_inertia": "inertia", "k_t": "k_v"}
_PARAMETER_RANGES = {
    "rotor_effectiveness": (0.0, 1.0),
    "spin": (-1.0, 1.0),
    "rotor_x": (-np.inf, np.inf),
    "rotor_y": (-np.inf, np.inf),
    "rotor_z": (-np.inf, np.inf),
    "coefficients": (-np.inf, np.inf),
    "inertia": (-np.inf, np.inf),
}
_POSITIVE = ("mass", "gravity", "air_density", "rotor_radius", "k_v", "R_m", "spin_inertia", "voltage_max")


class BatchedSimulation:
    """B vehicles of one spec stepped together at the control rate.

    Args:
        vehicle: preset name, `VehicleSpec` or TOML path.
        num_envs: batch size B.
        model: "model1" | "model2" | "model3".
        control_hz: rate of `step` calls [Hz]; physics_hz: RK4 rate [Hz]
            (must be an integer multiple of control_hz).
        wind: a `multirotor_gym.wind` model or None (the simulation steps its own deep
            copy, in ``self.wind``; the instance given is not touched).
        randomize: see `Randomization.from_arg`.
    """

    def __init__(
        self,
        vehicle="quad_x",
        num_envs: int = 1,
        model: str = "model1",
        control_hz: float = 100.0,
        physics_hz: float = 500.0,
        wind=None,
        randomize=None,
    ) -> None:
        num_envs = check_num_envs(num_envs)
        control_hz, physics_hz = check_rates(control_hz, physics_hz)
        ratio = physics_hz / control_hz
        self.spec: VehicleSpec = get_vehicle(vehicle)
        self.model = check_model(model)
        self.num_envs = int(num_envs)
        self.control_dt = 1.0 / control_hz
        self.substeps = int(round(ratio))
        self.physics_dt = self.control_dt / self.substeps
        self.randomization = Randomization.from_arg(randomize)
        # The simulation owns its wind: a model holds per-env state (B realisations and
        # the streams it draws from), so one instance given to two envs would be
        # re-reset by the second and then serve both. The caller's instance is left as it was.
        self.wind = copy.deepcopy(wind) if wind is not None else None
        self.random = BatchRandom(self.num_envs)
        if self.wind is not None:
            # Per-env streams: each env's turbulence depends only on its own seed.
            self.wind.reset(self.num_envs, self.random)

        n, B = self.spec.num_rotors, self.num_envs
        self.num_rotors = n
        self.base_params = params_of(self.spec, model)
        self.params = np.ascontiguousarray(np.tile(self.base_params, (B, 1)))
        self.state = np.zeros((B, N_BODY + n))
        self.state[:, 6] = 1.0
        self.voltage = np.zeros((B, n))
        self.wind_world = np.zeros((B, 3))
        self.time = np.zeros(B)
        self._work = np.empty((B, 5, N_BODY + n))
        self.rotation = np.zeros((B, 3, 3))
        #: cos and sin of the yaw (B, 2), for heading-frame observations.
        self.heading = np.zeros((B, 2))
        self.velocity_world = np.zeros((B, 3))
        self.air_velocity = np.zeros((B, 3))
        self.current = np.zeros((B, n))
        self.power = np.zeros(B)
        #: Rotor speed scale of the normalised observation: hover estimate (constant per spec).
        self.hover_speed = hover_speed_estimate(self.spec)

    # -- episode control -------------------------------------------------------
    def reset_envs(self, index: np.ndarray, states: np.ndarray) -> None:
        """Start envs ``index`` from ``states`` (len(index), 13+N): fresh parameters
        (randomized from each env's stream) and wind, time zero."""
        index = np.asarray(index, dtype=np.int64)
        for i in index:
            self.params[i] = self.randomization.apply(self.base_params, self.random.generators[i])
        self.state[index] = states
        self.time[index] = 0.0
        if self.wind is not None:
            self.wind.reset_envs(index, self.random.view(index))
        # The wind of the coming control period is drawn at the start of `step`.
        self.wind_world[index] = 0.0
        self.voltage[index] = 0.0
        self.update_derived()

    def set_parameter(self, index, name: str, value) -> None:
        """Set field ``name`` of `multirotor_gym.physics.params.PARAMETERS` in the
        parameter rows of envs ``index``, from now until each env's next reset (which
        draws fresh parameters): a payload ("mass"), battery sag ("voltage_max"), a
        weakened rotor ("rotor_effectiveness", N values in [0, 1]) or another field.
        ``value``: a number or an array of the field's size (or one row per env).
        Derived quantities follow: nu0 (Eq. 9) from "mass", the inverse from "inertia",
        k_t from "k_v". ValueError (nothing changed) for an unknown or derived field,
        a wrong shape or a non-finite or non-physical value."""
        layout = PARAMETERS.sized(N=self.num_rotors)
        if name in _DERIVED:
            raise ValueError(f"{name!r} is derived from {_DERIVED[name]!r}: set that instead")
        if name not in layout:
            raise ValueError(f"unknown parameter {name!r}; valid: {[n for n in layout.names if n not in _DERIVED]}")
        index = np.atleast_1d(np.asarray(index, dtype=np.int64))
        if index.size and (index.min() < 0 or index.max() >= self.num_envs):
            raise ValueError(f"index must hold env indices in [0, {self.num_envs}), got {index.tolist()}")
        size = layout.field(name).size
        try:
            rows = np.broadcast_to(np.asarray(value, dtype=np.float64), (index.size, size)).copy()
        except ValueError:
            raise ValueError(
                f"{name} must be a number or {size} values (or one row per env), got shape {np.shape(value)}"
            ) from None
        low, high = _PARAMETER_RANGES.get(name, (0.0, np.inf))
        if not np.isfinite(rows).all() or (rows < low).any() or (rows > high).any():
            raise ValueError(f"{name} must be finite and in [{low:g}, {high:g}], got {value!r}")
        if name in _POSITIVE and (rows <= 0).any():
            raise ValueError(f"{name} must be > 0, got {value!r}")
        if name == "inertia":
            matrices = rows.reshape(-1, 3, 3)
            if not np.allclose(matrices, matrices.transpose(0, 2, 1)) or (np.linalg.eigvalsh(matrices) <= 0).any():
                raise ValueError("inertia must be symmetric positive definite (9 values, row-major) [kg m^2]")
        if name == "voltage_max" and (rows[:, 0] <= self.params[index, layout.start("voltage_min")]).any():
            raise ValueError("voltage_max must exceed voltage_min")
        if name == "voltage_min" and (rows[:, 0] >= self.params[index, layout.start("voltage_max")]).any():
            raise ValueError("voltage_min must stay below voltage_max")
        self.params[index, layout.slice(name)] = rows
        if name == "inertia":
            self.params[index, layout.slice("inv_inertia")] = np.linalg.inv(rows.reshape(-1, 3, 3)).reshape(-1, 9)
        if name == "k_v":
            self.params[index, layout.slice("k_t")] = rows  # k_t = k_v in SI
        if name in ("mass", "gravity", "air_density", "rotor_radius"):
            prm = self.params[index]
            area = self.num_rotors * math.pi * prm[:, layout.start("rotor_radius")] ** 2
            weight = prm[:, layout.start("mass")] * prm[:, layout.start("gravity")]
            self.params[index, layout.start("nu0")] = hover_inflow(weight, prm[:, layout.start("air_density")], area)

    def step(self, voltage: np.ndarray) -> None:
        """Hold ``voltage`` (B, N) [V] for one control period."""
        np.copyto(self.voltage, voltage)
        if self.wind is not None:
            self.wind_world[:] = self.wind.step(self.control_dt, self.state[:, 0:3], self.velocity_world)
        step_inplace(self.state, self.voltage, self.wind_world, self.params, self.physics_dt, self.substeps, self._work)
        self.time += self.control_dt
        self.update_derived()

    def update_derived(self) -> None:
        _derived(
            self.state,
            self.voltage,
            self.wind_world,
            self.params,
            self.rotation.reshape(-1, 9),
            self.heading,
            self.velocity_world,
            self.air_velocity,
            self.current,
            self.power,
        )

    # -- views -------------------------------------------------------------
    @property
    def position(self) -> np.ndarray:
        return self.state[:, 0:3]

    @property
    def rates(self) -> np.ndarray:
        return self.state[:, 10:13]

    @property
    def rotor_speed(self) -> np.ndarray:
        return self.state[:, N_BODY:]

    def voltage_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-env (V_min, V_max), shape (B,) each (battery randomization moves V_max)."""
        return self.params[:, P.VMIN], self.params[:, P.VMAX]
