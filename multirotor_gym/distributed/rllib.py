"""An SB3 PPO recipe as an RLlib ``PPOConfig`` on RLlib's new API stack.

The recipes of ``agents/hyperparams/ppo.toml`` are written for Stable-Baselines3;
`ppo_config` maps one (a `TrainConfig`) to RLlib, key by key:

=================  ==============================================================
recipe (SB3)       RLlib
=================  ==============================================================
n_envs             envs over all EnvRunners (`RayOptions.envs_for`)
n_steps            ``rollout_fragment_length`` (steps per env per rollout); the
                   train batch is n_steps x all envs, as on the SB3 path
batch_size         ``minibatch_size``
n_epochs           ``num_epochs``
learning_rate      ``lr`` (``lin_<x>``: the schedule [[0, x], [total_timesteps, 0]])
gamma, gae_lambda  ``gamma``, ``lambda_``
clip_range         ``clip_param`` (a number; RLlib has no schedule for it)
ent_coef, vf_coef  ``entropy_coeff``, ``vf_loss_coeff``
max_grad_norm      ``grad_clip`` by global norm
normalize          RLlib's ``MeanStdFilter`` connector on observations (clipped to
                   +-10) and the runners' reward normalisation (`multirotor_gym.distributed.envs`)
policy_kwargs      net_arch -> separate policy and value MLPs (``vf_share_layers``
                   false), activation_fn, log_std_init (a state-independent log std,
                   as SB3's), ortho_init (SB3's orthogonal initialisation)
=================  ==============================================================

SB3's defaults fill the keys a recipe leaves out (read from SB3's PPO signature), so
an RLlib run and an SB3 run of the same recipe use the same numbers. KL penalties
and value clipping are off (SB3's PPO has neither by default); RLlib standardises
advantages over the train batch, SB3 over each minibatch. A recipe key the mapping
does not cover is a one-line `ConfigError` listing the keys it covers.
"""

from __future__ import annotations

import inspect
import math
from typing import Any

import numpy as np
from ray.rllib.algorithms.ppo import PPOConfig
from ray.rllib.algorithms.ppo.torch.default_ppo_torch_rl_module import DefaultPPOTorchRLModule
from ray.rllib.callbacks.callbacks import RLlibCallback
from ray.rllib.connectors.env_to_module import MeanStdFilter
from ray.rllib.core.rl_module.rl_module import RLModuleSpec

from multirotor_gym.distributed import envs
from multirotor_gym.distributed.options import RayOptions
from multirotor_gym.training.config import TRAINING_KEYS, ConfigError, TrainConfig

#: Recipe keys (besides `TRAINING_KEYS`) that `ppo_config` maps.
MAPPED = (
    "n_steps",
    "batch_size",
    "n_epochs",
    "learning_rate",
    "gamma",
    "gae_lambda",
    "clip_range",
    "ent_coef",
    "vf_coef",
    "max_grad_norm",
    "policy_kwargs",
    "normalize_advantage",
    "clip_range_vf",
)
POLICY_KWARGS = ("net_arch", "activation_fn", "log_std_init", "ortho_init")
_ACTIVATIONS = {"Tanh": "tanh", "ReLU": "relu", "SiLU": "silu", "Identity": "linear"}
#: How far observations are clipped after normalisation (SB3's VecNormalize clip_obs).
OBS_CLIP = 10.0


def sb3_ppo_defaults() -> dict[str, Any]:
    """SB3 PPO's constructor defaults (what a recipe that leaves a key out gets on the SB3 path)."""
    from stable_baselines3 import PPO

    return {
        name: p.default
        for name, p in inspect.signature(PPO.__init__).parameters.items()
        if p.default is not inspect.Parameter.empty
    }


class RecipePPOModule(DefaultPPOTorchRLModule):
    """RLlib's default PPO module with SB3's initialisation: ``log_std_init`` for the
    state-independent log std and, with ``ortho_init``, orthogonal weights (gain
    sqrt(2) in the hidden layers, 0.01 on the action mean, 1 on the value) and zero biases."""

    def setup(self) -> None:
        super().setup()
        import torch

        config = self.model_config if isinstance(self.model_config, dict) else {}
        with torch.no_grad():
            if config.get("ortho_init", True):
                for part, gain in ((self.encoder, math.sqrt(2)), (self.pi, 0.01), (getattr(self, "vf", None), 1.0)):
                    if part is None:
                        continue
                    layers = [m for m in part.modules() if isinstance(m, torch.nn.Linear)]
                    for i, layer in enumerate(layers):
                        last = part is not self.encoder and i == len(layers) - 1
                        torch.nn.init.orthogonal_(layer.weight, gain=gain if last else math.sqrt(2))
                        torch.nn.init.zeros_(layer.bias)
            log_std = getattr(self.pi, "log_std", None)
            if log_std is not None:
                log_std.fill_(float(config.get("log_std_init", 0.0)))


