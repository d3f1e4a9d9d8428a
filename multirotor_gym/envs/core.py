"""Batched episode logic shared by the single env and the native vector env.

`Task` subclasses (one per env id, in their own files) say how episodes start,
what the reference is and how it moves, which extra observations the policy
gets and how the reward is shaped. `EpisodeBatch` runs B episodes of one task
on a `BatchedSimulation`: action mapping, observation assembly, reward,
termination and info. The single env is an `EpisodeBatch` with B = 1, which is
why single and vector envs give identical trajectories for identical seeds.

Observation (float32): the blocks declared in `multirotor_gym.envs.layout`
(position error, velocity, attitude, body rates, rotor speeds, previous action,
the task's own blocks, then the error integral and the heading error where their
options are on); `EpisodeBatch.observation_layout` is an env's own, with offsets.

``error_integral=tau`` (ours; seconds, off by default or with 0) appends the position
error's leaky integral I, updated after every control step of length dt with the
new error e as I <- a I + (1 - a) tau e, a = exp(-dt / tau), and zero at an
episode's start: a constant error e gives I -> tau e. A memoryless policy can
only hold an offset-free hover if its trim is exact; with I it can act like the
integral term of a PID controller (steady wind, a trim that drifts in training).
With ``error_integral_radius=r`` the update takes in e only while |e| < r
(conditional integration): the integral then measures the small steady offsets
near the target instead of the start transient, which otherwise sets its scale
(and the observation normalisation's).

``observation_frame="heading"`` (ours) expresses every world vector of the
observation (position error, velocity and the task block's vectors) in the
heading frame: the world NED frame turned by the current yaw, so that x points
along the nose projected on the horizontal. The attitude block is then the tilt
alone (rotation body -> heading frame) and the heading error is appended. The
dynamics without wind do not depend on yaw, so a policy sees the same
observation for the same flight at any heading and need not learn the control
law once per heading. ``"world"`` (the default) is the layout of the table.

Action: one value per rotor in [-1, 1] (values beyond are clipped), mapped
affinely to the motor voltage v_i = V_min + (a_i + 1) / 2 (V_max - V_min)
(per env: battery randomization changes V_max). NaN/inf, wrong shapes and
non-numeric dtypes raise ValueError.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from typing import Any

import numba as nb
import numpy as np

from multirotor_gym.envs.layout import DEFAULT_REWARD_WEIGHTS, KERNEL_TERMS, REWARD_TERMS, observation_layout
from multirotor_gym.envs.options import EnvOptions
from multirotor_gym.envs.simulation import BatchedSimulation, check_num_envs, check_number, check_rates
from multirotor_gym.layout import Field, Layout
from multirotor_gym.physics.state import N_BODY, quat_multiply
from multirotor_gym.wind.scale import MAX_WIND_SCALE

MAX_RATE = 50.0  # rad/s: beyond this the episode is called diverged
MAX_SPEED = 60.0  # m/s
VELOCITY_BOUND = 40.0
TERMINATION_REASONS = ("", "ground_contact", "out_of_bounds", "diverged")
_REASON_NAMES = np.array(TERMINATION_REASONS, dtype=object)

POSITION_SCALE = 1.0  # m
PRECISION_SCALE = 0.1  # m
OBSERVATION_FRAMES = ("world", "heading")
ACTIONS = ("voltage", "rotor_speed")
#: Reward components the step kernel computes (its columns: `REWARD_TERMS` offsets).
STEP_TERMS = KERNEL_TERMS
_STEP_KEYS = tuple(f"reward_{name}" for name in STEP_TERMS)
# Column of each term the kernel computes, in the kernel's own order (passed at run
# time: numba would freeze module constants into its disk cache).
_KERNEL_COLUMNS = np.array(
    [
        STEP_TERMS.index(name)
        for name in (
            "position",
            "precision",
            "velocity",
            "attitude",
            "heading",
            "rate",
            "smoothness",
            "energy",
            "rate_precision",
            "heading_precision",
            "alive",
            "crash",
            "yaw_rate",
        )
    ],
    dtype=np.int64,
)
RATE_PRECISION_SCALE = 0.1  # rad/s
HEADING_PRECISION_SCALE = 0.1  # rad
#: Success rules that command a heading hold it within this [rad] (5 deg).
HEADING_TOLERANCE = math.radians(5.0)
#: The most each capped penalty of `_common_terms` costs on a step, before its weight: speed
#: error 5 m/s, 1 - R33 and 1 - cos(yaw error) at most 2, |rates| and |yaw rate| 5 rad/s, the squared action
#: change per rotor at most 4 (actions in [-1, 1]), power 5 x hover.
PENALTY_CAPS = {
    "velocity": 5.0,
    "attitude": 2.0,
    "heading": 2.0,
    "rate": 5.0,
    "yaw_rate": 5.0,
    "smoothness": 4.0,
    "energy": 5.0,
}
#: The shaping bonuses (`REWARD_TERMS` of kind "bonus" but the alive bonus), each at most 1
#: before its weight.
BONUS_TERMS = tuple(f.name for f in REWARD_TERMS.fields if f.unit == "bonus" and f.name != "alive")


def worst_step_penalty(weights: Mapping[str, float], task_caps: Mapping[str, float]) -> float:
    """The most the shaping terms can take from a step that does not end the episode: each
    penalty (`PENALTY_CAPS` and the task's ``task_caps``) at its cap times a positive weight,
    and each bonus with a negative weight at -weight (ours)."""
    caps = {**PENALTY_CAPS, **task_caps}
    return sum(max(weights[k], 0.0) * cap for k, cap in caps.items()) + sum(max(-weights[k], 0.0) for k in BONUS_TERMS)


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _common_terms(
    x,
    rot,
    v_world,
    power,
    err,
    offset,
    vel_ref,
    yaw_ref,
    action,
    prev_action,
    hover_power,
    bound,
    ceiling,
    weights,
    col,
    terms,
    norms,
    reason,
    reward,
):
    """Per env: the weighted reward components of STEP_TERMS, the term computed in
    slot i in column ``col[i]`` (slots in the order of `_KERNEL_COLUMNS`) (+weight * bonus for
    "position" and "precision", on |err| + offset, "rate_precision", "heading_precision" and "alive";
    -weight * capped penalty for the other shaping terms; -weight once for "crash"),
    their sum (``reward``), |position error| and |body rates| (``norms``) and the
    termination code (0 running, 1 ground contact, 2 out of bounds, 3 diverged)."""
    n = action.shape[1]
    for b in range(x.shape[0]):
        e = math.sqrt(err[b, 0] ** 2 + err[b, 1] ** 2 + err[b, 2] ** 2)
        dv = 0.0
        for i in range(3):
            dv += (v_world[b, i] - vel_ref[b, i]) ** 2
        smooth = 0.0
        for i in range(n):
            smooth += (action[b, i] - prev_action[b, i]) ** 2
        terms[b, col[0]] = weights[col[0]] * math.exp(-(e + offset[b]) / POSITION_SCALE)
        terms[b, col[1]] = weights[col[1]] * math.exp(-(e + offset[b]) / PRECISION_SCALE)
        terms[b, col[2]] = -weights[col[2]] * min(math.sqrt(dv), 5.0)
        terms[b, col[3]] = -weights[col[3]] * (1.0 - rot[b, 2, 2])
        yaw_error = math.atan2(rot[b, 1, 0], rot[b, 0, 0]) - yaw_ref[b]
        terms[b, col[4]] = -weights[col[4]] * (1.0 - math.cos(yaw_error))
        rate_norm = math.sqrt(x[b, 10] ** 2 + x[b, 11] ** 2 + x[b, 12] ** 2)
        norms[b, 0] = e
        norms[b, 1] = rate_norm
        terms[b, col[5]] = -weights[col[5]] * min(rate_norm, 5.0)
        # Ours: the yaw rate alone, so that a spin can be charged without charging the
        # roll and pitch rates that flying needs (the "rate" term charges all three).
        terms[b, col[12]] = -weights[col[12]] * min(abs(x[b, 12]), 5.0)
        terms[b, col[6]] = -weights[col[6]] * smooth / n
        terms[b, col[7]] = -weights[col[7]] * min(power[b] / hover_power, 5.0)
        terms[b, col[8]] = weights[col[8]] * math.exp(-rate_norm / RATE_PRECISION_SCALE)
        # Ours: 1 - cos is flat near the reference (0.004 at 5 deg), so the heading term
        # alone barely rewards the last degrees; this bonus is sharp there, like "precision".
        yaw_gap = abs(math.atan2(math.sin(yaw_error), math.cos(yaw_error)))
        terms[b, col[9]] = weights[col[9]] * math.exp(-yaw_gap / HEADING_PRECISION_SCALE)
        code = 0
        if e > bound or -x[b, 2] > ceiling:
            code = 2
        if -x[b, 2] <= 0.0:
            code = 1
        finite = True
        for j in range(x.shape[1]):
            if not math.isfinite(x[b, j]):
                finite = False
        speed = max(abs(x[b, 3]), abs(x[b, 4]), abs(x[b, 5]))
        rate = max(abs(x[b, 10]), abs(x[b, 11]), abs(x[b, 12]))
        if not finite or speed > MAX_SPEED or rate > MAX_RATE:
            code = 3
            for k in range(terms.shape[1]):
                terms[b, k] = 0.0  # no meaningful shaping (nor alive bonus) on a diverged state
        else:
            terms[b, col[10]] = weights[col[10]]  # alive
        terms[b, col[11]] = -weights[col[11]] if code > 0 else 0.0  # crash
        total = 0.0
        for k in range(terms.shape[1]):
            total += terms[b, k]
        reward[b] = total
        reason[b] = code


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _info_terms(x, air, err, nu0, radius, out):
    """Per env: |position error|, airspeed, the model-validity flags (vortex-ring
    risk, advance ratio > 0.5, a rotor stopped) and |body rates|."""
    for b in range(x.shape[0]):
        out[b, 0] = math.sqrt(err[b, 0] ** 2 + err[b, 1] ** 2 + err[b, 2] ** 2)
        horizontal = math.sqrt(air[b, 0] ** 2 + air[b, 1] ** 2)
        out[b, 1] = math.sqrt(horizontal**2 + air[b, 2] ** 2)
        slowest = x[b, 13]
        for j in range(14, x.shape[1]):
            slowest = min(slowest, x[b, j])
        # Errata note: descent faster than nu0/2 approaches the vortex-ring state;
        # the advance ratio is valid up to about 0.5; a rotor held at zero speed
        # means the command asked for a negative speed.
        out[b, 2] = 1.0 if air[b, 2] > 0.5 * nu0 else 0.0
        out[b, 3] = 1.0 if horizontal > 0.5 * radius * slowest else 0.0
        out[b, 4] = 1.0 if slowest <= 0.0 else 0.0
        out[b, 5] = math.sqrt(x[b, 10] ** 2 + x[b, 11] ** 2 + x[b, 12] ** 2)


@nb.njit(cache=True, nogil=True, inline="always")
def _put(row, j, x, y, z, c, s, turn):
    """Write the vector (x, y, z) at row[j:j+3], turned by minus the yaw (c, s) if ``turn``."""
    if turn:
        row[j], row[j + 1] = c * x + s * y, c * y - s * x
    else:
        row[j], row[j + 1] = x, y
    row[j + 2] = z


@nb.njit(cache=True, nogil=True)
def _turn_by_yaw(vectors, heading):
    """Vectors (B, M, 3) turned by minus the yaw whose cos, sin are ``heading`` (B, 2)."""
    out = np.empty_like(vectors)
    for b in range(vectors.shape[0]):
        for m in range(vectors.shape[1]):
            _put(out[b, m], 0, vectors[b, m, 0], vectors[b, m, 1], vectors[b, m, 2], heading[b, 0], heading[b, 1], True)
    return out


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _observation(
    rows,
    err,
    v_world,
    rot,
    x,
    heading,
    yaw_ref,
    hover_speed,
    prev_action,
    extra,
    integral,
    at,
    turn,
    noise,
    low,
    high,
    out,
):
    """For the envs ``rows`` (R,): the observation into ``out`` (R, D) float32 (row r:
    env rows[r]), each block at its offset ``at`` (`_OBSERVATION_SLOTS` order, -1:
    absent), in the heading frame if ``turn``; ``extra`` (B, k) is the task's blocks,
    ``integral`` (B, 3) the error integral (observation frame); ``noise`` (R, D) is added
    when given (shape (0, 0) for none); non-finite entries become 0, then every entry is
    clipped to [low, high]."""
    n = prev_action.shape[1]
    k = extra.shape[1]
    pos, vel, att, rates, rotors, prev, task, integ, head = (
        at[0],
        at[1],
        at[2],
        at[3],
        at[4],
        at[5],
        at[6],
        at[7],
        at[8],
    )
    row = np.empty(out.shape[1])
    for r in range(rows.shape[0]):
        b = rows[r]
        c, s = heading[b, 0], heading[b, 1]
        _put(row, pos, err[b, 0], err[b, 1], err[b, 2], c, s, turn)
        _put(row, vel, v_world[b, 0], v_world[b, 1], v_world[b, 2], c, s, turn)
        # Columns of the rotation matrix are the body axes in world coordinates;
        # turning them gives the rotation body -> heading frame (the tilt alone).
        for col in range(3):
            if turn:
                row[att + col] = c * rot[b, 0, col] + s * rot[b, 1, col]
                row[att + 3 + col] = c * rot[b, 1, col] - s * rot[b, 0, col]
            else:
                row[att + col] = rot[b, 0, col]
                row[att + 3 + col] = rot[b, 1, col]
            row[att + 6 + col] = rot[b, 2, col]
        row[rates], row[rates + 1], row[rates + 2] = x[b, 10], x[b, 11], x[b, 12]
        for i in range(n):
            row[rotors + i] = x[b, N_BODY + i] / hover_speed - 1.0
            row[prev + i] = prev_action[b, i]
        for i in range(k):
            row[task + i] = extra[b, i]
        if integ >= 0:
            row[integ], row[integ + 1], row[integ + 2] = integral[b, 0], integral[b, 1], integral[b, 2]
        if head >= 0:
            c_ref, s_ref = math.cos(yaw_ref[b]), math.sin(yaw_ref[b])
            row[head] = s * c_ref - c * s_ref
            row[head + 1] = c * c_ref + s * s_ref
        for j in range(row.shape[0]):
            value = row[j] + noise[r, j] if noise.shape[0] else row[j]
            if not math.isfinite(value):  # a diverged env: keep the observation inside the space
                value = 0.0
            out[r, j] = min(max(value, low[j]), high[j])


#: The observation blocks whose offsets `_observation` receives, in its order ("task": the first task block).
_OBSERVATION_SLOTS = (
    "position_error",
    "velocity",
    "attitude",
    "body_rates",
    "rotor_speeds",
    "previous_action",
    "task",
    "error_integral",
    "heading_error",
)


MAX_EPISODE_SECONDS = 3600.0  # s
MAX_ERROR_INTEGRAL_RADIUS = 100.0  # m
MAX_OBS_NOISE = 1.0  # std, in the observation's units (m, m/s, rad/s, ...)
MAX_ERROR_INTEGRAL = 100.0  # s
MAX_REWARD_WEIGHT = 1000.0


def check_level(name: str, value, high: float, unit: str) -> float | tuple[float, float]:
    """``value`` as a number in [0, ``high``], or as a (low, high) pair of them with
    low <= high (a level drawn uniformly per episode); else ValueError naming ``name``."""
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise ValueError(f"{name} as a range must be a pair (low, high), got {value!r}")
        lo, hi = (check_number(name, v, 0.0, high, unit) for v in value)
        if lo > hi:
            raise ValueError(f"{name} range must have low <= high, got {value!r}")
        return (lo, hi)
    return check_number(name, value, 0.0, high, unit)


def check_obs_noise(value) -> float | tuple[float, float]:
    """``obs_noise`` as a std in [0, MAX_OBS_NOISE], or as a (low, high) pair of them
    with low <= high (a std drawn uniformly per episode); else ValueError naming it."""
    return check_level("obs_noise", value, MAX_OBS_NOISE, "(std of the Gaussian noise on every observation entry)")


def check_wind_scale(value) -> float | tuple[float, float]:
    """``wind_scale`` as a factor in [0, MAX_WIND_SCALE], or as a (low, high) pair of them
    with low <= high (a factor drawn uniformly per episode); else ValueError naming it."""
    return check_level("wind_scale", value, MAX_WIND_SCALE, "(factor on the whole wind)")


def checked_action(action, shape: tuple[int, ...], meaning: str, name: str = "action") -> np.ndarray:
    """``action`` as a float64 array of exactly ``shape``, clipped to [-1, 1].

    Raises ValueError with one line that names ``name`` (the action, not what it
    would become downstream) for a non-numeric or boolean dtype, a wrong shape or
    a NaN/inf entry. Nothing is changed before the check: callers validate first."""
    try:
        arr = np.asarray(action)
    except (TypeError, ValueError):  # ragged sequences and the like
        raise ValueError(
            f"{name} must be a real numeric array of shape {shape} ({meaning}), got {type(action).__name__}"
        ) from None
    if arr.dtype.kind not in "fiu" or arr.dtype == np.bool_:
        raise ValueError(f"{name} must be a real numeric array ({meaning}), got dtype {arr.dtype}")
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape} ({meaning}), got {arr.shape}")
    arr = arr.astype(np.float64, copy=False)
    if not math.isfinite(arr.sum()) and not np.isfinite(arr).all():
        raise ValueError(f"{name} contains NaN or inf; expected values in [-1, 1] ({meaning})")
    return np.minimum(np.maximum(arr, -1.0), 1.0)


def task_weights(task_class: type[Task], reward_weights: Mapping[str, float] | None = None) -> dict[str, float]:
    """The reward weights of a task: `DEFAULT_REWARD_WEIGHTS`, the task's own, then the
    user's ``reward_weights`` (each checked: a known name, a number in [-1000, 1000]); a task
    with `Task.alive_outweighs_penalties` derives its alive bonus from the result."""
    weights = {**DEFAULT_REWARD_WEIGHTS, **task_class.reward_weights}
    if reward_weights is not None and not isinstance(reward_weights, Mapping):
        raise ValueError(
            f"reward_weights must be a dict {{name: weight}} with names in {sorted(weights)}, "
            f"got {type(reward_weights).__name__} {reward_weights!r}"
        )
    for key, value in (reward_weights or {}).items():
        if key not in weights:
            raise ValueError(f"unknown reward weight {key!r}; valid: {sorted(weights)}")
        weights[key] = check_number(f"reward weight {key!r}", value, -MAX_REWARD_WEIGHT, MAX_REWARD_WEIGHT)
    if task_class.alive_outweighs_penalties and "alive" not in (reward_weights or {}):
        weights["alive"] = math.floor(10.0 * worst_step_penalty(weights, task_class.penalty_caps) + 1.0) / 10.0
    return weights


class Task:
    """Base class of a batched task. Subclasses declare their `observation_blocks`
    (and `task_reward_terms`) and implement `sample_episode` and (optionally)
    `advance`, `extra_obs`, `reward_terms`."""

    name = "task"
    default_episode_seconds = 10.0
    #: The task's own observation blocks, after the common ones (sizes may be symbols
    #: that `block_sizes` resolves); `extra_obs` returns them in this order.
    observation_blocks: tuple[Field, ...] = ()
    #: The task's own reward terms (penalties from `reward_terms`, weighted by `reward_weights`).
    task_reward_terms: tuple[Field, ...] = ()
    #: Flight volume: |position error| above this ends the episode [m].
    bound = 20.0
    ceiling = 100.0  # m altitude
    #: An episode succeeds when it does not crash and `success` holds at every step
    #: of its final window of this many seconds (0: at the final step).
    success_window = 2.0
    reward_weights: dict[str, float] = {}
    #: True: unless the user sets "alive", the alive bonus is `worst_step_penalty` rounded up
    #: to the next 0.1, so that no step survived scores below 0 and ending the episode never
    #: pays, whatever the weights (ForwardFlight, whose commands change mid-episode).
    alive_outweighs_penalties = False
    #: The cap of each of the task's own penalties (`reward_terms`), for `worst_step_penalty`.
    penalty_caps: dict[str, float] = {}
    #: Observation entries (block, index in the block) that are 0 by the task's definition
    #: and that ``obs_noise`` spares (no sensor reports noise on them, and observation
    #: normalisation after noise-free training, std 0 there, would blow the noise up).
    structural_zeros: tuple[tuple[str, int], ...] = ()
    #: The env's keyword arguments: the common `EnvOptions` plus the task's own fields.
    options_class: type[EnvOptions] = EnvOptions

    @classmethod
    def wind_of(cls, options: EnvOptions):
        """The wind argument the simulation gets (a task may supply a default)."""
        return options.wind

    @classmethod
    def wind_ramp_of(cls, options: EnvOptions) -> float:
        """Seconds over which the wind builds up after each reset (`multirotor_gym.wind.WindRamp`;
        0: the full wind from the first step). A task with an option for it overrides this."""
        return 0.0

    def __init__(self, sim: BatchedSimulation, options: EnvOptions, episode_seconds: float) -> None:
        """``options``: the env's options (an instance of `options_class`);
        ``episode_seconds``: the episode length in whole control steps [s]."""
        self.sim = sim
        self.options = options
        self.observation_frame = options.observation_frame
        self.episode_seconds = episode_seconds
        B = sim.num_envs
        self.target = np.zeros((B, 3))
        self.velocity_ref = np.zeros((B, 3))
        self.acceleration_ref = np.zeros((B, 3))
        self.yaw_ref = np.zeros(B)
        self._no_offset = np.zeros(B)

    # -- to implement ------------------------------------------------------
    def sample_episode(self, index: np.ndarray, rng) -> np.ndarray:
        """Draw targets/references for envs ``index`` and return their initial states
        (len(index), 13+N). ``rng`` is a Generator-like view whose first axis is the env."""
        raise NotImplementedError

    def advance(self) -> None:
        """Move references after a control step (`sim.time` already advanced)."""

    def extra_obs(self) -> np.ndarray:
        """The task's observation blocks (B, k), world vectors in `to_observation_frame`."""
        return np.zeros((self.sim.num_envs, 0))

    def block_sizes(self) -> dict[str, int]:
        """Values of the symbols in the sizes of `observation_blocks` (e.g. a lookahead)."""
        return {}

    def observation_bounds(self) -> dict[str, tuple[float, float]]:
        """(low, high) of each of the task's observation blocks."""
        return {}

    def reward_terms(self) -> dict[str, np.ndarray]:
        """Task-specific penalties (positive numbers, weighted by `reward_weights`)."""
        return {}

    def bonus_offset(self) -> np.ndarray:
        """Per env: distance [m] added to |position error| in the position and
        precision bonuses (Waypoint: the rest of the course). Zero by default."""
        return self._no_offset

    def success(self, error: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """Per env: is the vehicle doing what the task asks right now (for evaluation)?
        ``error`` is |position error| [m] and ``rate`` |body rates| [rad/s], per env."""
        return error < 0.1

    def heading_gap(self) -> tuple[np.ndarray, np.ndarray]:
        """Per env: cos and sin of yaw - ``yaw_ref``, from the cos, sin of the yaw in
        `BatchedSimulation.heading`."""
        c, s = self.sim.heading[:, 0], self.sim.heading[:, 1]
        c_ref, s_ref = np.cos(self.yaw_ref), np.sin(self.yaw_ref)
        return c * c_ref + s * s_ref, s * c_ref - c * s_ref

    def heading_held(self, tolerance: float = HEADING_TOLERANCE) -> np.ndarray:
        """Per env: is the yaw within ``tolerance`` [rad] of the heading reference ``yaw_ref``?"""
        return self.heading_gap()[0] > math.cos(tolerance)

    # -- shared ------------------------------------------------------------
    def to_observation_frame(self, vectors: np.ndarray) -> np.ndarray:
        """World NED vectors (B, ..., 3) as the observation gives them: unchanged in
        the world frame, turned by minus the current yaw about down in the heading frame."""
        if self.observation_frame == "world":
            return vectors
        flat = np.ascontiguousarray(vectors, dtype=np.float64).reshape(len(vectors), -1, 3)
        return _turn_by_yaw(flat, self.sim.heading).reshape(vectors.shape)

    def position_error(self) -> np.ndarray:
        return self.target - self.sim.position

    def reference(self) -> dict[str, np.ndarray]:
        """Current reference for model-based controllers (world NED): position
        (NaN entries = axis not tracked), velocity, acceleration, yaw."""
        return {
            "position": self.target,
            "velocity": self.velocity_ref,
            "acceleration": self.acceleration_ref,
            "yaw": self.yaw_ref,
        }


class EpisodeBatch:
    """B episodes of one task: the engine behind both env classes."""

    def __init__(
        self, task_class: type[Task], num_envs: int = 1, options: EnvOptions | None = None, **kwargs: Any
    ) -> None:
        """``options`` (an instance of ``task_class.options_class``) or the same as
        keyword arguments (TypeError for an unknown name)."""
        if options is None:
            options = task_class.options_class.from_kwargs(kwargs)
        elif kwargs or not isinstance(options, task_class.options_class):
            raise TypeError(f"pass options as one {task_class.options_class.__name__} or as keyword arguments")
        self.options = options
        self._build(task_class, num_envs, options)

    def _build(self, task_class: type[Task], num_envs: int, options: EnvOptions) -> None:
        from multirotor_gym.wind import WindRamp, WindScale, make_wind

        o = options
        control_hz, physics_hz, episode_seconds, obs_noise = o.control_hz, o.physics_hz, o.episode_seconds, o.obs_noise
        observation_frame, error_integral, reward_weights = o.observation_frame, o.error_integral, o.reward_weights
        wind = task_class.wind_of(o)

        # Every argument is checked before anything is built (one line naming the
        # field and its allowed range); the vehicle and the task options are checked
        # by their own constructors.
        num_envs = check_num_envs(num_envs)
        control_hz, physics_hz = check_rates(control_hz, physics_hz)
        seconds = task_class.default_episode_seconds if episode_seconds is None else episode_seconds
        check_number("episode_seconds", seconds, 1.0 / control_hz, MAX_EPISODE_SECONDS, "s")
        obs_noise = check_obs_noise(obs_noise)
        wind_scale = check_wind_scale(o.wind_scale)
        if o.action not in ACTIONS:
            raise ValueError(f"action must be one of {list(ACTIONS)}, got {o.action!r}")
        if observation_frame not in OBSERVATION_FRAMES:
            raise ValueError(f"observation_frame must be one of {list(OBSERVATION_FRAMES)}, got {observation_frame!r}")
        if error_integral is not None:
            if isinstance(error_integral, bool) or not isinstance(error_integral, numbers.Real):
                raise ValueError(
                    f"error_integral must be None or 0 (off) or a time constant in (0, "
                    f"{MAX_ERROR_INTEGRAL:g}] s, got {error_integral!r}"
                )
            check_number(
                "error_integral", error_integral, 0.0, MAX_ERROR_INTEGRAL, "s (None or 0: off; else the time constant)"
            )
        radius = o.error_integral_radius
        if radius is not None:
            radius = check_number("error_integral_radius", radius, 0.0, MAX_ERROR_INTEGRAL_RADIUS, "m", low_open=True)
        weights = task_weights(task_class, reward_weights)

        wind_model = None if wind is None or (isinstance(wind, str) and wind == "none") else make_wind(wind)
        if wind_scale != 1.0:
            if wind_model is None:
                raise ValueError(f"wind_scale {o.wind_scale!r} needs a wind to scale (wind is None)")
            wind_model = WindScale(wind_model, *(wind_scale if isinstance(wind_scale, tuple) else (wind_scale,) * 2))
        ramp = task_class.wind_ramp_of(o)
        if wind_model is not None and ramp > 0.0:
            wind_model = WindRamp(wind_model, ramp)
        self.sim = BatchedSimulation(o.vehicle, num_envs, o.model, control_hz, physics_hz, wind_model, o.randomize)
        self.speed_loop = None
        if o.action == "rotor_speed":
            from multirotor_gym.control.allocation import ControlAllocator, RotorSpeedController

            self.speed_loop = RotorSpeedController(self.sim.spec, control_hz, model=self.sim.model)
            self.max_speed = ControlAllocator(self.sim.spec, model=self.sim.model).max_speed
        self.rotor_effectiveness = o.rotor_effectiveness
        if self.rotor_effectiveness is not None:  # checked now (set_parameter's one-line errors); applied per reset
            self.sim.set_parameter(np.arange(num_envs), "rotor_effectiveness", self.rotor_effectiveness)
        self.max_steps = max(1, int(round(seconds * control_hz)))
        self.task = task_class(self.sim, o, self.max_steps * self.sim.control_dt)
        self._noise_range = obs_noise if isinstance(obs_noise, tuple) else None
        self.error_integral = float(error_integral) if error_integral else None  # 0 is off: TOML has no null
        self.error_integral_radius = radius
        self.weights = weights

        spec = self.sim.spec
        n, B = spec.num_rotors, num_envs
        self.num_rotors = n
        self.prev_action = np.zeros((B, n))
        self.steps = np.zeros(B, dtype=np.int64)
        self._held = np.zeros(B, dtype=np.int64)  # consecutive steps the success flag has held
        self.integral = np.zeros((B, 3))  # leaky integral of the position error (world NED) [m s]
        self.window_steps = max(1, int(round(self.task.success_window / self.sim.control_dt)))
        self.hover_power = self._hover_power()
        self._weight_vector = np.array([weights[k] for k in STEP_TERMS])
        self._volt_mid = np.zeros((B, 1))
        self._volt_half = np.zeros((B, 1))
        self._nu0 = spec.nu0
        self._reason = np.zeros(B, dtype=np.int64)
        self._norms = np.zeros((B, 2))
        self._step_terms = np.zeros((B, len(STEP_TERMS)))
        self._task_components: dict[str, np.ndarray] = {}
        omega_max = spec.voltage_max / spec.k_v / self.sim.hover_speed  # no-load speed at V_max, normalised
        task_blocks = Layout(self.task.observation_blocks).sized(**self.task.block_sizes()).fields
        self.observation_layout = observation_layout(
            n, task_blocks, bool(self.error_integral), observation_frame == "heading"
        )
        b = 2 * self.task.bound
        bounds = {
            "position_error": (-b, b),
            "velocity": (-VELOCITY_BOUND, VELOCITY_BOUND),
            "attitude": (-1.0, 1.0),
            "body_rates": (-MAX_RATE, MAX_RATE),
            "rotor_speeds": (-1.0, max(4.0, omega_max)),
            "previous_action": (-1.0, 1.0),
            "error_integral": (-b * (self.error_integral or 0.0), b * (self.error_integral or 0.0)),
            "heading_error": (-1.0, 1.0),
            **self.task.observation_bounds(),
        }
        self.obs_low = self.observation_layout.fill({name: low for name, (low, _) in bounds.items()})
        self.obs_high = self.observation_layout.fill({name: high for name, (_, high) in bounds.items()})
        self.obs_dim = self.observation_layout.size
        first_task = task_blocks[0].name if task_blocks else "task"
        self._obs_offsets = self.observation_layout.offsets(
            [first_task if slot == "task" else slot for slot in _OBSERVATION_SLOTS]
        )
        self._no_noise = np.zeros((0, 0))
        # The std of the noise on each entry. In the heading frame R_h[1, 0] (the body x axis'
        # sideways component) is 0 by the frame's definition, as it is in an estimate expressed
        # in its own estimated heading frame: noise there would be a signal no sensor gives, and
        # one that observation normalisation (std 0 after noise-free training) blows up.
        self._noise_mask = np.ones(self.obs_dim)  # 0 on the entries noise spares
        zeros = list(self.task.structural_zeros)
        if self.task.observation_frame == "heading":
            zeros.append(("attitude", 3))
        for block, i in zeros:
            if block in self.observation_layout.names:
                self._noise_mask[self.observation_layout.start(block) + i] = 0.0
        high = self._noise_range[1] if self._noise_range else obs_noise
        self._noise_on = high > 0
        # The noise std of each env's episode on each entry (B, D), set at build and per reset.
        self._noise_std = np.outer(np.full(B, high), self._noise_mask)
        self._all_rows = np.arange(B, dtype=np.int64)

    def _hover_power(self) -> float:
        from multirotor_gym.physics.motor import electrical_power
        from multirotor_gym.physics.trim import trim

        t = trim(self.sim.spec, model=self.sim.model)
        return float(electrical_power(self.sim.spec, t.rotor_speed, t.voltage).sum())

    # -- episode control ---------------------------------------------------------
    def reset(self, index: np.ndarray) -> None:
        index = np.asarray(index, dtype=np.int64)
        states = self.task.sample_episode(index, self.sim.random.view(index))
        self.sim.reset_envs(index, states)
        if self._noise_range:  # drawn after the episode's start, from the same streams
            low, high = self._noise_range
            level = self.sim.random.view(index).uniform(low, high, index.size)
            self._noise_std[index] = level[:, None] * self._noise_mask
        if self.rotor_effectiveness is not None:
            self.sim.set_parameter(index, "rotor_effectiveness", self.rotor_effectiveness)
        self.prev_action[index] = 0.0
        self.steps[index] = 0
        self._held[index] = 0
        self.integral[index] = 0.0
        self._reason[index] = 0
        vmin, vmax = self.sim.voltage_limits()  # per env: battery randomization moves V_max
        self._volt_mid[index] = (0.5 * (vmin + vmax))[index, None]
        self._volt_half[index] = (0.5 * (vmax - vmin))[index, None]

    def voltage_to_action(self, voltage) -> np.ndarray:
        """The actions (B, N) that command ``voltage`` (B, N) [V]: the inverse of the
        action map, per env (so model-based controllers can drive the raw interface)."""
        if self.speed_loop is not None:
            raise ValueError(
                'voltage_to_action needs action="voltage": this env\'s actions command rotor speeds '
                "(controllers that output voltages drive an env made with the default action)"
            )
        return np.clip((np.asarray(voltage, dtype=np.float64) - self._volt_mid) / self._volt_half, -1.0, 1.0)

    def action_voltage(self, action: np.ndarray) -> np.ndarray:
        """The motor voltages (B, N) [V] that a checked action (B, N) commands (`EnvOptions.action`)."""
        if self.speed_loop is None:
            return self._volt_mid + action * self._volt_half
        sim = self.sim
        volts = self.speed_loop(0.5 * (action + 1.0) * self.max_speed, sim.rotor_speed, sim.air_velocity, sim.rates)
        # This env's own battery limit (randomization moves V_max).
        return np.clip(volts, self._volt_mid - self._volt_half, self._volt_mid + self._volt_half)

    def check_action(self, action, batch: bool) -> np.ndarray:
        """The action as a (B, N) float64 array clipped to [-1, 1]; ValueError (naming
        the action, before anything changes) for a wrong dtype, shape or NaN/inf."""
        shape = (self.sim.num_envs, self.num_rotors) if batch else (self.num_rotors,)
        arr = checked_action(action, shape, "one value per rotor in [-1, 1]")
        return arr.reshape(self.sim.num_envs, self.num_rotors)

    def step(self, action: np.ndarray):
        """Advance all envs one control step with a checked (B, N) action.
        Returns (reward, terminated, truncated, reason_codes)."""
        self.sim.step(self.action_voltage(action))
        self.task.advance()
        self.steps += 1
        sim, w, task = self.sim, self.weights, self.task
        error = task.position_error()
        terms, reward = np.empty((sim.num_envs, len(STEP_TERMS))), np.empty(sim.num_envs)  # fresh: info keeps views
        if self.error_integral:
            decay = math.exp(-sim.control_dt / self.error_integral)
            self.integral *= decay
            if self.error_integral_radius is None:
                self.integral += (1.0 - decay) * self.error_integral * error
            else:
                near = np.linalg.norm(error, axis=1, keepdims=True) < self.error_integral_radius
                self.integral += (1.0 - decay) * self.error_integral * error * near
        _common_terms(
            sim.state,
            sim.rotation,
            sim.velocity_world,
            sim.power,
            error,
            task.bonus_offset(),
            task.velocity_ref,
            task.yaw_ref,
            action,
            self.prev_action,
            self.hover_power,
            task.bound,
            task.ceiling,
            self._weight_vector,
            _KERNEL_COLUMNS,
            terms,
            self._norms,
            self._reason,
            reward,
        )
        reason = self._reason.copy()
        terminated = reason > 0
        self._step_terms = terms
        flag = task.success(self._norms[:, 0], self._norms[:, 1])
        self._held = np.where(flag & ~terminated, self._held + 1, 0)
        extra = {}
        task_terms = task.reward_terms()
        if task_terms or w["success"]:
            running = reason != 3  # a diverged env gets only the crash penalty
            for name, value in task_terms.items():
                extra[name] = -w[name] * running * np.nan_to_num(value)
            if w["success"]:
                # Ours: a bonus aligned with the evaluation criterion, so that the last
                # centimetres and the last 0.1 rad/s are worth something to the policy.
                extra["success"] = w["success"] * running * flag
            for value in extra.values():
                reward += value
        self._task_components = extra
        self.prev_action[:] = action
        truncated = (self.steps >= self.max_steps) & ~terminated
        return reward, terminated, truncated, reason

    # -- observation and info ------------------------------------------------------
    def observation(self, index: np.ndarray | None = None) -> np.ndarray:
        """Observations (B, D) of every env, or (len(index), D) of the envs ``index``.

        Observation noise is drawn from the stream of each env observed, and only
        from those: after an autoreset the vector env observes the reset envs alone,
        so that every env's stream sees the draws a single env with its seed sees."""
        sim, task = self.sim, self.task
        if index is None:
            rows, streams = self._all_rows, sim.random
        else:
            rows = np.asarray(index, dtype=np.int64)
            streams = sim.random.view(rows)
        noise = self._no_noise
        if self._noise_on:
            std = self._noise_std if index is None else self._noise_std[rows]
            noise = std * streams.standard_normal((rows.size, self.obs_dim))
        out = np.empty((rows.size, self.obs_dim), dtype=np.float32)
        extra = task.extra_obs()
        integral = task.to_observation_frame(self.integral) if self.error_integral else self.integral
        _observation(
            rows,
            task.position_error(),
            sim.velocity_world,
            sim.rotation,
            sim.state,
            sim.heading,
            task.yaw_ref,
            sim.hover_speed,
            self.prev_action,
            np.ascontiguousarray(extra, dtype=np.float64),
            np.ascontiguousarray(integral, dtype=np.float64),
            self._obs_offsets,
            task.observation_frame == "heading",
            noise,
            self.obs_low,
            self.obs_high,
            out,
        )
        return out

    def info(self, reason: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Per-env arrays: reward components, errors, airspeed, electrical quantities,
        validity flags of the model, the termination reason, ``success`` (the task's
        condition holds now) and ``is_success`` (it has held, without a crash, for the
        task's whole `Task.success_window`: at an episode's end, whether it succeeded)."""
        sim = self.sim
        out = np.empty((sim.num_envs, 6))  # fresh: the info's arrays are views of it
        _info_terms(sim.state, sim.air_velocity, self.task.position_error(), self._nu0, sim.spec.rotor_radius, out)
        info = {
            "position_error": out[:, 0],
            "airspeed": out[:, 1],
            "voltage": sim.voltage.copy(),
            "current": sim.current.copy(),
            "power": sim.power.copy(),
            "success": self.task.success(out[:, 0], out[:, 5]),
            "is_success": self._held >= self.window_steps,
            "vortex_ring_risk": out[:, 2] > 0,
            "advance_ratio_exceeded": out[:, 3] > 0,
            "rotor_stopped": out[:, 4] > 0,
        }
        terms = self._step_terms
        for k, key in enumerate(_STEP_KEYS):
            info[key] = terms[:, k]
        for key, value in self._task_components.items():
            info[f"reward_{key}"] = value
        info["termination"] = _REASON_NAMES[self._reason if reason is None else reason]
        return info


def initial_state_near_hover(
    sim: BatchedSimulation,
    rng,
    centre: np.ndarray,
    radius: float,
    tilt_max: float,
    rate_max: float,
    speed_max: float,
    rotor_spread: float,
) -> np.ndarray:
    """Random initial states around ``centre`` (k, 3): position in a ball of
    ``radius``, tilt up to ``tilt_max`` [rad] about a random horizontal axis,
    random yaw, rates up to ``rate_max`` per axis, velocity up to ``speed_max``
    per axis, rotor speeds hover * (1 +- rotor_spread)."""
    k = len(centre)
    n = sim.num_rotors
    direction = rng.standard_normal((k, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    position = centre + direction * radius * np.cbrt(rng.uniform(0, 1, (k, 1)))
    tilt = tilt_max * np.sqrt(rng.uniform(0, 1, (k,)))
    axis_angle = rng.uniform(0, 2 * np.pi, (k,))
    yaw = rng.uniform(-np.pi, np.pi, (k,))
    # quaternion = yaw about world z, then tilt about a horizontal body axis.
    qy = np.stack([np.cos(yaw / 2), 0 * yaw, 0 * yaw, np.sin(yaw / 2)], axis=1)
    s = np.sin(tilt / 2)
    qt = np.stack([np.cos(tilt / 2), s * np.cos(axis_angle), s * np.sin(axis_angle), 0 * tilt], axis=1)
    quat = quat_multiply(qy, qt)
    state = np.zeros((k, N_BODY + n))
    state[:, 0:3] = position
    state[:, 3:6] = rng.uniform(-speed_max, speed_max, (k, 3))
    state[:, 6:10] = quat
    state[:, 10:13] = rng.uniform(-rate_max, rate_max, (k, 3))
    state[:, N_BODY:] = sim.hover_speed * (1.0 + rng.uniform(-rotor_spread, rotor_spread, (k, n)))
    return state
