"""Cold start: the time from a fresh process to a first env step, with numba's disk
cache empty (first use after install) and then warm (every later process).

Each measurement runs in a fresh subprocess with its own NUMBA_CACHE_DIR, so the
cold figures include compiling every kernel a first Hover step, a 256-env vector
step and a first WindHover step (wind models) need. Run it alone: compilation is
CPU-bound and a busy core slows it in proportion.

    python scripts/bench_cold_start.py [--repeats 3]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import json, time
t0 = time.perf_counter()
import gymnasium as gym
import numpy as np
import multirotor_gym  # noqa: F401
t1 = time.perf_counter()
env = gym.make("multirotor_gym/Hover-v0"); env.reset(seed=0); env.step(env.action_space.sample())
t2 = time.perf_counter()
venv = gym.make_vec("multirotor_gym/Hover-v0", num_envs=256, vectorization_mode="vector_entry_point")
venv.reset(seed=0); venv.step(np.zeros((256, 4)))
t3 = time.perf_counter()
wind = gym.make("multirotor_gym/WindHover-v0"); wind.reset(seed=0); wind.step(wind.action_space.sample())
t4 = time.perf_counter()
print(json.dumps({"import": t1 - t0, "first Hover step": t2 - t1, "first vector step (256 envs)": t3 - t2,
                  "first WindHover step": t4 - t3, "total": t4 - t0}))
"""


def measure(cache_dir: str) -> dict[str, float]:
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    out = subprocess.run([sys.executable, "-c", CHILD], env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="cold and warm measurements each")
    args = parser.parse_args()
    rows = []
    for k in range(args.repeats):
        with tempfile.TemporaryDirectory() as cache:
            cold = measure(cache)
            warm = measure(cache)
        rows.append((cold, warm))
        print(f"repeat {k + 1}/{args.repeats}: cold {cold['total']:.1f} s, warm {warm['total']:.1f} s", flush=True)
    print(f"\n{'phase':<30} {'cold [s] (median)':>18} {'warm [s] (median)':>18}")
    for phase in rows[0][0]:
        cold = sorted(r[0][phase] for r in rows)[len(rows) // 2]
        warm = sorted(r[1][phase] for r in rows)[len(rows) // 2]
        print(f"{phase:<30} {cold:>18.2f} {warm:>18.2f}")


if __name__ == "__main__":
    main()
