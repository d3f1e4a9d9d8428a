"""The Ray options of a distributed run, checked, and the Ray session they open.

`RayOptions` holds how a run is spread: EnvRunners (each one process holding one
native vector env), envs per runner, CPUs per runner (also each runner's numba and
torch threads), learners and their device, and where Ray runs (a local instance of
``num_cpus`` CPUs, or a cluster at ``address``). A bad value is a one-line
`ConfigError` naming the option and its allowed range. `ray_session` starts or
joins Ray and checks that the cluster has the CPUs and GPUs the options ask for
(otherwise RLlib would wait for them forever).
"""

from __future__ import annotations

import contextlib
import dataclasses
import re
from dataclasses import dataclass

from multirotor_gym.training.config import ConfigError

DEVICES = ("auto", "cpu", "cuda")
#: Upper bounds that catch a typo (a missing comma, an extra digit) rather than limit a cluster.
MAX_RUNNERS = 4096
MAX_ENVS_PER_RUNNER = 1_000_000
MAX_LEARNERS = 1024
_ADDRESS = re.compile(r"(?:auto|(?:ray://)?[A-Za-z0-9_.\-\[\]:]+:\d{1,5})\Z")


def _count(name: str, value, low: int, high: int, none_ok: bool = False) -> None:
    if value is None and none_ok:
        return
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f"{name} must be an integer in [{low}, {high}], got {value!r}")


@dataclass(frozen=True)
class RayOptions:
    """How an RLlib run is spread over processes and machines.

    Attributes:
        runners: EnvRunner processes (0: sample in the driver process), in [0, 4096].
        envs_per_runner: envs in each runner's native vector env, in [1, 1e6]; None:
            the recipe's ``n_envs`` shared out over the runners (so that one rollout
            has the recipe's size).
        cpus_per_runner: CPUs Ray reserves for each runner, in [1, 64]; also its numba
            and torch threads.
        learners: learner processes (0: one learner in the driver process), in [0, 1024].
        device: the learners' device: "auto" (CUDA when torch sees a GPU), "cpu" or "cuda".
            The envs always run on CPU.
        num_cpus: CPUs of a local Ray instance (None: every core); only without ``address``.
        address: None (start a local Ray instance), "auto" (the cluster this machine
            joined with ``ray start``) or ``host:port`` / ``ray://host:port``.
    """

    runners: int = 1
    envs_per_runner: int | None = None
    cpus_per_runner: int = 1
    learners: int = 0
    device: str = "auto"
    num_cpus: int | None = None
    address: str | None = None

    def __post_init__(self) -> None:
        _count("runners", self.runners, 0, MAX_RUNNERS)
        _count("envs_per_runner", self.envs_per_runner, 1, MAX_ENVS_PER_RUNNER, none_ok=True)
        _count("cpus_per_runner", self.cpus_per_runner, 1, 64)
        _count("learners", self.learners, 0, MAX_LEARNERS)
        _count("num_cpus", self.num_cpus, 1, 4096, none_ok=True)
        if self.device not in DEVICES:
            raise ConfigError(f"device must be one of {', '.join(DEVICES)}, got {self.device!r}")
        if self.address is not None and (not isinstance(self.address, str) or not _ADDRESS.match(self.address)):
            raise ConfigError(f"address must be auto, host:port or ray://host:port, got {self.address!r}")
        if self.address is not None and self.num_cpus is not None:
            raise ConfigError(
                "num_cpus sets the CPUs of a local Ray instance and cannot be given with address "
                f"{self.address!r} (the cluster's nodes declare their own with ray start --num-cpus)"
            )

    def envs_for(self, n_envs: int) -> int:
        """Envs per runner: ``envs_per_runner``, or the recipe's ``n_envs`` shared out over the runners."""
        if self.envs_per_runner is not None:
            return self.envs_per_runner
        return max(1, -(-n_envs // max(1, self.runners)))

    def to_dict(self) -> dict:
        """The options as a TOML-friendly table (None values left out)."""
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


def resolve_device(device: str) -> str:
    """ "cpu" or "cuda" for a `RayOptions.device`; "cuda" where torch sees no GPU is a `ConfigError`."""
    if device not in DEVICES:
        raise ConfigError(f"device must be one of {', '.join(DEVICES)}, got {device!r}")
    if device == "cpu":
        return "cpu"
    import torch

    available = torch.cuda.is_available()
    if device == "cuda" and not available:
        raise ConfigError(
            f"device cuda: torch {torch.__version__} sees no CUDA GPU here (use device auto or cpu, or a torch "
            "build with CUDA on a machine with a GPU)"
        )
    return "cuda" if available else "cpu"


def needed_resources(options: RayOptions, device: str) -> dict[str, int]:
    """CPUs and GPUs that the runners and learners reserve (the driver reserves none): a
    learner takes one CPU, or one GPU on cuda (RLlib's "auto" CPUs per learner)."""
    cpus = options.runners * options.cpus_per_runner + (options.learners if device == "cpu" else 0)
    gpus = options.learners if device == "cuda" else 0
    return {"CPU": cpus, "GPU": gpus}


def check_resources(options: RayOptions, device: str, available: dict) -> None:
    """A `ConfigError` when the cluster lacks the CPUs or GPUs that ``options`` reserve."""
    need = needed_resources(options, device)
    for key, amount in need.items():
        have = float(available.get(key, 0.0))
        if amount > have:
            what = (
                f"runners {options.runners} x cpus_per_runner {options.cpus_per_runner}"
                + (f" + learners {options.learners}" if device == "cpu" and options.learners else "")
                if key == "CPU"
                else f"learners {options.learners} on cuda (one GPU each)"
            )
            raise ConfigError(
                f"{what} need {amount} {key}s, but the Ray cluster has {have:g}: fewer runners or learners, "
                "or a bigger cluster (ray start on more nodes)"
            )


@contextlib.contextmanager
def ray_session(options: RayOptions, device: str = "cpu"):
    """Start (or join) Ray for ``options`` and check its resources; yields the ray module.

    A Ray that is already initialised in this process is used as it is and left running;
    one started here is shut down on the way out."""
    import ray

    started = False
    if not ray.is_initialized():
        kwargs = {"include_dashboard": False, "log_to_driver": True}
        if options.address is not None:
            kwargs["address"] = options.address
        elif options.num_cpus is not None:
            kwargs["num_cpus"] = options.num_cpus
        try:
            ray.init(**kwargs)
        except ConnectionError as exc:
            raise ConfigError(f"address {options.address!r}: cannot connect to a Ray cluster ({exc})") from None
        started = True
    try:
        check_resources(options, device, ray.cluster_resources())
        yield ray
    finally:
        if started:
            ray.shutdown()
