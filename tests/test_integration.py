"""Integration accuracy of the default physics step (500 Hz RK4).

Stated tolerance: over a 2 s aggressive manoeuvre (rates beyond 5 rad/s, large
voltage steps every 10 ms control period), the default step agrees with a 10x
finer step to 10 um in position, 1e-6 in quaternion, 1e-6 rad/s in rates and
1e-4 rad/s in rotor speed (measured when written: 5e-8 m, 7e-9, 5e-9 rad/s,
1.6e-6 rad/s).
"""

from __future__ import annotations

import numpy as np
import pytest

from multirotor_gym import get_vehicle
from multirotor_gym.physics import DEFAULT_PHYSICS_HZ, step, trim


def test_default_step_matches_ten_times_finer():
    spec = get_vehicle("quad_x")
    rng = np.random.default_rng(7)
    x0 = trim(spec, 6.0).state
    control_dt = 0.01
    dt = 1.0 / DEFAULT_PHYSICS_HZ
    sub = int(round(control_dt / dt))
    coarse = fine = x0
    max_rate = 0.0
    for k in range(200):
        t = k * control_dt
        volts = 7.8 + 5.0 * np.sin(2 * np.pi * 1.7 * t + np.arange(4) * 1.9) + rng.uniform(-2, 2, 4)
        coarse = step(spec, coarse, volts, dt, substeps=sub)
        fine = step(spec, fine, volts, dt / 10, substeps=10 * sub)
        max_rate = max(max_rate, np.abs(fine[10:13]).max())
    assert max_rate > 5.0, "manoeuvre not aggressive enough to test anything"
    np.testing.assert_allclose(coarse[0:3], fine[0:3], atol=1e-5)
    np.testing.assert_allclose(coarse[6:10], fine[6:10], atol=1e-6)
    np.testing.assert_allclose(coarse[10:13], fine[10:13], atol=1e-6)
    np.testing.assert_allclose(coarse[13:], fine[13:], atol=1e-4)


_ROLLOUT = """
import hashlib, numpy as np, gymnasium as gym, multirotor_gym
env = gym.make_vec("multirotor_gym/Hover-v0", num_envs=4, vectorization_mode="vector_entry_point",
                   observation_frame="heading")
obs, _ = env.reset(seed=5)
rng = np.random.default_rng(0)
digest = hashlib.sha256()
for _ in range(100):
    obs, reward, *_ = env.step(rng.uniform(-1, 1, (4, 4)))
    digest.update(env.unwrapped.batch.sim.state.tobytes() + obs.tobytes() + reward.tobytes())
print(digest.hexdigest())
"""


@pytest.mark.slow
def test_first_compile_and_cached_kernels_repeat_a_rollout_bit_for_bit(tmp_path):
    """A run repeats bit for bit whether numba compiles the kernels in the process
    (a fresh install's first run) or loads them from its cache (every later run)."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba_cache")}
    runs = [
        subprocess.run([sys.executable, "-c", _ROLLOUT], env=env, capture_output=True, text=True, check=True)
        for _ in range(2)
    ]
    assert any((tmp_path / "numba_cache").rglob("*.nbc")), "the first run wrote no cache: nothing was compared"
    assert runs[0].stdout.strip() == runs[1].stdout.strip()
