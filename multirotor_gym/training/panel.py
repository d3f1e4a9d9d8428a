"""Robustness panel: one policy over a fixed set of conditions, next to the cascaded baseline.

`run_panel` evaluates a policy (``act(obs, venv)``, as for
`multirotor_gym.training.evaluate`) and the cascaded baseline
(`multirotor_gym.agents.controllers.CascadedController` through `ControllerPolicy`) on the same
seeded episodes (episode i uses seed + i) of every condition of
`panel_conditions`, and returns one `PanelRow` per condition; `format_panel`
prints them as one table and `panel_json` as JSON. Success, crash and the error
columns are those of `evaluate_policy_fn` (the task's own success rule and
window, nothing here). From the command line::

    multirotor-gym evaluate RUN --panel [--episodes 100] [--seed 100000] [--panel-json rows.json]
                                [--panel-baseline flown|trained|none]

Seeds: ``--episodes`` episodes per row from ``--seed`` (default 100 from 100000,
as ``evaluate``); pick seeds nobody tuned on to check a released policy. One
progress line is printed as each condition finishes.

Conditions. Each is a set of env-keyword overrides applied on top of the
*nominal* keyword arguments: the run's ``env_kwargs`` with ``randomize``,
``obs_noise``, ``wind`` and ``wind_scale`` removed (everything else, vehicle, model, episode
length, observation frame, task options, stays as trained; a task that sets its
own wind, WindHover's ``severity``, keeps it). In order:

* ``nominal``: no overrides;
* ``randomize=F`` for F in 0.1, 0.2: every group of
  `multirotor_gym.envs.randomization.Randomization` at fraction F, then each
  group alone (``randomize=F mass``, ``inertia``, ``coefficients``, ``motor``,
  ``battery``);
* ``obs_noise=S`` for S in 0.01, 0.05 (std per observation entry);
* ``wind=light``, ``wind=moderate`` (the composite wind of `multirotor_gym.wind.make_wind`);
* ``model=model1``, ``model2``, ``model3``;
* ``vehicle=P`` for every preset P of `multirotor_gym.list_vehicles` other than
  the run's vehicle. It runs only when P has the run's rotor count and spin
  pattern (the spin direction of every rotor, in order: the policy's action i
  drives rotor i); otherwise the row is skipped and says why;
* ``episodes 3x``: ``episode_seconds`` three times the trained length.

A condition whose resolved keyword arguments equal the nominal row's (e.g.
``model=model1`` for a model1 run, ``wind=moderate`` on WindHover) is skipped
as "same as nominal" (same seeds, same numbers); one equal to the run's
training condition but not to the nominal row (a run trained with
``randomize=0.1`` meets it again in the ``randomize=0.1`` row) runs and is noted
"training condition".

The baseline. By default (``baseline="flown"``) the controller is built for each
row's nominal vehicle and physics model, as `scripts/benchmark.py` runs it: it
knows the airframe it flies but neither the randomized parameters nor the wind.
``baseline="trained"`` builds it for the run's vehicle and model on every row
instead (the same knowledge as the policy's training); ``baseline=None`` skips
it. Under ``obs_noise=S`` the baseline, which reads the state rather than the
observation, reads a state estimate with errors of the same std per entry in
the corresponding physical quantities (`ControllerPolicy` ``state_noise``,
mapping in `multirotor_gym.agents.controllers.env_policy`), drawn from a generator seeded with
the panel's first seed. Its attitude error is a random rotation with std
`BASELINE_ATTITUDE_FACTOR` x S = S / sqrt(2) per axis: the observation's noise,
S on each of the 9 rotation-matrix entries, holds that much attitude error per
axis, so both see the same information (white attitude errors go straight into
the baseline's attitude loop and show up as body-rate jitter).
"""

from __future__ import annotations

import json
import math
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, fields
from typing import Any

from multirotor_gym.training.evaluate import evaluate_policy_fn, task_class

