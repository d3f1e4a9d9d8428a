"""The native vector env a `Scenario` runs on.

Each scenario kind subclasses the task of its registered env (`HoverTask`,
`TrajectoryTask`, `ForwardFlightTask`), so the observation layout, the reward
and the reference interface (`MultirotorVectorEnv.reference`) are that env's,
and a policy trained on the env sees what it was trained on; only how episodes
start and how the reference moves are the scenario's. The env is a
`MultirotorVectorEnv` over that task (Gymnasium's native vector env, same-step
autoreset), built by `make_scenario_env`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from multirotor_gym.benchmark.suite import TARGET, Scenario
from multirotor_gym.envs.forward_flight import ALTITUDE, ForwardFlightTask
from multirotor_gym.envs.hover import HoverTask
from multirotor_gym.envs.trajectory import TrajectoryTask
from multirotor_gym.envs.vector import MultirotorVectorEnv
from multirotor_gym.physics.state import N_BODY, euler_to_quat, quat_multiply

_BASE = {"hover": HoverTask, "trajectory": TrajectoryTask, "forward": ForwardFlightTask}


def _perturbed(scenario: Scenario, states: np.ndarray, rng) -> np.ndarray:
    """``states`` (k, 13+N) with the scenario's seeded perturbation (position,
    attitude as a small body rotation, body rates)."""
    p = scenario.perturbation
    k = len(states)
    noise = rng.standard_normal((k, 9))
    out = states.copy()
    out[:, 0:3] += p.position * noise[:, 0:3]
    half = 0.5 * math.radians(p.attitude_deg) * noise[:, 3:6]
    dq = np.concatenate([np.ones((k, 1)), half], axis=1)
    dq /= np.linalg.norm(dq, axis=1, keepdims=True)
    q = quat_multiply(out[:, 6:10], dq)
    out[:, 6:10] = q / np.linalg.norm(q, axis=1, keepdims=True)
    out[:, 10:13] += p.rates * noise[:, 6:9]
    return out


class _ScenarioMixin:
    scenario: Scenario

    def advance(self):
        super().advance()
        self._apply_changes()

    def _apply_changes(self):
        """The scenario's parameter changes at the time just reached (`BatchedSimulation.set_parameter`)."""
        if not self.scenario.changes:
            return
        from multirotor_gym.physics.params import PARAMETERS

        sim = self.sim
        layout = PARAMETERS.sized(N=sim.num_rotors)
        t = float(sim.time[0])
        for t0, t1, name, factor, rotor in self.scenario.changes:
            if t < t0 - 1e-9:
                continue
            ramp = 1.0 if t1 <= t0 else min(1.0, (t - t0) / (t1 - t0))
            value = sim.base_params[layout.slice(name)].copy()
            scale = 1.0 + (factor - 1.0) * ramp
            if rotor is None:
                value *= scale
            else:
                value[rotor] *= scale
            sim.set_parameter(np.arange(sim.num_envs), name, value)

    def _hover_speeds(self) -> np.ndarray:
        from multirotor_gym.physics.trim import trim

        cached = getattr(self, "_trim_speeds", None)
        if cached is None:
            cached = self._trim_speeds = trim(self.sim.spec, model=self.sim.model).rotor_speed
        return cached


class _HoverScenarioTask(_ScenarioMixin, HoverTask):
    def sample_episode(self, index, rng):
        s, k = self.scenario, len(index)
        self.target[index] = TARGET
        self.velocity_ref[index] = 0.0
        self.acceleration_ref[index] = 0.0
        self.yaw_ref[index] = math.radians(s.yaw_target_deg)
        state = np.zeros((k, N_BODY + self.sim.num_rotors))
        state[:, 0:3] = np.array(TARGET) + np.array(s.start_offset)
        yaw = euler_to_quat(0.0, 0.0, math.radians(s.start_yaw_deg))
        tilt, axis = math.radians(s.start_tilt_deg), math.radians(s.start_tilt_axis_deg)
        qt = np.array([math.cos(tilt / 2), math.sin(tilt / 2) * math.cos(axis), math.sin(tilt / 2) * math.sin(axis), 0])
        state[:, 6:10] = quat_multiply(yaw, qt)
        state[:, 10:13] = s.start_rates
        state[:, N_BODY:] = self._hover_speeds()
        return _perturbed(s, state, rng)


