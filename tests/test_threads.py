"""Thread settings (`multirotor_gym.threads`): applied, reported, overridable, read
back in fresh interpreters after a parallel physics kernel has run; the training
benchmark runs in a tiny configuration."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from multirotor_gym import threads

ROOT = Path(__file__).resolve().parents[1]
_CLEAR = threads.THREAD_ENV_VARS

# Configure, run the parallel RK4 kernel through the vector env (256 envs: above the
# parallel threshold), then read everything back from the libraries.
_READ_BACK = r"""
import json, os, sys
#BEFORE
from multirotor_gym.threads import configure_threads
settings = configure_threads(**json.loads(sys.argv[1]))
import gymnasium as gym
import numba
import numpy as np
import torch
from multirotor_gym.physics.dynamics import PARALLEL_THRESHOLD
n = max(256, PARALLEL_THRESHOLD)
env = gym.make_vec("multirotor_gym/Hover-v0", num_envs=n, vectorization_mode="vector_entry_point")
env.reset(seed=0)
for _ in range(3):
    env.step(np.zeros((n,) + env.single_action_space.shape, np.float32))
print(json.dumps({"reported": settings.as_dict(), "line": settings.line(),
                  "numba_threads": numba.get_num_threads(), "torch_threads": torch.get_num_threads(),
                  "layer": numba.threading_layer(), "OMP_WAIT_POLICY": os.environ.get("OMP_WAIT_POLICY"),
                  "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()}))
"""


def _read_back(env: dict | None = None, kwargs: dict | None = None, before: str = "") -> dict:
    base = {k: v for k, v in os.environ.items() if k not in _CLEAR}
    base["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([base["PYTHONPATH"]] if base.get("PYTHONPATH") else []))
    proc = subprocess.run(
        [sys.executable, "-c", _READ_BACK.replace("#BEFORE", before), json.dumps(kwargs or {})],
        env={**base, **(env or {})},
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _pool() -> int:
    import numba

    return numba.config.NUMBA_NUM_THREADS


pytest.importorskip("torch")


@pytest.mark.slow
def test_automatic_settings_follow_the_available_cores_and_are_reported():
    out = _read_back()
    cores = out["cores"]
    assert out["reported"]["cores"] == cores == threads.available_cores()
    assert out["numba_threads"] == out["reported"]["numba_threads"] == min(cores, _pool())
    # torch keeps its count after numba's parallel kernel has run
    assert out["torch_threads"] == out["reported"]["torch_threads"] == cores
    assert out["layer"] == out["reported"]["threading_layer"] == threads.DEFAULT_LAYER
    assert out["OMP_WAIT_POLICY"] == "PASSIVE" and out["reported"]["wait_policy"] == "PASSIVE"
    assert set(out["reported"]["sources"].values()) == {"auto"}
    line = out["line"]
    assert f"{cores} cores" in line and f"numba {out['numba_threads']} ({threads.DEFAULT_LAYER} layer)" in line
    assert f"torch {cores}" in line and "PASSIVE" in line and "set by" not in line


@pytest.mark.slow
def test_environment_variables_override_and_are_named_in_the_report():
    out = _read_back(
        {threads.ENV_NUMBA_THREADS: "1", threads.ENV_TORCH_THREADS: "2", threads.ENV_WAIT_POLICY: "default"}
    )
    assert out["numba_threads"] == out["reported"]["numba_threads"] == 1
    assert out["torch_threads"] == out["reported"]["torch_threads"] == 2
    assert out["OMP_WAIT_POLICY"] is None and out["reported"]["wait_policy"] == "OpenMP default"
    assert out["reported"]["sources"]["numba_threads"] == threads.ENV_NUMBA_THREADS
    assert out["reported"]["sources"]["torch_threads"] == threads.ENV_TORCH_THREADS
    assert threads.ENV_NUMBA_THREADS in out["line"] and threads.ENV_TORCH_THREADS in out["line"]


@pytest.mark.slow
def test_arguments_override_the_environment():
    out = _read_back(
        {threads.ENV_NUMBA_THREADS: "2", threads.ENV_TORCH_THREADS: "2"},
        {"numba_threads": 1, "torch_threads": 1, "threading_layer": "workqueue"},
    )
    assert out["numba_threads"] == 1 and out["torch_threads"] == 1 and out["layer"] == "workqueue"
    assert set(out["reported"]["sources"].values()) - {"auto"} == {"argument"}


@pytest.mark.slow
def test_numba_threads_are_capped_by_numba_pool():
    out = _read_back({"NUMBA_NUM_THREADS": "1"}, {"numba_threads": 2})
    assert out["numba_threads"] == out["reported"]["numba_threads"] == 1
    assert any("capped" in note for note in out["reported"]["notes"])


@pytest.mark.slow
@pytest.mark.skipif("omp" not in threads.available_layers(), reason="numba's OpenMP layer is not available")
def test_torch_count_survives_numba_openmp_layer():
    # numba's OpenMP layer sets the (shared) OpenMP thread count to its pool size
    # when it starts; configure_threads starts it first and applies torch's count after
    out = _read_back({threads.ENV_THREADING_LAYER: "omp"}, {"torch_threads": 1}, before="import torch")
    assert out["layer"] == "omp"
    assert out["torch_threads"] == out["reported"]["torch_threads"] == 1
    assert out["reported"]["sources"]["threading_layer"] == threads.ENV_THREADING_LAYER


@pytest.mark.slow
def test_torch_imported_first_is_reported_and_gets_one_thread():
    # torch (hence its OpenMP runtime) loaded before multirotor_gym: passive waiting
    # cannot reach it, the report says so, and torch gets no OpenMP threads to spin
    out = _read_back(before="import torch")
    assert out["OMP_WAIT_POLICY"] is None and out["reported"]["wait_policy"].startswith("OpenMP default")
    assert out["torch_threads"] == out["reported"]["torch_threads"] == 1
    assert out["numba_threads"] == min(out["cores"], _pool()) and out["layer"] == threads.DEFAULT_LAYER
    if out["cores"] > 1:
        assert any("torch on 1 thread" in note for note in out["reported"]["notes"]), out


@pytest.mark.slow
def test_user_openmp_wait_setting_is_left_alone():
    out = _read_back({"OMP_WAIT_POLICY": "ACTIVE"})
    assert out["OMP_WAIT_POLICY"] == "ACTIVE" and out["reported"]["wait_policy"] == "user: OMP_WAIT_POLICY=ACTIVE"


# CPU seconds per call of a short parallel operation, back to back and with a 3 ms
# pause after each call: a thread that spins after the operation burns the pause
# (GNU OpenMP's default spinning cost 3-8 ms of CPU per call here, passive waiting
# nothing measurable).
_SPIN = r"""
import json, sys, time
from multirotor_gym.threads import configure_threads
settings = configure_threads(torch_threads=int(sys.argv[1]))
import gymnasium as gym
import numpy as np
import torch
from multirotor_gym.physics import kernels
env = gym.make_vec("multirotor_gym/Hover-v0", num_envs=256, vectorization_mode="vector_entry_point")
env.reset(seed=0)
sim = env.unwrapped.batch.sim
work = np.empty((sim.num_envs, 5, sim.state.shape[1]))  # the RK4 stages' scratch (physics.kernels)
args = (sim.state.copy(), sim.voltage, sim.wind_world, sim.params, sim.physics_dt, sim.substeps, work)
x, w = torch.randn(1024, 128), torch.randn(128, 128)

def cpu_per_call(fn, pause, calls=60):
    fn()
    start = time.process_time()
    for _ in range(calls):
        fn()
        if pause:
            time.sleep(pause)
    return (time.process_time() - start) / calls

out = {"line": settings.line()}
for name, fn in (("kernel", lambda: kernels.rk4_batch_parallel(*args)), ("torch", lambda: torch.tanh(x @ w))):
    out[name] = [cpu_per_call(fn, 0.0), cpu_per_call(fn, 0.003)]
print(json.dumps(out))
"""


@pytest.mark.slow
@pytest.mark.parametrize("torch_threads", [1, 2])
def test_no_thread_spins_after_a_parallel_operation(torch_threads):
    base = {k: v for k, v in os.environ.items() if k not in _CLEAR}
    base["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([base["PYTHONPATH"]] if base.get("PYTHONPATH") else []))
    proc = subprocess.run(
        [sys.executable, "-c", _SPIN, str(torch_threads)],
        env=base,
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    for name in ("kernel", "torch"):  # the numba kernel's threads, and torch's OpenMP threads
        back_to_back, paused = out[name]
        assert paused - back_to_back < 1.5e-3, out


_CONCURRENT = r"""
import json, threading
import numpy as np
from multirotor_gym.threads import configure_threads
settings = configure_threads(torch=False)
from multirotor_gym.physics import make_state
from multirotor_gym.physics.dynamics import PARALLEL_THRESHOLD, step_inplace
from multirotor_gym.physics.params import batch_params, params_of
from multirotor_gym.vehicles import get_vehicle

spec = get_vehicle("quad_x")
n = 2 * PARALLEL_THRESHOLD
rng = np.random.default_rng(0)
starts = [np.repeat(make_state(spec.num_rotors, rotor_speed=600.0)[None], n, 0) for _ in range(4)]
for x in starts:
    x[:, 3:6] += rng.normal(0.0, 1.0, (n, 3))
    x[:, 10:13] += rng.normal(0.0, 0.5, (n, 3))
volts = [rng.uniform(8.0, 14.0, (n, spec.num_rotors)) for _ in starts]
prm = batch_params(params_of(spec), n)
wind = np.zeros((n, 3))

def run(i, out):
    x = starts[i].copy()
    for _ in range(40):
        step_inplace(x, volts[i], wind, prm, 0.002, 2)
    out[i] = x

alone = {}
for i in range(len(starts)):
    run(i, alone)
together = {}
threads = [threading.Thread(target=run, args=(i, together)) for i in range(len(starts))]
for t in threads:
    t.start()
for t in threads:
    t.join()
print(json.dumps({"layer": settings.threading_layer,
                  "equal": all(np.array_equal(alone[i], together[i]) for i in alone),
                  "finite": all(bool(np.isfinite(alone[i]).all()) for i in alone)}))
"""


@pytest.mark.slow
def test_parallel_kernel_from_several_threads_at_once():
    # numba's workqueue layer aborts the process on concurrent parallel launches; the
    # dispatcher runs a concurrent caller on the serial kernel, with the same result
    base = {k: v for k, v in os.environ.items() if k not in _CLEAR}
    base["PYTHONPATH"] = os.pathsep.join([str(ROOT)] + ([base["PYTHONPATH"]] if base.get("PYTHONPATH") else []))
    proc = subprocess.run(
        [sys.executable, "-c", _CONCURRENT], env=base, capture_output=True, text=True, cwd=ROOT, timeout=300
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout.strip().splitlines()[-1])
    assert out == {"layer": threads.DEFAULT_LAYER, "equal": True, "finite": True}


def test_invalid_settings_are_refused(monkeypatch):
    monkeypatch.setenv(threads.ENV_TORCH_THREADS, "two")
    with pytest.raises(ValueError, match=threads.ENV_TORCH_THREADS):
        threads.configure_threads()
    monkeypatch.delenv(threads.ENV_TORCH_THREADS)
    with pytest.raises(ValueError, match="numba_threads"):
        threads.configure_threads(numba_threads=0)
    with pytest.raises(ValueError, match="threading layer"):
        threads.apply_early_defaults(threading_layer="pthreads")
    with pytest.raises(ValueError, match="wait policy"):
        threads.apply_early_defaults(wait_policy="spin")


def test_available_cores_and_layers():
    expected = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    assert threads.available_cores() == expected
    layers = threads.available_layers()
    assert "workqueue" in layers and set(layers) <= set(threads.LAYERS)


@pytest.mark.slow
def test_bench_train_runs_in_a_tiny_configuration(tmp_path):
    out = tmp_path / "bench.json"
    tiny = [
        "--hp=n_envs=8",
        "--hp=n_steps=8",
        "--hp=batch_size=32",
        "--hp=n_epochs=1",
        "--hp=policy_kwargs={net_arch=[8, 8]}",
    ]
    env = {k: v for k, v in os.environ.items() if k not in _CLEAR}
    proc = subprocess.run(
        [
            sys.executable,
            "scripts/bench_train.py",
            "--steps",
            "1",
            "--settings",
            "auto",
            "--background",
            "0,1",
            "--json",
            str(out),
            *tiny,
        ],
        env=env,
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    text = proc.stdout
    assert "machine:" in text and "command:" in text and "steps/s" in text
    assert "[1/2] auto, background 0" in text and "[2/2] auto, background 1" in text
    results = json.loads(out.read_text())["results"]
    assert [(r["name"], r["background"]) for r in results] == [("auto", 0), ("auto", 1)]
    for r in results:
        assert r["steps"] == 64 and r["steps_per_s"] > 0
        parts = sum(r[f"{k}_s"] for k in ("env", "wrap", "infer", "other", "update"))
        assert parts == pytest.approx(r["wall_s"], rel=1e-6)
    cores = threads.available_cores()
    for r in results:
        assert r["numba_threads"] == min(cores, _pool()) and r["torch_threads_seen"] == [cores]
        assert r["layer"] == threads.DEFAULT_LAYER and r["omp_wait_policy"] == "PASSIVE"


def test_bench_train_grid():
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_train", ROOT / "scripts" / "bench_train.py")
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    args = argparse.Namespace(
        settings=None, legacy=True, waits=["passive", "default"], numba_threads=[1, 2], torch_threads=[1]
    )
    names = [c["name"] for c in bench.configurations(args, ["workqueue", "omp"])]
    assert names == [
        "legacy",
        "auto",
        "workqueue nb1 t1",
        "workqueue nb2 t1",
        "workqueue nb1 t1 default",
        "workqueue nb2 t1 default",
        "omp nb1 t1",
        "omp nb2 t1",
        "omp nb1 t1 default",
        "omp nb2 t1 default",
    ]
    omp = bench.configurations(argparse.Namespace(settings="omp/2/1/default"), [])[0]
    assert omp["env"] == {
        threads.ENV_THREADING_LAYER: "omp",
        threads.ENV_NUMBA_THREADS: "2",
        threads.ENV_TORCH_THREADS: "1",
        threads.ENV_WAIT_POLICY: "default",
    }