class SuccessMetrics(RLlibCallback):
    """Logs each finished training episode's success (``info["is_success"]``, the task's
    rule of `multirotor_gym.training.evaluate`) and crash as ``success_rate`` and
    ``crash_rate`` of the EnvRunners' results (means over the last 100 episodes)."""

    def on_episode_end(self, *, episode, metrics_logger=None, **kwargs) -> None:
        if metrics_logger is None:
            return
        info = episode.get_infos(-1)
        metrics_logger.log_value("success_rate", float(bool(info.get("is_success", False))), reduce="mean", window=100)
        metrics_logger.log_value("crash_rate", float(bool(episode.is_terminated)), reduce="mean", window=100)


def observation_filter(env=None, spaces=None, device=None) -> MeanStdFilter:
    """The env-to-module connector of a normalising recipe (RLlib calls it on every runner)."""
    return MeanStdFilter(clip_by_value=OBS_CLIP)


def _number(key: str, value, low: float = 0.0, high: float = math.inf, low_open: bool = False) -> float:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    if ok:
        ok = (value > low if low_open else value >= low) and value <= high
    if not ok:
        bound = f"({low:g}" if low_open else f"[{low:g}"
        raise ConfigError(f"hyperparameter {key} must be a number in {bound}, {high:g}], got {value!r}")
    return float(value)


def _learning_rate(value, total: int):
    if isinstance(value, str):
        try:
            start = float(value.removeprefix("lin_")) if value.startswith("lin_") else math.nan
        except ValueError:
            start = math.nan
        if not (math.isfinite(start) and start > 0):
            raise ConfigError(f"hyperparameter learning_rate must be a positive number or 'lin_<x>', got {value!r}")
        return [[0, start], [int(total), 0.0]]
    return _number("learning_rate", value, 0.0, 1.0, low_open=True)


def model_config(policy_kwargs: dict) -> dict[str, Any]:
    """RLlib's model config for SB3 ``policy_kwargs`` (`POLICY_KWARGS`, SB3's defaults otherwise)."""
    unknown = sorted(set(policy_kwargs) - set(POLICY_KWARGS))
    if unknown:
        raise ConfigError(f"policy_kwargs {unknown} are not mapped to RLlib; the rllib backend takes {POLICY_KWARGS}")
    arch = policy_kwargs.get("net_arch", [64, 64])
    if isinstance(arch, dict):
        if set(arch) != {"pi", "vf"} or arch["pi"] != arch["vf"]:
            raise ConfigError(
                f"policy_kwargs.net_arch {arch!r}: the rllib backend needs one list for both networks "
                "(or pi and vf equal)"
            )
        arch = arch["pi"]
    if not isinstance(arch, list) or not arch or not all(isinstance(n, int) and 1 <= n <= 65536 for n in arch):
        raise ConfigError(f"policy_kwargs.net_arch must be a list of layer sizes in [1, 65536], got {arch!r}")
    activation = policy_kwargs.get("activation_fn", "Tanh")
    if activation not in _ACTIVATIONS:
        raise ConfigError(f"policy_kwargs.activation_fn must be one of {list(_ACTIVATIONS)}, got {activation!r}")
    log_std = _number("policy_kwargs.log_std_init", policy_kwargs.get("log_std_init", 0.0), -20.0, 20.0)
    ortho = policy_kwargs.get("ortho_init", True)
    if not isinstance(ortho, bool):
        raise ConfigError(f"policy_kwargs.ortho_init must be true or false, got {ortho!r}")
    return {
        "fcnet_hiddens": list(arch),
        "fcnet_activation": _ACTIVATIONS[activation],
        "vf_share_layers": False,
        "free_log_std": True,
        "log_std_init": log_std,
        "ortho_init": ortho,
    }