class _TrajectoryScenarioTask(_ScenarioMixin, TrajectoryTask):
    """The path is the scenario's: one sinusoid per axis, exactly as the task evaluates paths."""

    def sample_episode(self, index, rng):
        s, k = self.scenario, len(index)
        kind, a, w = s.path
        amp, freq, phase = np.zeros((k, 3, 3)), np.zeros((k, 3, 3)), np.zeros((k, 3, 3))
        if kind == "circle":  # x = a cos wt = a sin(wt + pi/2), y = a sin wt
            amp[:, 0, 0], freq[:, 0, 0], phase[:, 0, 0] = a, w, math.pi / 2
            amp[:, 1, 0], freq[:, 1, 0] = a, w
        else:  # x = a sin wt, y = a/2 sin 2wt
            amp[:, 0, 0], freq[:, 0, 0] = a, w
            amp[:, 1, 0], freq[:, 1, 0] = a / 2, 2 * w
        self.amp[index], self.freq[index], self.phase[index] = amp, freq, phase
        pos, vel, acc = s.reference_at(np.zeros(k))
        self.target[index], self.velocity_ref[index], self.acceleration_ref[index] = pos, vel, acc
        self.yaw_ref[index] = 0.0
        state = np.zeros((k, N_BODY + self.sim.num_rotors))
        state[:, 0:3] = pos
        state[:, 3:6] = vel  # level, heading north: body axes = world axes
        state[:, 6] = 1.0
        state[:, N_BODY:] = self._hover_speeds()
        return _perturbed(s, state, rng)


class _ForwardScenarioTask(_ScenarioMixin, ForwardFlightTask):
    """Airspeed commands from the scenario's schedule, heading north; no random commands."""

    def _set_command(self, index):
        v = self.scenario.airspeed_command(self.sim.time[index])
        self.airspeed_cmd[index] = v
        self.yaw_ref[index] = 0.0
        self.velocity_ref[index] = 0.0
        self.velocity_ref[index, 0] = v
        self.next_command[index] = np.inf

    def sample_episode(self, index, rng):
        k = len(index)
        self.sim.time[index] = 0.0
        self._set_command(index)
        speeds, attitude, v_body, rotor = self.table
        v = self.airspeed_cmd[index]

        def interp(table):
            return np.stack([np.interp(v, speeds, col) for col in table.T], axis=1)

        roll_pitch = interp(attitude)
        state = np.zeros((k, self.sim.state.shape[1]))
        state[:, 2] = -ALTITUDE
        state[:, 3:6] = interp(v_body)
        state[:, 6:10] = euler_to_quat(roll_pitch[:, 0], roll_pitch[:, 1], np.zeros(k))
        state[:, N_BODY:] = interp(rotor)
        self.target[index] = [0.0, 0.0, -ALTITUDE]
        return _perturbed(self.scenario, state, rng)

    def advance(self):
        self._set_command(np.arange(self.sim.num_envs))
        self._apply_changes()


_TASKS = {"hover": _HoverScenarioTask, "trajectory": _TrajectoryScenarioTask, "forward": _ForwardScenarioTask}


def scenario_task_class(scenario: Scenario) -> type:
    """A task class for ``scenario`` (a subclass of its kind's task)."""
    base = _TASKS[scenario.kind]
    name = "".join(part.capitalize() for part in scenario.name.replace("-", " ").split()) + "Task"
    return type(name, (base,), {"scenario": scenario, "name": scenario.name})


def make_scenario_env(
    scenario: Scenario, vehicle, num_envs: int, control_hz: float = 100.0, **env_kwargs: Any
) -> MultirotorVectorEnv:
    """The native vector env of ``scenario`` for ``vehicle`` with ``num_envs`` repeats.

    ``env_kwargs`` are further env options (a policy's observation options:
    ``observation_frame``, ``error_integral``, ...); the scenario's own (model,
    wind, episode length) win. Episodes last one control step more than the
    scenario so that the runner's last step is never an autoreset."""
    scenario.check_runnable()
    task = scenario_task_class(scenario)
    env_class = type(task.__name__.replace("Task", "VectorEnv"), (MultirotorVectorEnv,), {"task_class": task})
    options = {
        **env_kwargs,
        "vehicle": vehicle,
        "model": scenario.plant_model,
        "wind": None if scenario.wind is None else scenario.wind(),
        "control_hz": control_hz,
        "episode_seconds": scenario.duration + 1.0 / control_hz,
    }
    for key in ("randomize", "obs_noise"):
        options.setdefault(key, None if key == "randomize" else 0.0)
    return env_class(num_envs=num_envs, **options)
