"""The envs' declared layouts: observation blocks, reward terms and info keys.

Each is described once here; the observation kernel's offsets, the observation
bounds, the reward columns and info keys of `multirotor_gym.envs.core`, and the
documentation tables (`markdown`) are derived from these declarations. A task
declares its own observation blocks (`Task.observation_blocks`) and reward terms
(`Task.task_reward_terms`). Symbols in sizes: ``N`` rotors.
"""

from __future__ import annotations

from multirotor_gym.layout import Field, Layout

#: Observation blocks before the task's own, in order.
OBSERVATION_HEAD = (
    Field(
        "position_error", 3, "m", "target - position, world NED (heading frame: turned by -yaw); clipped to +-2 bound"
    ),
    Field("velocity", 3, "m/s", "CG velocity, world NED (heading frame: turned by -yaw); clipped to +-40"),
    Field(
        "attitude", 9, "-", "rotation matrix body -> world, rows r1, r2, r3 (heading frame: body -> heading, the tilt)"
    ),
    Field("body_rates", 3, "rad/s", "p, q, r (body FRD); clipped to +-50"),
    Field("rotor_speeds", "N", "-", "Omega_i / Omega_hover - 1 (0 at hover)"),
    Field("previous_action", "N", "-", "last action, in [-1, 1]"),
)
#: Observation blocks after the task's own; each present only with its option.
ERROR_INTEGRAL = Field(
    "error_integral", 3, "m s", "leaky integral of the position error (``error_integral`` = its time constant)"
)
HEADING_ERROR = Field("heading_error", 2, "-", 'sin, cos of (yaw - yaw_ref) (``observation_frame="heading"``)')


def observation_layout(num_rotors: int, task_blocks=(), error_integral: bool = False, heading: bool = False) -> Layout:
    """The observation layout of an env with ``num_rotors`` rotors, its task's blocks and options."""
    tail = ([ERROR_INTEGRAL] if error_integral else []) + ([HEADING_ERROR] if heading else [])
    return Layout([*OBSERVATION_HEAD, *task_blocks, *tail]).sized(N=num_rotors)


#: Reward terms every task has (per control step), with their default weights. Bonuses
#: are bounded in [0, 1] and penalties capped, so that a step survived is always worth
#: more than nothing: a policy must never prefer to crash.
REWARD_TERMS = Layout(
    [
        Field("position", 1, "bonus", "weight * exp(-|e| / 1 m), e the position error (+ the task's offset)"),
        Field("precision", 1, "bonus", "weight * exp(-|e| / 0.1 m)"),
        Field("velocity", 1, "penalty", "weight * min(|v - v_ref|, 5 m/s)"),
        Field("attitude", 1, "penalty", "weight * (1 - cos tilt)"),
        Field("heading", 1, "penalty", "weight * (1 - cos(yaw - yaw_ref))"),
        Field("rate", 1, "penalty", "weight * min(|omega|, 5 rad/s)"),
        Field("yaw_rate", 1, "penalty", "weight * min(|r|, 5 rad/s), r the body yaw rate (off by default)"),
        Field("smoothness", 1, "penalty", "weight * mean (a - a_prev)^2"),
        Field("energy", 1, "penalty", "weight * min(P / P_hover, 5), P the electrical power of the motor model"),
        Field("rate_precision", 1, "bonus", "weight * exp(-|omega| / 0.1 rad/s)"),
        Field("heading_precision", 1, "bonus", "weight * exp(-|yaw - yaw_ref| / 0.1 rad) (wrapped angle)"),
        Field("alive", 1, "bonus", "weight per step survived"),
        Field("crash", 1, "penalty", "weight once, on termination"),
        Field("success", 1, "bonus", "weight per step while the task's success condition holds (Task.success)"),
    ]
)
DEFAULT_REWARD_WEIGHTS = {
    "position": 1.0,
    "precision": 1.0,
    "velocity": 0.05,
    "attitude": 0.1,
    "heading": 0.1,
    "rate": 0.1,
    "yaw_rate": 0.0,
    "smoothness": 0.1,
    "energy": 0.01,
    "rate_precision": 0.0,
    "heading_precision": 0.0,
    "alive": 1.0,
    "crash": 10.0,
    "success": 1.0,
}
#: The terms the step kernel computes (all but "success", which needs the task's rule).
KERNEL_TERMS = tuple(name for name in REWARD_TERMS.names if name != "success")

#: Info keys of every env (arrays per env in the vector env); the reward components
#: follow as ``reward_<term>`` for each reward term, and the single env adds ``time``.
INFO = Layout(
    [
        Field("position_error", 1, "m", "|target - position|"),
        Field("airspeed", 1, "m/s", "|air-relative velocity|"),
        Field("voltage", "N", "V", "motor voltages applied (after the limits)"),
        Field("current", "N", "A", "motor currents (Eq. 16a at steady state)"),
        Field("power", 1, "W", "electrical power of all motors"),
        Field("success", 1, "bool", "the task's success condition holds now"),
        Field("is_success", 1, "bool", "it has held, without a crash, for the task's whole success window"),
        Field("vortex_ring_risk", 1, "bool", "descent faster than nu0 / 2 (model validity, errata note)"),
        Field("advance_ratio_exceeded", 1, "bool", "advance ratio above 0.5 (model validity)"),
        Field("rotor_stopped", 1, "bool", "a rotor held at zero speed"),
        Field("termination", 1, "str", "'' running, 'ground_contact', 'out_of_bounds' or 'diverged'"),
    ]
)


def markdown(kind: str, env_id: str | None = None) -> str:
    """A Markdown table of a declared layout, for the documentation.

    ``kind``: "observation" (with ``env_id``: that id's task blocks, else a ``task``
    placeholder), "reward" (terms, default weights; with ``env_id``: the task's own
    terms and weights too), "info" or "parameters" (the packed parameter row)."""
    if kind == "parameters":
        from multirotor_gym.physics.params import PARAMETERS

        return PARAMETERS.markdown()
    if kind == "info":
        return INFO.markdown(offsets=False)  # dict keys: offsets would mean nothing
    task = _task_class(env_id) if env_id is not None else None
    if kind == "observation":
        if task is not None:
            blocks = task.observation_blocks
        else:
            blocks = (Field("task", "k", "", "the task's own blocks (see each environment)"),)
        rows = Layout([*OBSERVATION_HEAD, *blocks, ERROR_INTEGRAL, HEADING_ERROR])
        return rows.markdown(("field", "size", "unit", "meaning"))
    if kind == "reward":
        from multirotor_gym.envs.core import task_weights  # core imports this module

        weights = task_weights(task) if task is not None else DEFAULT_REWARD_WEIGHTS
        terms = list(REWARD_TERMS) + (list(task.task_reward_terms) if task is not None else [])
        lines = ["| term | kind | weight | meaning |", "|---|---|---|---|"]
        lines += [
            f"| `{f.name}` | {f.unit} | {weights.get(f.name, 0.0):g} | {f.meaning.replace('|', chr(92) + '|')} |"
            for f in terms
        ]
        return "\n".join(lines)
    raise ValueError(f"kind must be one of ['observation', 'reward', 'info', 'parameters'], got {kind!r}")


def _task_class(env_id: str):
    from multirotor_gym.training.evaluate import task_class

    return task_class(env_id)
