"""Thread settings for numba's parallel kernels and torch, from the cores this process may use.

The simulator's batched RK4 (`multirotor_gym.physics.kernels.rk4_batch_parallel`)
runs on numba's threading layer; SB3's policy runs on torch's OpenMP threads.
`configure_threads` sets both deliberately and reports what is in force::

    from multirotor_gym.threads import configure_threads
    settings = configure_threads()
    print(settings.line())   # threads: 2 cores available; numba 2 (workqueue layer), torch 2, OpenMP wait PASSIVE

Precedence, for each setting: the function's argument, then the environment
variable, then the automatic choice:

* ``MULTIROTOR_GYM_NUMBA_THREADS``: threads of the parallel physics kernel
  (automatic: the cores this process may use, `available_cores`, capped by
  numba's pool ``NUMBA_NUM_THREADS``).
* ``MULTIROTOR_GYM_TORCH_THREADS``: torch's intra-op threads (automatic: the
  same cores, or 1 where passive waiting could not be set, see below).
* ``MULTIROTOR_GYM_THREADING_LAYER``: numba's threading layer, ``workqueue``,
  ``omp`` or ``tbb`` (automatic: ``workqueue``; numba's own
  ``NUMBA_THREADING_LAYER`` is honoured when this one is not set).
* ``MULTIROTOR_GYM_WAIT_POLICY``: ``passive`` (automatic) or ``default``. Passive
  sets ``OMP_WAIT_POLICY=PASSIVE`` and ``KMP_BLOCKTIME=0`` (unless the user set
  ``OMP_WAIT_POLICY``, ``GOMP_SPINCOUNT`` or ``KMP_BLOCKTIME``): OpenMP threads
  then sleep after a parallel region instead of spinning (with GNU OpenMP's
  default, a short parallel region followed by a 3 ms pause cost 3-9 ms of CPU
  here instead of about 1 ms). An OpenMP runtime reads these
  variables once, when it is loaded, so `apply_early_defaults` runs when
  `multirotor_gym` is imported (its physics kernels call it): that is in time
  when `multirotor_gym` is imported before torch. Otherwise the report says so
  and torch gets 1 thread (a single torch thread has no OpenMP threads to spin).
  The variables stay in ``os.environ``, so child processes inherit them.

Why: spinning OpenMP threads (torch's and numba's OpenMP layer) hold a core that
another process needs, and every parallel region then waits for them; passive
waiting and the workqueue layer keep the training's speed beside a busy process
and cost nothing measurable alone (``scripts/bench_train.py`` measures both; its
figures, machine and command are in the documentation's benchmarks page). The
workqueue layer rather than OpenMP: its threads block instead of spinning whatever
the environment says, it leaves torch's thread count alone (numba's OpenMP layer
resets the OpenMP thread count it shares with torch when it starts) and it is
fork-safe. It is not thread-safe: `multirotor_gym.physics.dynamics.step_inplace` runs one
parallel kernel at a time and gives a concurrent caller the serial kernel (the
same result to the bit).
"""

from __future__ import annotations

import contextlib
import os
import sys
from dataclasses import asdict, dataclass, field

ENV_NUMBA_THREADS = "MULTIROTOR_GYM_NUMBA_THREADS"
ENV_TORCH_THREADS = "MULTIROTOR_GYM_TORCH_THREADS"
ENV_THREADING_LAYER = "MULTIROTOR_GYM_THREADING_LAYER"
ENV_WAIT_POLICY = "MULTIROTOR_GYM_WAIT_POLICY"

LAYERS = ("workqueue", "omp", "tbb")
#: The automatic choices (see the module docstring for the measurements behind them).
DEFAULT_LAYER = "workqueue"
DEFAULT_WAIT_POLICY = "passive"
_WAIT_POLICIES = ("passive", "default")
#: Environment variables through which a user already chose how OpenMP threads wait.
_OPENMP_WAIT_VARS = ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "KMP_BLOCKTIME")
_OPENMP_LIBRARIES = ("libgomp", "libiomp", "libomp")

_OUR_WAIT_VARS = {"OMP_WAIT_POLICY": "PASSIVE", "KMP_BLOCKTIME": "0"}
#: Every environment variable that sets a thread setting here (ours and the libraries'):
#: what a measurement in a fresh process clears to start from the defaults.
THREAD_ENV_VARS = (
    ENV_NUMBA_THREADS,
    ENV_TORCH_THREADS,
    ENV_THREADING_LAYER,
    ENV_WAIT_POLICY,
    *_OPENMP_WAIT_VARS,
    "NUMBA_THREADING_LAYER",
    "NUMBA_NUM_THREADS",
    "OMP_NUM_THREADS",
)
_NUMBA_LAYER_WORDS = ("default", "safe", "threadsafe", "forksafe")

# What apply_early_defaults found and did, per process.
_state: dict = {}


