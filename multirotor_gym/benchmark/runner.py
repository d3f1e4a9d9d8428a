"""Run a benchmark suite: every scenario for one controller and one vehicle over
seeded repeats, all repeats of a scenario in one native vector env.

`run_scenario` flies one scenario and returns its per-episode metrics, their
aggregate, the controller's compute time and a trace of the first repeat (for
the report's plots); `run_suite` does that for each scenario of a suite and
returns the JSON-ready results (`save_results` / `load_results`). Everything
but the timings is a function of (suite, scenario selection, controller,
vehicle, repeats, seed): the envs are seeded (repeat i with seed + i) and the
built-in controllers draw only from generators seeded by ``seed``.
"""

from __future__ import annotations

import json
import math
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from multirotor_gym.benchmark.metrics import METRICS, EpisodeArrays, aggregate, episode_metrics, wrap_angle
from multirotor_gym.benchmark.protocol import ControlContext, Controller, check_actions
from multirotor_gym.benchmark.scenario_env import make_scenario_env
from multirotor_gym.benchmark.suite import Scenario, select

FORMAT = "multirotor_gym.benchmark/1"
#: The trace of repeat 0 that the results keep, every this many control steps.
TRACE_EVERY = 5


def _yaw(rot: np.ndarray) -> np.ndarray:
    return np.arctan2(rot[..., 1, 0], rot[..., 0, 0])


def _held(flags: np.ndarray, dt: float, window: float) -> bool:
    steps = max(1, int(round(window / dt)))
    return len(flags) >= steps and bool(np.all(flags[-steps:]))


def _success_flags(scenario: Scenario, err, air_err, yaw_err) -> np.ndarray:
    heading = np.abs(wrap_angle(yaw_err)) < math.radians(scenario.heading_tolerance_deg)
    if scenario.kind == "forward":
        return (np.linalg.norm(air_err, axis=-1) < 1.0) & (err < scenario.tolerance) & heading
    return (err < scenario.tolerance) & heading


def run_scenario(
    scenario: Scenario, controller: Controller, vehicle: str = "quad_x", repeats: int = 8, seed: int = 0
) -> dict[str, Any]:
    """Fly ``scenario`` ``repeats`` times at once; the scenario's result dict (see `run_suite`).

    Raises NotImplementedError for a scenario that cannot run in this version, and
    ValueError when the controller returns actions of the wrong shape."""
    env = make_scenario_env(scenario, vehicle, repeats, **controller.env_kwargs())
    try:
        return _fly(scenario, controller, env, repeats, seed)
    finally:
        env.close()


