"""Training throughput of a recipe under each thread setting, alone and beside a busy process.

Usage:  python scripts/bench_train.py [--steps 49152] [--repeat 1] [--json out.json]
        [--layers workqueue,omp] [--numba-threads 1,2] [--torch-threads 1,2]
        [--waits passive,default] [--background 0,1] [--no-legacy] [--hp key=value ...]
        [--settings legacy,auto,omp/2/2/default]  (a list instead of the grid)
        [--background-session new|same] [--wait-quiet SECONDS]

Trains the PPO recipe of ``agents/hyperparams/ppo.toml`` for ``--env`` (read
through `multirotor_gym.training.config`, the same env and model as
``multirotor-gym train``, without the periodic evaluation and checkpoints) for
one warm-up rollout and update, which are not counted, then ``--steps`` more
environment steps (rounded up to whole rollouts), and reports env steps per
second and where the time went:

* env: the native vector env's step (the SB3 adapter's ``step_wait``),
* wrap: VecMonitor and VecNormalize around it,
* infer: the policy's forward pass in the rollout,
* other: the rest of SB3's rollout collection (tensor conversion, buffer, GAE),
* update: PPO's ``train()`` (the gradient epochs).

Each configuration runs in a fresh interpreter (thread settings only take effect
when the libraries start), with the settings passed through the environment
variables of `multirotor_gym.threads`; with ``--background 1`` the script starts
one CPU-bound process (a Python busy loop, in a session of its own unless
``--background-session same``) before that run and stops it after.
"auto" is `multirotor_gym.threads`' automatic choice (no variable set);
"legacy" is the setting before `multirotor_gym.threads` existed: numba's default
layer (tbb, else omp, else workqueue), numba on every core, OpenMP's default
spinning and ``torch.set_num_threads(1)`` called before the first parallel kernel.
The "kept" column is the throughput beside the busy process as a share of the
same setting's throughput alone in the same repeat; "cpu/wall" the CPU seconds
the training process used per second of its run; "others" the cores that the
rest of the machine (other than the training and the busy process) kept busy
during the measured phase: figures are "alone" only where it is near 0.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# A CPU-bound process that also ends when this script does (its parent changes).
BUSY_LOOP = (
    "import os\nparent = os.getppid()\nwhile os.getppid() == parent:\n    for _ in range(1_000_000):\n        pass\n"
)
LEGACY = {
    "name": "legacy",
    "env": {"MULTIROTOR_GYM_THREADING_LAYER": "default", "MULTIROTOR_GYM_WAIT_POLICY": "default"},
}


# ----------------------------------------------------------------------------- child


def timed(times: dict[str, float], key: str, fn):
    """``fn`` wrapped so that the seconds spent in it add up in ``times[key]``."""

    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            times[key] += time.perf_counter() - start

    return wrapper


def _cpu_snapshot(pids: list[int]) -> tuple[float, float, float] | None:
    """(CPU seconds the whole machine has been busy, this process's, the background
    processes'), or None where /proc does not tell."""
    try:
        tick = os.sysconf("SC_CLK_TCK")
        with open("/proc/stat") as fh:
            fields = [int(v) for v in fh.readline().split()[1:]]
        busy = (sum(fields[:8]) - fields[3] - fields[4]) / tick  # all but idle and iowait
        background = 0.0
        for pid in pids:
            with open(f"/proc/{pid}/stat") as fh:
                parts = fh.read().rsplit(")", 1)[1].split()
            background += (int(parts[11]) + int(parts[12])) / tick  # utime, stime
    except (OSError, ValueError, IndexError):
        return None
    return busy, time.process_time(), background


def _child(spec: dict, steps: int, env_id: str, overrides: list[str]) -> dict:
    """One measurement, in this (fresh) interpreter; returns the result record."""
    wall_start = time.perf_counter()
    load_start = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    if spec["name"] == "legacy":
        import torch

        import multirotor_gym  # noqa: F401

        torch.set_num_threads(1)
        settings_line = "legacy: torch.set_num_threads(1) before the first kernel"
    else:
        from multirotor_gym.threads import configure_threads

        settings_line = configure_threads().line()
    import numba
    import torch
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from multirotor_gym.sb3 import SB3VecEnv
    from multirotor_gym.training.config import TrainConfig, algorithm_class

    config = TrainConfig.build("PPO", env_id, overrides, output="unused")
    hp = config.hyperparams
    n_envs, n_steps = config.n_envs, int(hp.get("n_steps", 2048))
    rollout = n_envs * n_steps
    measured = max(1, -(-steps // rollout))

    native = SB3VecEnv(config.env_id, num_envs=n_envs, seed=config.seed, **config.env_kwargs)
    env = VecMonitor(native)
    if bool(hp.get("normalize", True)):
        env = VecNormalize(env, gamma=float(hp.get("gamma", 0.99)))
    times = {"env": 0.0, "outer": 0.0, "infer": 0.0}

    native.step_wait = timed(times, "env", native.step_wait)
    env.step_wait = timed(times, "outer", env.step_wait)

    base = algorithm_class("PPO")
    records = []
    pids = [int(p) for p in os.environ.get("BENCH_TRAIN_BACKGROUND_PIDS", "").split(",") if p]
    snapshots = []

    class TimedPPO(base):
        def collect_rollouts(self, *args, **kwargs):
            for key in times:
                times[key] = 0.0
            if len(records) == 1:  # the warm-up is over
                snapshots.append(_cpu_snapshot(pids))
            start = time.perf_counter()
            result = super().collect_rollouts(*args, **kwargs)
            records.append({"collect": time.perf_counter() - start, **times})
            return result

        def train(self):
            records[-1]["torch_threads"] = torch.get_num_threads()
            start = time.perf_counter()
            super().train()
            records[-1]["update"] = time.perf_counter() - start

    kwargs = config.algorithm_kwargs()
    policy_kwargs = dict(hp.get("policy_kwargs", {}))
    if isinstance(policy_kwargs.get("activation_fn"), str):
        policy_kwargs["activation_fn"] = getattr(torch.nn, policy_kwargs["activation_fn"])
    kwargs["policy_kwargs"] = policy_kwargs
    policy = kwargs.pop("policy", hp.get("policy", "MlpPolicy"))
    model = TimedPPO(policy, env, seed=config.seed, verbose=0, device="cpu", **kwargs)
    model.policy.forward = timed(times, "infer", model.policy.forward)
    cpu_start = time.process_time()
    model.learn(total_timesteps=rollout * (1 + measured))
    cpu = time.process_time()
    snapshots.append(_cpu_snapshot(pids))

    kept = [r for r in records[1:] if "update" in r]  # the first rollout and update are warm-up
    total = {k: sum(r[k] for r in kept) for k in ("collect", "env", "outer", "infer", "update")}
    wall = total["collect"] + total["update"]
    others = None
    if len(snapshots) == 2 and None not in snapshots:
        (b0, o0, g0), (b1, o1, g1) = snapshots
        others = max(0.0, (b1 - b0) - (o1 - o0) - (g1 - g0)) / wall
    return {
        **spec,
        "steps": rollout * len(kept),
        "steps_per_s": rollout * len(kept) / wall,
        "wall_s": wall,
        "env_s": total["env"],
        "wrap_s": total["outer"] - total["env"],
        "infer_s": total["infer"],
        "other_s": total["collect"] - total["outer"] - total["infer"],
        "update_s": total["update"],
        "cpu_s_per_wall_s": (cpu - cpu_start) / max(1e-9, sum(r["collect"] + r["update"] for r in records)),
        "torch_threads_seen": sorted({r["torch_threads"] for r in kept}),
        "numba_threads": numba.get_num_threads(),
        "layer": numba.threading_layer(),
        "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", ""),
        "settings": settings_line,
        "process_s": time.perf_counter() - wall_start,
        "load_start": load_start,
        "other_work_cores": others,  # CPU the rest of the machine used during the measured phase
        "load_end": os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
    }


# ----------------------------------------------------------------------------- parent


def machine() -> str:
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        affinity = sorted(os.sched_getaffinity(0))
    except AttributeError:
        affinity = None
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    text = f"{model}, {os.cpu_count()} logical CPUs"
    if affinity is not None:
        text += f", this process may use {len(affinity)}: {affinity}"
    if load is not None:
        text += f"; load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} at start"
    return text


def versions() -> str:
    out = [f"Python {platform.python_version()}"]
    for name in ("numba", "torch", "stable_baselines3"):
        try:
            module = __import__(name)
            out.append(f"{name} {module.__version__}")
        except ImportError:
            pass
    return ", ".join(out)


def _spec(layer: str, nb: int, tt: int, wait: str) -> dict:
    return {
        "name": f"{layer} nb{nb} t{tt}" + ("" if wait == "passive" else f" {wait}"),
        "env": {
            "MULTIROTOR_GYM_THREADING_LAYER": layer,
            "MULTIROTOR_GYM_NUMBA_THREADS": str(nb),
            "MULTIROTOR_GYM_TORCH_THREADS": str(tt),
            "MULTIROTOR_GYM_WAIT_POLICY": wait,
        },
    }


def configurations(args, layers: list[str]) -> list[dict]:
    if args.settings:
        specs = []
        for text in args.settings.split(","):
            text = text.strip()
            if text in ("legacy", "auto"):
                specs.append(LEGACY if text == "legacy" else {"name": "auto", "env": {}})
                continue
            parts = text.split("/")
            if len(parts) not in (3, 4):
                raise SystemExit(f"--settings: expected layer/numba/torch[/wait] or legacy, got {text!r}")
            specs.append(_spec(parts[0], int(parts[1]), int(parts[2]), parts[3] if len(parts) == 4 else "passive"))
        return specs
    specs = []
    if args.legacy:
        specs.append(LEGACY)
    specs.append({"name": "auto", "env": {}})
    for layer in layers:
        for wait in args.waits:
            for nb in args.numba_threads:
                for tt in args.torch_threads:
                    specs.append(_spec(layer, nb, tt, wait))
    return specs


def wait_for_quiet(limit: float, threshold: float = 0.25, seconds: int = 3) -> float:
    """Wait (at most ``limit`` s) until the machine has been idle for ``seconds``
    consecutive seconds (under ``threshold`` busy cores); returns the seconds waited."""
    start = time.perf_counter()
    quiet = 0
    previous = _cpu_snapshot([])
    while previous is not None and quiet < seconds and time.perf_counter() - start < limit:
        time.sleep(1.0)
        current = _cpu_snapshot([])
        quiet = quiet + 1 if current[0] - previous[0] < threshold else 0
        previous = current
    return time.perf_counter() - start


def run_one(spec: dict, background: int, args) -> dict:
    from multirotor_gym.threads import THREAD_ENV_VARS  # main() has put the tree on sys.path

    env = {k: v for k, v in os.environ.items() if not k.startswith("MULTIROTOR_GYM_") and k not in THREAD_ENV_VARS}
    env.update(spec["env"])
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
    waited = wait_for_quiet(args.wait_quiet) if args.wait_quiet > 0 else 0.0
    busy = [
        subprocess.Popen([sys.executable, "-c", BUSY_LOOP], start_new_session=args.background_session == "new")
        for _ in range(background)
    ]
    env["BENCH_TRAIN_BACKGROUND_PIDS"] = ",".join(str(p.pid) for p in busy)
    try:
        if busy:
            time.sleep(0.5)
        cmd = [
            sys.executable,
            __file__,
            "--child",
            json.dumps({"name": spec["name"]}),
            "--steps",
            str(args.steps),
            "--env",
            args.env,
        ] + [f"--hp={text}" for text in args.hp]
        proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=args.timeout, cwd=ROOT)
    finally:
        for p in busy:
            p.kill()
            p.wait()
    if proc.returncode != 0:
        raise RuntimeError(f"{spec['name']} failed ({proc.returncode}):\n{proc.stdout}\n{proc.stderr}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    result["background"] = background
    result["waited_for_quiet_s"] = waited
    return result


def _others(r: dict) -> str:
    return "" if r.get("other_work_cores") is None else f"{r['other_work_cores']:.2f}"


def table(results: list[dict]) -> str:
    alone = {(r["name"], r["repeat"]): r["steps_per_s"] for r in results if r["background"] == 0}
    head = (
        f"{'setting':<22} {'bg':>2} {'rep':>3} {'steps/s':>8} {'kept':>5} {'env':>6} {'wrap':>6} {'infer':>6} "
        f"{'other':>6} {'update':>7} {'cpu/wall':>8} {'others':>6}  torch threads, layer"
    )
    lines = [head, "-" * len(head)]
    for r in results:
        ref = alone.get((r["name"], r["repeat"]))
        kept = f"{r['steps_per_s'] / ref:5.0%}" if r["background"] and ref else ""
        share = {k: r[f"{k}_s"] / r["wall_s"] for k in ("env", "wrap", "infer", "other", "update")}
        lines.append(
            f"{r['name']:<22} {r['background']:>2} {r['repeat']:>3} {r['steps_per_s']:>8,.0f} {kept:>5} "
            + " ".join(f"{share[k]:>6.0%}" for k in ("env", "wrap", "infer", "other"))
            + f" {share['update']:>7.0%} {r['cpu_s_per_wall_s']:>8.2f} {_others(r):>6}  "
            f"{','.join(map(str, r['torch_threads_seen']))}, {r['layer']}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="multirotor_gym/Hover-v0")
    p.add_argument("--steps", type=int, default=49152, help="measured env steps after the warm-up rollout")
    p.add_argument("--layers", default="available", help="numba threading layers, comma-separated ('available')")
    p.add_argument("--numba-threads", default="1,2")
    p.add_argument("--torch-threads", default="1,2")
    p.add_argument("--waits", default="passive", help="OpenMP wait policies: passive, default (comma-separated)")
    p.add_argument("--background", default="0,1", help="busy background processes, comma-separated")
    p.add_argument(
        "--background-session",
        choices=("new", "same"),
        default="new",
        help="start the busy process in a session of its own (default: like work started elsewhere; "
        "its own scheduling group where the kernel groups by session, sched_autogroup) or in "
        "this script's session (competes thread by thread with the training)",
    )
    p.add_argument(
        "--wait-quiet",
        type=float,
        default=0.0,
        metavar="SECONDS",
        help="before each run, wait up to this long for 3 s of idle machine (for figures on shared machines)",
    )
    p.add_argument(
        "--settings",
        help="instead of the grid: comma-separated layer/numba/torch[/wait], legacy or "
        "auto (multirotor_gym.threads' automatic choice), e.g. legacy,auto,omp/2/2/default",
    )
    p.add_argument("--repeat", type=int, default=1)
    p.add_argument("--no-legacy", dest="legacy", action="store_false", help="leave out the setting before this script")
    p.add_argument("--timeout", type=float, default=900.0, help="seconds per configuration")
    p.add_argument(
        "--hp",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a hyperparameter of the recipe (as multirotor-gym train --hp), e.g. n_envs=16",
    )
    p.add_argument("--json", help="write the results here")
    p.add_argument("--child", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # stop the busy process on the way out

    if args.child:
        print(json.dumps(_child(json.loads(args.child), args.steps, args.env, args.hp)))
        return 0

    sys.path.insert(0, str(ROOT))
    from multirotor_gym.threads import available_layers

    layers = available_layers() if args.layers == "available" else [s.strip() for s in args.layers.split(",")]
    args.numba_threads = [int(s) for s in args.numba_threads.split(",")]
    args.torch_threads = [int(s) for s in args.torch_threads.split(",")]
    args.waits = [s.strip() for s in args.waits.split(",")]
    loads = [int(s) for s in args.background.split(",")]
    specs = configurations(args, layers)
    print(f"machine: {machine()}")
    print(f"software: {versions()}; numba threading layers available: {', '.join(available_layers())}")
    print(f"command: {shlex.join([Path(sys.executable).name, *sys.argv])}")
    print(
        f"recipe: PPO {args.env} from agents/hyperparams/ppo.toml; {args.steps} measured steps per run "
        f"after one warm-up rollout; background: {loads} busy processes ({args.background_session} session)",
        flush=True,
    )
    results = []
    total = len(specs) * len(loads) * args.repeat
    for rep in range(args.repeat):
        for spec in specs:
            for load in loads:
                start = time.perf_counter()
                print(
                    f"[{len(results) + 1}/{total}] {spec['name']}, background {load}, repeat {rep} ...",
                    end=" ",
                    flush=True,
                )
                r = run_one(spec, load, args)
                r["repeat"] = rep
                results.append(r)
                print(
                    f"{r['steps_per_s']:,.0f} steps/s ({time.perf_counter() - start:.0f} s; numba "
                    f"{r['numba_threads']} on {r['layer']}, torch {','.join(map(str, r['torch_threads_seen']))}, "
                    f"other work {_others(r) or '?'} cores)",
                    flush=True,
                )
    print()
    print(table(results))
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": machine(), "argv": sys.argv, "results": results}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