def available_cores() -> int:
    """Cores this process may run on: its CPU affinity where the OS tells it, else the CPU count."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def openmp_loaded() -> bool | None:
    """Whether an OpenMP runtime is loaded in this process (None where it cannot be told)."""
    try:
        with open("/proc/self/maps") as fh:
            maps = fh.read()
    except OSError:
        return True if "torch" in sys.modules else None
    return any(name in maps for name in _OPENMP_LIBRARIES)


def available_layers() -> list[str]:
    """numba's threading layers that load here, in `LAYERS` order. Importing a layer's
    module loads its library (the OpenMP one loads libgomp), not its threads."""
    import importlib

    found = []
    for layer in LAYERS:
        try:
            if layer == "tbb":
                from numba.np.ufunc.parallel import _check_tbb_version_compatible

                _check_tbb_version_compatible()
            importlib.import_module(
                f"numba.np.ufunc.{layer}pool" if layer != "workqueue" else "numba.np.ufunc.workqueue"
            )
        except (ImportError, OSError, ValueError):
            continue
        found.append(layer)
    return found


def _env_int(name: str) -> int | None:
    text = os.environ.get(name, "").strip()
    if not text:
        return None
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"{name} must be a positive integer, got {text!r}") from None
    if value < 1:
        raise ValueError(f"{name} must be a positive integer, got {text!r}")
    return value


def _check_count(name: str, value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return value


def _wait_policy(argument: str | None) -> tuple[str, str]:
    if argument is not None:
        policy, source = argument, "argument"
    elif os.environ.get(ENV_WAIT_POLICY, "").strip():
        policy, source = os.environ[ENV_WAIT_POLICY].strip(), ENV_WAIT_POLICY
    else:
        policy, source = DEFAULT_WAIT_POLICY, "auto"
    policy = policy.lower()
    if policy not in _WAIT_POLICIES:
        raise ValueError(f"wait policy must be one of {_WAIT_POLICIES}, got {policy!r} ({source})")
    return policy, source


def _layer(argument: str | None) -> tuple[str, str]:
    if argument is not None:
        layer, source = argument, "argument"
    elif os.environ.get(ENV_THREADING_LAYER, "").strip():
        layer, source = os.environ[ENV_THREADING_LAYER].strip(), ENV_THREADING_LAYER
    elif os.environ.get("NUMBA_THREADING_LAYER", "").strip():
        layer, source = os.environ["NUMBA_THREADING_LAYER"].strip(), "NUMBA_THREADING_LAYER"
    else:
        import numba

        configured = str(numba.config.THREADING_LAYER).lower()
        if configured != "default" and configured != _state.get("layer_set"):
            layer, source = configured, "numba.config"  # set in code before multirotor_gym was imported
        else:
            layer, source = DEFAULT_LAYER, "auto"
    layer = layer.lower()
    if layer not in LAYERS + _NUMBA_LAYER_WORDS:
        raise ValueError(f"threading layer must be one of {LAYERS}, got {layer!r} ({source})")
    return layer, source


def _apply_wait_policy(policy: str) -> str:
    ours = bool(_state.get("wait_set"))
    user = {
        k: os.environ[k]
        for k in _OPENMP_WAIT_VARS
        if os.environ.get(k, "").strip() and not (ours and k in _OUR_WAIT_VARS)
    }
    if user:
        return "user: " + ", ".join(f"{k}={v}" for k, v in user.items())
    loaded = openmp_loaded()
    if policy == "passive":
        if ours:
            return "PASSIVE"
        if loaded is not True:
            os.environ.update(_OUR_WAIT_VARS)
            _state["wait_set"] = True
            return "PASSIVE"
        return "OpenMP default (an OpenMP runtime was loaded before multirotor_gym: import it before torch)"
    if ours and loaded is not True:
        for key in _OUR_WAIT_VARS:
            os.environ.pop(key, None)
        _state["wait_set"] = False
        return "OpenMP default"
    return "PASSIVE (set earlier, OpenMP runtime loaded)" if ours else "OpenMP default"


def apply_early_defaults(wait_policy: str | None = None, threading_layer: str | None = None) -> dict:
    """What must happen before the libraries start their thread pools; idempotent.

    Sets the OpenMP wait environment (see the module docstring) if no OpenMP
    runtime is loaded yet, and numba's threading layer if numba's threads have
    not started. `multirotor_gym` calls it on import (from its physics kernels),
    `configure_threads` calls it again. Returns what is in force: ``wait`` (how
    OpenMP threads wait), ``layer`` (the layer numba will start, or started, with)
    and where each came from."""
    if "wait" not in _state or wait_policy is not None or os.environ.get(ENV_WAIT_POLICY, "").strip():
        policy, source = _wait_policy(wait_policy)
        _state.update(wait=_apply_wait_policy(policy), wait_source=source)
    import numba
    from numba.np.ufunc import parallel

    layer, source = _layer(threading_layer)  # validates, even where it is too late to apply
    if not parallel._is_initialized:
        numba.config.THREADING_LAYER = layer
        _state.update(layer=layer, layer_source=source, layer_set=layer)
    return {k: _state.get(k) for k in ("wait", "wait_source", "layer", "layer_source")}


@dataclass(frozen=True)
class ThreadSettings:
    """The thread settings in force, as read back from the libraries."""

    cores: int
    numba_threads: int
    numba_pool: int  # threads numba launched (NUMBA_NUM_THREADS); numba_threads <= numba_pool
    threading_layer: str
    torch_threads: int | None  # None when torch is not installed
    wait_policy: str
    sources: dict = field(default_factory=dict)  # setting -> "argument" | an env variable | "auto"
    notes: tuple = ()

    def line(self) -> str:
        """One line for a training log."""
        torch = "not installed" if self.torch_threads is None else self.torch_threads
        text = (
            f"threads: {self.cores} cores available; numba {self.numba_threads} ({self.threading_layer} layer), "
            f"torch {torch}, OpenMP wait {self.wait_policy}"
        )
        given = sorted({s for s in self.sources.values() if s != "auto"})
        if given:
            text += f" [set by {', '.join(given)}]"
        return text + "".join(f"; {note}" for note in self.notes)

    def as_dict(self) -> dict:
        return asdict(self)


def _start_numba_threads() -> None:
    """Start numba's threads now and run one parallel region, so that whatever the
    layer does when it starts (the OpenMP layer sets the OpenMP thread count, which
    torch shares) is done before torch's count is applied."""
    import numpy as np

    _touch(np.zeros(4))