def _fly(scenario, controller, env, repeats, seed):
    batch, sim = env.batch, env.batch.sim
    obs, _ = env.reset(seed=seed)
    B, n, dt = repeats, sim.num_rotors, sim.control_dt
    T = batch.max_steps - 1  # the env runs one step longer (no autoreset inside the record)
    context = ControlContext(
        spec=sim.spec,
        model=scenario.design_model,
        control_hz=1.0 / dt,
        num_envs=B,
        env_id=scenario.env_id,
        voltage_to_action=env.voltage_to_action,
        seed=seed,
    )
    setup = time.perf_counter()
    controller.reset(context)
    setup = time.perf_counter() - setup
    rec = {
        "position": np.zeros((T, B, 3)),
        "reference": np.zeros((T, B, 3)),
        "velocity_error": np.zeros((T, B, 3)),
        "air_error": np.zeros((T, B, 3)),
        "rotation": np.zeros((T, B, 3, 3)),
        "rates": np.zeros((T, B, 3)),
        "yaw": np.zeros((T, B)),
        "yaw_ref": np.zeros((T, B)),
        "airspeed": np.zeros((T, B)),
        "actions": np.zeros((T, B, n)),
        "saturated": np.zeros((T, B, n), dtype=bool),
        "current": np.zeros((T, B, n)),
        "power": np.zeros((T, B)),
    }
    length = np.full(B, T)
    crashed = np.zeros(B, dtype=bool)
    compute = 0.0
    for k in range(T):
        state = sim.state.copy()
        reference = env.reference()
        t0 = time.perf_counter()
        raw = controller.act(obs, state, reference)
        compute += time.perf_counter() - t0
        actions = check_actions(raw, controller.name, B, n)
        obs, _, terminated, _, _ = env.step(actions.astype(np.float32))
        new = terminated & ~crashed
        if new.any():  # the crash step is not recorded (the env has already restarted those envs)
            length[new] = k
            crashed |= new
        ref = env.reference()
        rec["position"][k] = sim.position
        rec["reference"][k] = ref["position"]
        rec["velocity_error"][k] = sim.velocity_world - ref["velocity"]
        rec["air_error"][k] = sim.velocity_world - sim.wind_world - ref["velocity"]
        rec["rotation"][k] = sim.rotation
        rec["rates"][k] = sim.rates
        rec["yaw"][k] = _yaw(sim.rotation)
        rec["yaw_ref"][k] = ref["yaw"]
        rec["airspeed"][k] = np.linalg.norm(sim.air_velocity, axis=1)
        rec["actions"][k] = np.clip(actions, -1.0, 1.0)
        vmin, vmax = sim.voltage_limits()  # in force now (a sagging battery lowers V_max)
        rec["saturated"][k] = (sim.voltage >= vmax[:, None] - 1e-3) | (sim.voltage <= vmin[:, None] + 1e-3)
        rec["current"][k] = sim.current
        rec["power"][k] = sim.power
    t = dt * np.arange(1, T + 1)
    episodes = []
    for i in range(B):
        L = int(length[i])
        sl = (slice(0, L), i)
        pos, ref = rec["position"][sl], rec["reference"][sl]
        err = np.sqrt(np.nansum((ref - pos) ** 2, axis=-1))
        yaw_err = rec["yaw"][sl] - rec["yaw_ref"][sl]
        vel_err = rec["air_error"][sl] if scenario.kind == "forward" else rec["velocity_error"][sl]
        flags = _success_flags(scenario, err, rec["air_error"][sl], yaw_err)
        signal = None
        step = None
        if scenario.step is not None:
            name, t_step, y0, yf = scenario.step
            signal = {
                "east": pos[:, 1],
                "altitude": -pos[:, 2],
                "yaw": np.unwrap(rec["yaw"][sl]),
                "airspeed": rec["airspeed"][sl],
            }[name]
            step = (t_step, y0, yf)
        ep = EpisodeArrays(
            t=t[:L],
            position=pos,
            reference_position=ref,
            velocity_error=vel_err,
            rotation=rec["rotation"][sl],
            rates=rec["rates"][sl],
            yaw_error=yaw_err,
            actions=rec["actions"][sl],
            current=rec["current"][sl],
            power=rec["power"][sl],
            dt=dt,
            crashed=bool(crashed[i]),
            success=_held(flags, dt, scenario.window),
            step_signal=signal,
            step=step,
            saturated=rec["saturated"][sl],
        )
        episodes.append(episode_metrics(ep, scenario.window))
    L0 = int(length[0])
    every = slice(0, L0, TRACE_EVERY)
    trace = {
        "t": t[every].tolist(),
        "position": rec["position"][every, 0].tolist(),
        "reference": np.where(np.isfinite(rec["reference"][every, 0]), rec["reference"][every, 0], None).tolist(),
        "yaw": rec["yaw"][every, 0].tolist(),
        "yaw_ref": rec["yaw_ref"][every, 0].tolist(),
        "airspeed": rec["airspeed"][every, 0].tolist(),
    }
    return {
        "description": scenario.description,
        "episodes": episodes,
        "metrics": aggregate(episodes),
        "trace": trace,
        "timing": {
            "setup_s": setup,
            "compute_ms_per_step": 1e3 * compute / max(T, 1),
            "compute_us_per_env_step": 1e6 * compute / max(T * B, 1),
        },
    }