def ppo_config(config: TrainConfig, options: RayOptions, device: str = "cpu") -> PPOConfig:
    """The RLlib ``PPOConfig`` of ``config``'s recipe, spread as ``options`` say, its learners on
    ``device`` ("cpu" or "cuda"; `multirotor_gym.distributed.options.resolve_device`)."""
    if config.algo != "PPO":
        raise ConfigError(f"the rllib backend trains PPO recipes, got algo {config.algo}")
    hp = config.hyperparams
    unknown = sorted(set(hp) - set(MAPPED) - set(TRAINING_KEYS))
    if unknown:
        raise ConfigError(
            f"hyperparameter(s) {unknown} are not mapped to RLlib; the rllib backend takes "
            f"{sorted(MAPPED)} and the training keys {sorted(TRAINING_KEYS)}"
        )
    if hp.get("policy", "MlpPolicy") != "MlpPolicy":
        raise ConfigError(f"policy must be MlpPolicy for the rllib backend, got {hp['policy']!r}")
    if hp.get("normalize_advantage", True) is not True:
        raise ConfigError("normalize_advantage must be true for the rllib backend (RLlib always standardises them)")
    if hp.get("clip_range_vf") is not None:
        raise ConfigError("clip_range_vf is not mapped to RLlib (its vf_clip_param clips the loss, not the value)")
    sb3 = sb3_ppo_defaults()
    get = lambda key: hp.get(key, sb3[key])  # noqa: E731
    n_steps = int(get("n_steps"))
    clip = get("clip_range")
    if isinstance(clip, str):
        raise ConfigError(f"clip_range {clip!r}: the rllib backend takes a number (RLlib has no clip schedule)")
    per_runner = options.envs_for(config.n_envs)
    total_envs = per_runner * max(1, options.runners)
    batch = n_steps * total_envs
    per_learner = -(-batch // max(1, options.learners))
    minibatch = int(get("batch_size"))
    if minibatch > per_learner:
        raise ConfigError(
            f"batch_size {minibatch} exceeds the train batch of a learner ({per_learner} = n_steps {n_steps} x "
            f"{total_envs} envs / {max(1, options.learners)} learners)"
        )
    gamma = _number("gamma", get("gamma"), 0.0, 1.0, low_open=True)
    normalize = bool(hp.get("normalize", True))
    env_config = envs.runner_env_config(config.env_id, config.env_kwargs, normalize, gamma, options.cpus_per_runner)

    ppo = (
        PPOConfig()
        .environment(env=envs.ENV_NAME, env_config=env_config)
        .env_runners(
            num_env_runners=options.runners,
            num_envs_per_env_runner=per_runner,
            num_cpus_per_env_runner=options.cpus_per_runner,
            gym_env_vectorize_mode="vector_entry_point",
            rollout_fragment_length=n_steps,
            batch_mode="truncate_episodes",
            env_to_module_connector=observation_filter if normalize else None,
        )
        .learners(num_learners=options.learners, num_gpus_per_learner=1 if device == "cuda" else 0)
        .training(
            train_batch_size_per_learner=per_learner,
            minibatch_size=minibatch,
            num_epochs=int(get("n_epochs")),
            lr=_learning_rate(get("learning_rate"), config.total_timesteps),
            gamma=gamma,
            lambda_=_number("gae_lambda", get("gae_lambda"), 0.0, 1.0),
            clip_param=_number("clip_range", clip, 0.0, 10.0, low_open=True),
            entropy_coeff=_number("ent_coef", get("ent_coef"), 0.0, 10.0),
            vf_loss_coeff=_number("vf_coef", get("vf_coef"), 0.0, 100.0),
            grad_clip=_number("max_grad_norm", get("max_grad_norm"), 0.0, 1e6, low_open=True),
            grad_clip_by="global_norm",
            use_kl_loss=False,
            kl_coeff=0.0,
            vf_clip_param=math.inf,
        )
        .rl_module(
            rl_module_spec=RLModuleSpec(
                module_class=RecipePPOModule, model_config=model_config(dict(hp.get("policy_kwargs", {})))
            )
        )
        .callbacks(SuccessMetrics)
        .debugging(seed=config.seed)
        .reporting(min_sample_timesteps_per_iteration=0, min_time_s_per_iteration=0)
    )
    return ppo


def deterministic_actions(module, obs: np.ndarray) -> np.ndarray:
    """The mean action of ``module`` for a batch of (already filtered) observations, clipped to [-1, 1]."""
    import torch
    from ray.rllib.core.columns import Columns

    with torch.no_grad():
        out = module.forward_inference({Columns.OBS: torch.as_tensor(np.asarray(obs, dtype=np.float32))})
    inputs = out[Columns.ACTION_DIST_INPUTS].cpu().numpy()
    mean = inputs[:, : inputs.shape[1] // 2]
    return np.clip(mean, -1.0, 1.0).astype(np.float32)