def _touch_py(x):
    for i in _prange(x.shape[0]):
        x[i] += 1.0


import numba as _nb  # noqa: E402  (numba is a dependency; the kernel compiles on first use)

_prange = _nb.prange
_touch = _nb.njit(parallel=True, cache=True)(_touch_py)


def _waits_quietly(wait: str) -> bool:
    """Whether OpenMP threads sleep after a region: passive waiting set in time, or the user's own choice."""
    return wait == "PASSIVE" or wait.startswith("user:")


def _count(name: str, argument, env_name: str, automatic: int) -> tuple[int, str]:
    if argument is not None:
        return _check_count(name, argument), "argument"
    value = _env_int(env_name)
    return (value, env_name) if value is not None else (automatic, "auto")


def configure_threads(
    numba_threads: int | None = None,
    torch_threads: int | None = None,
    threading_layer: str | None = None,
    wait_policy: str | None = None,
    torch: bool = True,
) -> ThreadSettings:
    """Set numba's and torch's thread counts and numba's threading layer; returns the
    settings read back from the libraries (`ThreadSettings.line` for a log).

    Arguments left at None come from the environment variables of the module docstring,
    else the automatic choice: numba and torch on every available core (numba capped by
    its pool, ``NUMBA_NUM_THREADS``; torch on 1 thread where passive waiting could not
    be set), the workqueue layer, passive OpenMP waiting. The wait policy reaches an
    OpenMP runtime only if it is set before that runtime loads (importing
    `multirotor_gym` before torch does it), the threading layer only before numba's
    threads start (the first parallel kernel); the report says what is in force either
    way. numba's threads are started here, before torch's count is applied, because
    numba's OpenMP layer resets the OpenMP thread count it shares with torch when it
    starts. Everything is validated before anything is applied. ``torch=False`` leaves
    torch alone (and unimported)."""
    import numba
    from numba.np.ufunc import parallel

    sources = {}
    cores = available_cores()
    numba_count, sources["numba_threads"] = _count("numba_threads", numba_threads, ENV_NUMBA_THREADS, cores)
    torch_count, torch_source = _count("torch_threads", torch_threads, ENV_TORCH_THREADS, cores)
    requested, layer_source = _layer(threading_layer)
    _wait_policy(wait_policy)

    notes = []
    started_before = parallel._is_initialized
    early = apply_early_defaults(wait_policy, threading_layer)  # before torch loads its OpenMP runtime
    torch_module = None
    if torch:
        with contextlib.suppress(ImportError):
            import torch as torch_module
    sources["threading_layer"] = layer_source
    sources["wait_policy"] = early["wait_source"]
    _start_numba_threads()
    layer = numba.threading_layer()
    if started_before and requested in LAYERS and layer != requested:
        notes.append(f"numba's threads had started on the {layer} layer before {requested} was asked for")
    pool = numba.config.NUMBA_NUM_THREADS
    if numba_count > pool:
        notes.append(f"numba threads capped at its pool of {pool} (NUMBA_NUM_THREADS)")
        numba_count = pool
    numba.set_num_threads(numba_count)

    torch_in_force = None
    if torch_module is not None:
        sources["torch_threads"] = torch_source
        if torch_source == "auto" and torch_count > 1 and not _waits_quietly(early["wait"]):
            # torch's OpenMP threads would spin after every operation: one thread has none
            torch_count = 1
            notes.append(
                "torch on 1 thread: its OpenMP runtime was loaded before the passive wait policy "
                "could be set (import multirotor_gym before torch)"
            )
        torch_module.set_num_threads(torch_count)
        torch_in_force = torch_module.get_num_threads()
    return ThreadSettings(
        cores=cores,
        numba_threads=numba.get_num_threads(),
        numba_pool=pool,
        threading_layer=layer,
        torch_threads=torch_in_force,
        wait_policy=early["wait"],
        sources=sources,
        notes=tuple(notes),
    )