#: Keys of the run's env_kwargs that the nominal row drops.
NOMINAL_REMOVES = ("randomize", "obs_noise", "wind", "wind_scale")
RANDOMIZE_LEVELS = (0.1, 0.2)
OBS_NOISE_LEVELS = (0.01, 0.05)
WIND_LEVELS = ("light", "moderate")
MODEL_NAMES = ("model1", "model2", "model3")
EPISODE_FACTOR = 3
BASELINES = ("flown", "trained")
#: The baseline's attitude error std [rad per axis] per unit of obs_noise. The
#: observation's noise (S on each of the 9 rotation-matrix entries) leaves S / sqrt(2)
#: per axis of attitude error once projected back onto a rotation, so 1 / sqrt(2)
#: gives the baseline the same attitude information as the policy (a factor 1, S per
#: axis, took the baseline from 95 % to 5 % on Hover quad_x at S = 0.01, 20 episodes).
BASELINE_ATTITUDE_FACTOR = 1.0 / math.sqrt(2.0)


@dataclass(frozen=True)
class Condition:
    """A named set of env-keyword overrides (on top of the nominal kwargs)."""

    name: str
    overrides: dict[str, Any]
    group: str


@dataclass
class PanelRow:
    """One condition's outcome. ``status``: "ran", "skipped" (``reason`` says why)
    or "failed" (``reason`` holds the error); ``policy`` and ``baseline`` are
    `evaluate_policy_fn` summaries (None when not run)."""

    name: str
    group: str
    overrides: dict[str, Any]
    status: str
    reason: str = ""
    note: str = ""
    policy: dict[str, float] | None = None
    baseline: dict[str, float] | None = None
    seconds: float = 0.0
    env_kwargs: dict[str, Any] = field(default_factory=dict)


def _randomize_groups() -> tuple[str, ...]:
    from multirotor_gym.envs.randomization import Randomization

    return tuple(f.name for f in fields(Randomization))


def fixed_conditions() -> list[Condition]:
    """The conditions that do not depend on the run (all but the vehicle and length rows)."""
    out = [Condition("nominal", {}, "nominal")]
    for level in RANDOMIZE_LEVELS:
        out.append(Condition(f"randomize={level:g}", {"randomize": level}, "randomize"))
        for group in _randomize_groups():
            out.append(Condition(f"randomize={level:g} {group}", {"randomize": {group: level}}, "randomize"))
    out += [Condition(f"obs_noise={s:g}", {"obs_noise": s}, "obs_noise") for s in OBS_NOISE_LEVELS]
    out += [Condition(f"wind={w}", {"wind": w}, "wind") for w in WIND_LEVELS]
    out += [Condition(f"model={m}", {"model": m}, "model") for m in MODEL_NAMES]
    return out


