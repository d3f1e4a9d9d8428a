"""Fuzz the environments: random and adversarial actions under every hard setting.

Usage:  python scripts/fuzz.py [--steps 2000] [--ids Hover-v0 ForwardFlight-v0 ...]
                               [--vehicles quad_x hex ...] [--envs-per-mode 2] [--seed 0]

For every env id and vehicle preset, a native vector env with severe wind,
domain randomization and observation noise is stepped for ``--steps`` steps,
in two configurations (world frame; heading frame with the error integral).
Its envs are split between the action modes of `ACTION_MODES` (uniform random,
small random, bang-bang, alternating rotors, all rotors at +1 or at -1, the
same rotor differential flipping every few steps, +-1e6, and the cascaded
baseline controller, whose episodes mostly last to the time limit), so that envs
end their episodes on different steps and autoreset asynchronously. A single env
(through `gymnasium.make`, with its checker wrappers) runs the same modes for a
tenth of the steps. Every step checks: no exception, finite observations inside
the observation space (returned and final ones), finite rewards, and the reward
caps: no step that does not terminate scores below -crash weight, and every
step survived scores above every crash step.

Prints a line per (id, vehicle) as it goes and a total; exits non-zero if any
check failed. `tests/test_reliability.py` runs a few hundred steps of it per id.
"""

from __future__ import annotations

import argparse
import sys
import time
import traceback
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

import multirotor_gym  # noqa: F401  (registers the ids)
from multirotor_gym.envs import ENV_IDS
from multirotor_gym.vehicles import list_vehicles


def _random(rng, step, n, k):
    return rng.uniform(-1.0, 1.0, (k, n))


def _small(rng, step, n, k):
    return rng.uniform(-0.2, 0.2, (k, n))


def _bang_bang(rng, step, n, k):
    return rng.choice([-1.0, 1.0], (k, n))


def _alternating(rng, step, n, k):  # neighbouring rotors opposite, swapped every step: pure yaw / roll torque
    return np.tile(np.where((np.arange(n) + step) % 2 == 0, 1.0, -1.0), (k, 1))


def _full(rng, step, n, k):
    return np.ones((k, n))


def _off(rng, step, n, k):
    return -np.ones((k, n))