def _progress(total: int, label: str):
    """A tqdm bar if tqdm is installed (the train extra) and stderr is a terminal; else None."""
    if not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, desc=label, unit="scenario", leave=True)


def run_suite(
    controller: Controller,
    vehicle: str = "quad_x",
    suite: str = "standard-v0",
    scenarios: list[str] | None = None,
    repeats: int = 8,
    seed: int = 0,
    progress: bool | Callable[[str], None] = True,
    durations: dict[str, float] | None = None,
) -> dict[str, Any]:
    """Every (or each named) scenario of ``suite`` for ``controller`` on ``vehicle``.

    Returns a JSON-ready dict: ``format``, ``suite``, ``controller``, ``vehicle``,
    ``repeats``, ``seed``, ``scenarios`` {name: {description, episodes (one metrics
    dict per repeat), metrics (aggregate: mean, std, min, max, n per metric), trace
    (repeat 0 every `TRACE_EVERY` steps), timing}}, ``skipped`` {name: why}
    (scenarios this version cannot run, and those the controller cannot fly),
    ``metrics`` (the units and meanings), ``timing`` and ``machine``.
    ``durations`` overrides scenario durations [s] by name (tests use short ones).
    ValueError for an unknown suite or scenario, or repeats < 1."""
    from dataclasses import replace

    if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1, got {repeats!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    chosen = select(suite, scenarios)
    results: dict[str, Any] = {}
    skipped: dict[str, str] = {}
    bar = _progress(len(chosen), f"{controller.name} {vehicle}") if progress is True else None
    say = progress if callable(progress) else (print if progress is True and bar is None else None)
    start = time.perf_counter()
    for scenario in chosen:
        if durations and scenario.name in durations:
            scenario = replace(scenario, duration=float(durations[scenario.name]))
        why = controller.unsupported(scenario.env_id)
        t0 = time.perf_counter()
        if why is None:
            try:
                result = run_scenario(scenario, controller, vehicle, repeats, seed)
            except NotImplementedError as exc:
                why = str(exc)
        if why is not None:
            skipped[scenario.name] = why
            line = f"{scenario.name}: skipped ({why})"
        else:
            result["timing"]["wall_s"] = time.perf_counter() - t0
            results[scenario.name] = result
            m = result["metrics"]
            line = (
                f"{scenario.name}: success {100 * m['success']['mean']:.0f} %, crash {100 * m['crash']['mean']:.0f} %,"
                f" position RMSE {m['position_rmse']['mean']:.3f} m ({result['timing']['wall_s']:.1f} s)"
            )
        if bar is not None:
            bar.set_postfix_str(line[:60])
            bar.update(1)
        elif say is not None:
            say(line)
    if bar is not None:
        bar.close()
    import multirotor_gym

    return {
        "format": FORMAT,
        "suite": suite,
        "controller": controller.name,
        "vehicle": vehicle,
        "repeats": repeats,
        "seed": seed,
        "scenarios": results,
        "skipped": skipped,
        "metrics": {name: {"unit": unit, "meaning": meaning} for name, (unit, meaning) in METRICS.items()},
        "timing": {"wall_s": time.perf_counter() - start},
        "machine": {
            "platform": platform.platform(),
            "processor": _cpu_name(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "multirotor_gym": multirotor_gym.__version__,
        },
    }


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _json_safe(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    if isinstance(x, np.generic):
        return _json_safe(x.item())
    return x


def save_results(results: dict[str, Any], path: str | Path) -> None:
    """Write ``results`` as JSON (NaN as null)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_json_safe(results), indent=1) + "\n")


def load_results(path: str | Path) -> dict[str, Any]:
    """Results written by `save_results`; ValueError (one line) for a missing or foreign file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such results file")
    try:
        data = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: not JSON ({exc.msg}, line {exc.lineno})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path}: not a benchmark results file (format {FORMAT!r})")
    return data