def nominal_kwargs(env_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    """The run's env kwargs without `NOMINAL_REMOVES`."""
    return {k: v for k, v in (env_kwargs or {}).items() if k not in NOMINAL_REMOVES}


def panel_conditions(env_id: str, env_kwargs: dict[str, Any] | None = None) -> list[Condition]:
    """Every condition of the panel for a run on ``env_id`` trained with ``env_kwargs``."""
    from multirotor_gym import get_vehicle, list_vehicles

    nominal = nominal_kwargs(env_kwargs)
    own = get_vehicle(nominal.get("vehicle", _defaults()["vehicle"]))
    out = fixed_conditions()
    for name in list_vehicles():
        if get_vehicle(name) != own:
            out.append(Condition(f"vehicle={name}", {"vehicle": name}, "vehicle"))
    seconds = nominal.get("episode_seconds")
    if seconds is None:
        seconds = task_class(env_id).default_episode_seconds
    longer = EPISODE_FACTOR * float(seconds)
    out.append(Condition(f"episodes {EPISODE_FACTOR}x ({longer:g} s)", {"episode_seconds": longer}, "episode"))
    return out


def _defaults() -> dict[str, Any]:
    """The common env options' defaults (`multirotor_gym.envs.options.EnvOptions`)."""
    from multirotor_gym.envs.options import EnvOptions

    return EnvOptions.defaults()


def resolved_kwargs(env_id: str, env_kwargs: dict[str, Any]) -> dict[str, Any]:
    """``env_kwargs`` as the env will use them, for comparing conditions: the task's
    default wind applied, defaults filled in, the vehicle as a `VehicleSpec`,
    randomize as a `Randomization`, the episode length in control steps."""
    from multirotor_gym import get_vehicle
    from multirotor_gym.envs.core import check_obs_noise, check_wind_scale
    from multirotor_gym.envs.randomization import Randomization

    task = task_class(env_id)
    out = {**task.options_class.defaults(), **env_kwargs}
    out["wind"] = task.wind_of(task.options_class.from_kwargs(out))
    out["vehicle"] = get_vehicle(out["vehicle"])
    out["randomize"] = Randomization.from_arg(out["randomize"])
    if isinstance(out["wind"], str) and out["wind"] == "none":
        out["wind"] = None
    seconds = task.default_episode_seconds if out["episode_seconds"] is None else out["episode_seconds"]
    out["episode_seconds"] = int(round(float(seconds) * float(out["control_hz"])))
    out["obs_noise"] = check_obs_noise(out["obs_noise"])
    out["wind_scale"] = check_wind_scale(out["wind_scale"])
    if "error_integral" in out:
        out["error_integral"] = float(out["error_integral"]) if out["error_integral"] else None
    if "reward_weights" in out:
        out["reward_weights"] = dict(out["reward_weights"] or {})
    return out


def incompatibility(trained_vehicle, vehicle) -> str:
    """Why a policy trained on ``trained_vehicle`` cannot fly ``vehicle`` ("" if it can):
    rotor count or spin pattern differ."""
    from multirotor_gym import get_vehicle

    a, b = get_vehicle(trained_vehicle), get_vehicle(vehicle)
    if a.num_rotors != b.num_rotors:
        return f"{b.num_rotors} rotors, the run's vehicle has {a.num_rotors}"
    spins_a, spins_b = [int(s) for s in a.spin_directions], [int(s) for s in b.spin_directions]
    if spins_a != spins_b:
        return f"spin pattern {spins_b} differs from the run's {spins_a}"
    return ""


def baseline_policy(kwargs: dict[str, Any], design_kwargs: dict[str, Any], noise_seed: int):
    """The cascaded baseline for a row run with resolved ``kwargs``, built for the
    vehicle and model of resolved ``design_kwargs``, reading a state estimate with
    the row's ``obs_noise`` as its std."""
    from multirotor_gym.agents.controllers import ControllerPolicy

    return ControllerPolicy(
        design_kwargs["vehicle"],
        control_hz=float(kwargs["control_hz"]),
        state_noise=kwargs["obs_noise"],
        noise_seed=noise_seed,
        model=design_kwargs["model"],
        attitude_noise=BASELINE_ATTITUDE_FACTOR * kwargs["obs_noise"],
    )


def run_panel(
    env_id: str,
    act: Callable,
    env_kwargs: dict[str, Any] | None = None,
    episodes: int = 100,
    seed: int = 100_000,
    baseline: str | None = "flown",
    conditions: list[Condition] | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[PanelRow]:
    """Evaluate ``act`` (and the baseline, see the module doc) over ``conditions``
    (default `panel_conditions(env_id, env_kwargs)`), ``episodes`` seeded episodes
    each from ``seed``. ``progress(line)`` is called as each condition finishes.
    Rows that cannot apply are returned as skipped; a row whose evaluation raises
    is returned as failed with the error (the other rows still run)."""
    if baseline is not None and baseline not in BASELINES:
        raise ValueError(f"baseline must be one of {list(BASELINES)} or None, got {baseline!r}")
    if not (isinstance(episodes, int) and episodes > 0):
        raise ValueError(f"episodes must be a positive integer, got {episodes!r}")
    trained = dict(env_kwargs or {})
    nominal = nominal_kwargs(trained)
    conditions = panel_conditions(env_id, trained) if conditions is None else list(conditions)
    nominal_resolved = resolved_kwargs(env_id, nominal)
    trained_resolved = resolved_kwargs(env_id, trained)
    rows: list[PanelRow] = []
    for k, cond in enumerate(conditions):
        kwargs = {**nominal, **cond.overrides}
        row = PanelRow(cond.name, cond.group, dict(cond.overrides), "ran", env_kwargs=kwargs)
        start = time.perf_counter()
        try:
            resolved = resolved_kwargs(env_id, kwargs)
            reason = incompatibility(nominal_resolved["vehicle"], resolved["vehicle"])
            if not reason and cond.overrides and resolved == nominal_resolved:
                reason = "same as nominal" + (" (the training condition)" if resolved == trained_resolved else "")
            if reason:
                row.status, row.reason = "skipped", reason
            else:
                if resolved == trained_resolved and resolved != nominal_resolved:
                    row.note = "training condition"
                row.policy = evaluate_policy_fn(env_id, act, episodes, seed, **kwargs)
                if baseline is not None:
                    design = resolved if baseline == "flown" else trained_resolved
                    # The baseline outputs voltages, whatever the policy's action commands.
                    row.baseline = evaluate_policy_fn(
                        env_id,
                        baseline_policy(resolved, design, seed),
                        episodes,
                        seed,
                        **{**kwargs, "action": "voltage"},
                    )
        except Exception as exc:  # reported in the table, the other rows still run
            row.status, row.reason = "failed", f"{type(exc).__name__}: {exc}"
            row.note = traceback.format_exc(limit=3)
        row.seconds = time.perf_counter() - start
        rows.append(row)
        if progress is not None:
            progress(f"[{k + 1:>2}/{len(conditions)}] {_progress_text(row)}")
    return rows


def _rate(summary: dict[str, float] | None) -> str:
    return "-" if summary is None else f"{100 * summary['success_rate']:.1f} %"


def _progress_text(row: PanelRow) -> str:
    if row.status != "ran":
        return f"{row.name}: {row.status}: {row.reason.splitlines()[0] if row.reason else ''}"
    return f"{row.name}: policy {_rate(row.policy)}, cascaded {_rate(row.baseline)} ({row.seconds:.0f} s)"


def _cells(summary: dict[str, float] | None) -> str:
    if summary is None:
        return f"{'-':>8} {'-':>7} {'-':>9} {'-':>9}"
    return (
        f"{100 * summary['success_rate']:>7.1f}% {100 * summary['crash_rate']:>6.1f}% "
        f"{summary['mean_error']:>9.3f} {summary['worst_error']:>9.3f}"
    )


def format_panel(rows: list[PanelRow]) -> str:
    """The panel as a plain-text table: per row the policy's and the baseline's success
    and crash rates and mean / worst tracking error [m] (`summarise`), then notes;
    skipped and failed rows give their reason instead."""
    width = max([30] + [len(r.name) for r in rows])
    block = f"{'success':>8} {'crash':>7} {'mean err':>9} {'worst err':>9}"
    head1 = f"{'':<{width}}  {'policy':^{len(block)}} | {'cascaded baseline':^{len(block)}}"
    head2 = f"{'condition':<{width}}  {block} | {block}  note"
    lines = [head1, head2, "-" * len(head2)]
    group = None
    for r in rows:
        if group is not None and r.group != group:
            lines.append("")
        group = r.group
        if r.status == "ran":
            lines.append(f"{r.name:<{width}}  {_cells(r.policy)} | {_cells(r.baseline)}  {r.note}".rstrip())
        else:
            lines.append(f"{r.name:<{width}}  {r.status}: {r.reason.splitlines()[0] if r.reason else ''}")
    return "\n".join(lines)


def panel_json(rows: list[PanelRow], **meta: Any) -> str:
    """The rows (and ``meta``, e.g. env id, seeds) as JSON text (non-finite numbers as null)."""
    return json.dumps(_plain({**meta, "rows": [asdict(r) for r in rows]}), indent=1, default=str)


def _plain(data):
    if isinstance(data, dict):
        return {str(k): _plain(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [_plain(v) for v in data]
    if isinstance(data, float) and not math.isfinite(data):
        return None
    return data


def evaluate_run_panel(run, which: str | int = "best", **kwargs: Any):
    """`run_panel` for a saved run (`load_policy` / `policy_fn`); returns (config, rows)."""
    from multirotor_gym.training.train import load_policy, policy_fn

    model, normalize_obs, config = load_policy(run, which)
    rows = run_panel(config.env_id, policy_fn(model, normalize_obs), config.env_kwargs, **kwargs)
    return config, rows