def _flip(rng, step, n, k):  # first half of the rotors +1, second half -1, flipped every 5 steps
    sign = 1.0 if (step // 5) % 2 == 0 else -1.0
    return np.tile(np.where(np.arange(n) < n // 2, sign, -sign), (k, 1))


def _huge(rng, step, n, k):  # far outside [-1, 1]: must be clipped
    return rng.choice([-1e6, 1e6], (k, n))


#: Action modes: f(rng, step, num_rotors, k) -> (k, num_rotors) actions. "controller" (the
#: cascaded baseline on the true state, so that some episodes survive to the time limit) is
#: computed by the runners for its rows.
ACTION_MODES = {
    "random": _random,
    "small": _small,
    "bang_bang": _bang_bang,
    "alternating": _alternating,
    "full": _full,
    "off": _off,
    "flip": _flip,
    "huge": _huge,
    "controller": None,
}


def _controller(env):
    from multirotor_gym.agents.controllers import ControllerPolicy

    base = env.unwrapped
    return ControllerPolicy(base.batch.sim.spec, control_hz=1.0 / base.batch.sim.control_dt)


#: Environment settings fuzzed: everything hard at once.
HARD = dict(wind="severe", randomize=True, obs_noise=0.05)
CONFIGS = {"world": {}, "heading+integral": dict(observation_frame="heading", error_integral=1.0)}


@dataclass
class Stats:
    """What a fuzz run saw (summed over runs with `add`)."""

    steps: int = 0  # env steps (one per env per vector step)
    episodes: int = 0  # episodes ended (terminated or truncated)
    crashes: int = 0
    exceptions: list[str] = field(default_factory=list)
    nonfinite_obs: int = 0
    out_of_space: int = 0
    nonfinite_reward: int = 0
    below_crash: int = 0  # steps not terminating with reward < -crash weight
    min_surviving: float = np.inf  # lowest reward of a step that did not terminate
    max_crash: float = -np.inf  # highest reward of a terminating step
    crash_weight: float = 0.0

    @property
    def failures(self) -> int:
        ordered = self.crashes == 0 or self.min_surviving > self.max_crash
        return (
            len(self.exceptions)
            + self.nonfinite_obs
            + self.out_of_space
            + self.nonfinite_reward
            + self.below_crash
            + (0 if ordered else 1)
        )

    def add(self, other: Stats) -> None:
        for name in (
            "steps",
            "episodes",
            "crashes",
            "nonfinite_obs",
            "out_of_space",
            "nonfinite_reward",
            "below_crash",
        ):
            setattr(self, name, getattr(self, name) + getattr(other, name))
        self.exceptions += other.exceptions
        self.min_surviving = min(self.min_surviving, other.min_surviving)
        self.max_crash = max(self.max_crash, other.max_crash)
        self.crash_weight = max(self.crash_weight, other.crash_weight)

    def record(self, obs_ok_finite: int, obs_ok_space: int, reward, terminated, truncated) -> None:
        reward = np.atleast_1d(np.asarray(reward, dtype=np.float64))
        terminated = np.atleast_1d(terminated)
        truncated = np.atleast_1d(truncated)
        self.steps += reward.size
        self.nonfinite_obs += obs_ok_finite
        self.out_of_space += obs_ok_space
        self.nonfinite_reward += int(np.count_nonzero(~np.isfinite(reward)))
        self.episodes += int(np.count_nonzero(terminated | truncated))
        self.crashes += int(np.count_nonzero(terminated))
        alive = reward[~terminated]
        if alive.size:
            self.below_crash += int(np.count_nonzero(alive < -self.crash_weight))
            self.min_surviving = min(self.min_surviving, float(alive.min()))
        if terminated.any():
            self.max_crash = max(self.max_crash, float(reward[terminated].max()))

    def line(self) -> str:
        return (
            f"steps {self.steps:>9,}  episodes {self.episodes:>6,}  crashes {self.crashes:>6,}  "
            f"exceptions {len(self.exceptions)}  non-finite obs {self.nonfinite_obs}  "
            f"out-of-space obs {self.out_of_space}  non-finite rewards {self.nonfinite_reward}  "
            f"below -crash {self.below_crash}  min survived {self.min_surviving:.3f}  "
            f"max crash {self.max_crash:.3f}"
        )


def _check_obs(space, obs) -> tuple[int, int]:
    """(non-finite count, 1 if outside the space) of one observation or a batch (rows)."""
    obs = np.asarray(obs)
    bad = int(np.count_nonzero(~np.isfinite(obs)))
    rows = obs.reshape(-1, space.shape[-1]).astype(np.float32)
    outside = int(np.count_nonzero(~((rows >= space.low) & (rows <= space.high)).all(axis=1)))
    return bad, outside


def fuzz_vector(env_id: str, vehicle: str, steps: int, seed: int = 0, envs_per_mode: int = 2, **kwargs) -> Stats:
    """``steps`` vector steps of one id and vehicle with every action mode (see module doc)."""
    stats = Stats()
    try:
        venv = gym.make_vec(
            env_id,
            num_envs=envs_per_mode * len(ACTION_MODES),
            vectorization_mode="vector_entry_point",
            vehicle=vehicle,
            **{**HARD, **kwargs},
        )
        stats.crash_weight = venv.unwrapped.batch.weights["crash"]
        space = venv.single_observation_space
        n = venv.single_action_space.shape[0]
        rng = np.random.default_rng(seed)
        policy = _controller(venv)
        obs, _ = venv.reset(seed=seed)
        stats.record(*_check_obs(space, obs), np.zeros(0), np.zeros(0, bool), np.zeros(0, bool))
        for t in range(steps):
            parts = []
            for k, mode in enumerate(ACTION_MODES.values()):
                rows = slice(k * envs_per_mode, (k + 1) * envs_per_mode)
                parts.append(policy(obs, venv)[rows] if mode is None else mode(rng, t, n, envs_per_mode))
            actions = np.concatenate(parts)
            obs, reward, terminated, truncated, info = venv.step(actions.astype(np.float32))
            bad, outside = _check_obs(space, obs)
            done = terminated | truncated
            if done.any():
                finals = np.stack(list(info["final_obs"][done]))
                b2, o2 = _check_obs(space, finals)
                bad, outside = bad + b2, outside + o2
            stats.record(bad, outside, reward, terminated, truncated)
        venv.close()
    except Exception:
        stats.exceptions.append(f"{env_id} {vehicle} vector: {traceback.format_exc(limit=3)}")
    return stats


def fuzz_single(env_id: str, vehicle: str, steps: int, seed: int = 0, **kwargs) -> Stats:
    """``steps`` single-env steps (through gym.make's wrappers), the action mode changing each episode."""
    stats = Stats()
    try:
        env = gym.make(env_id, vehicle=vehicle, **{**HARD, **kwargs})
        stats.crash_weight = env.unwrapped.batch.weights["crash"]
        space = env.observation_space
        n = env.action_space.shape[0]
        rng = np.random.default_rng(seed)
        modes = list(ACTION_MODES.values())
        policy = _controller(env)
        episode = 0
        obs, _ = env.reset(seed=seed)
        stats.record(*_check_obs(space, obs), np.zeros(0), np.zeros(0, bool), np.zeros(0, bool))
        for t in range(steps):
            mode = modes[(seed + episode) % len(modes)]
            action = (policy(obs, env) if mode is None else mode(rng, t, n, 1)[0]).astype(np.float32)
            obs, reward, terminated, truncated, _ = env.step(action)
            stats.record(*_check_obs(space, obs), reward, terminated, truncated)
            if terminated or truncated:
                episode += 1
                obs, _ = env.reset()
                stats.record(*_check_obs(space, obs), np.zeros(0), np.zeros(0, bool), np.zeros(0, bool))
        env.close()
    except Exception:
        stats.exceptions.append(f"{env_id} {vehicle} single: {traceback.format_exc(limit=3)}")
    return stats


def fuzz_id(env_id: str, vehicles, steps: int, seed: int = 0, envs_per_mode: int = 2, progress=None) -> Stats:
    """Every vehicle and configuration of one id: vector runs of ``steps`` steps, single runs of a tenth."""
    total = Stats()
    for vehicle in vehicles:
        for k, (config, kwargs) in enumerate(CONFIGS.items()):
            start = time.perf_counter()
            stats = fuzz_vector(env_id, vehicle, steps, seed + k, envs_per_mode, **kwargs)
            stats.add(fuzz_single(env_id, vehicle, max(1, steps // 10), seed + k, **kwargs))
            total.add(stats)
            if progress is not None:
                progress(
                    f"{env_id:<32} {vehicle:<11} {config:<17} {stats.line()}  ({time.perf_counter() - start:.1f} s)"
                )
    return total


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=2000, help="vector steps per id, vehicle and configuration")
    parser.add_argument(
        "--ids",
        nargs="*",
        default=None,
        help="env ids (default: all registered); 'Hover-v0' is short for 'multirotor_gym/Hover-v0'",
    )
    parser.add_argument("--vehicles", nargs="*", default=None, help="vehicle presets (default: all)")
    parser.add_argument("--envs-per-mode", type=int, default=2, help="envs per action mode in the vector env")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    if args.steps < 1 or args.envs_per_mode < 1:
        parser.error("--steps and --envs-per-mode must be >= 1")
    ids = [i if i.startswith("multirotor_gym/") else f"multirotor_gym/{i}" for i in (args.ids or ENV_IDS)]
    unknown = [i for i in ids if i not in ENV_IDS]
    if unknown:
        parser.error(f"unknown id(s) {unknown}; valid: {list(ENV_IDS)}")
    vehicles = args.vehicles or list_vehicles()
    unknown = [v for v in vehicles if v not in list_vehicles()]
    if unknown:
        parser.error(f"unknown vehicle(s) {unknown}; valid: {list_vehicles()}")
    print(
        f"fuzz: {len(ids)} ids x {len(vehicles)} vehicles x {len(CONFIGS)} configurations, "
        f"{args.steps} vector steps each ({args.envs_per_mode * len(ACTION_MODES)} envs: "
        f"{', '.join(ACTION_MODES)}) + {max(1, args.steps // 10)} single-env steps; "
        f"settings {HARD}",
        flush=True,
    )
    start = time.perf_counter()
    total = Stats()
    for env_id in ids:
        total.add(
            fuzz_id(
                env_id,
                vehicles,
                args.steps,
                args.seed,
                args.envs_per_mode,
                progress=lambda line: print(line, flush=True),
            )
        )
    print(f"total {total.line()}  ({time.perf_counter() - start:.0f} s)")
    for text in total.exceptions:
        print(text, file=sys.stderr)
    print(
        "FAILED"
        if total.failures
        else "OK: no exception, no non-finite or out-of-space observation, "
        "no non-finite reward, every step survived above every crash step"
    )
    return 1 if total.failures else 0


if __name__ == "__main__":
    sys.exit(main())
