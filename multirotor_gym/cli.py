"""Command line: ``multirotor-gym train | evaluate`` (also scripts/train.py, scripts/evaluate.py)."""

from __future__ import annotations

import argparse
import sys


def _env_overrides(args) -> list[str]:
    out = []
    for key in ("vehicle", "model", "wind"):
        value = getattr(args, key, None)
        if value is not None:
            out.append(f'env_kwargs.{key}="{value}"' if not _is_number(value) else f"env_kwargs.{key}={value}")
    return out


def _is_number(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def train_main(argv: list[str] | None = None) -> int:
    from multirotor_gym.training.config import TrainConfig
    from multirotor_gym.training.train import train

    p = argparse.ArgumentParser(prog="multirotor-gym train", description="Train an SB3 agent on a multirotor_gym task.")
    p.add_argument("--algo", default="PPO", help="PPO, SAC, TD3, A2C, DDPG or an sb3-contrib name")
    p.add_argument("--env", default="multirotor_gym/Hover-v0", help="registered env id")
    p.add_argument("--vehicle", help="preset name or TOML path (env_kwargs.vehicle)")
    p.add_argument("--model", help="model1 | model2 | model3 (env_kwargs.model)")
    p.add_argument("--wind", help="wind speed [m/s] or light | moderate | severe (env_kwargs.wind)")
    p.add_argument("--n-envs", type=int, help="number of envs in the native vector env")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--total-steps", type=int, help="environment steps")
    p.add_argument("--output", help="output folder (default runs/<task>_<algo>_<vehicle>)")
    p.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE",
                   help="override a hyperparameter (TOML value), e.g. --hp learning_rate=1e-4")
    p.add_argument("--config", help="repeat a run from its config.toml (other options override it)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--then-evaluate", type=int, default=0, metavar="EPISODES",
                   help="after training, evaluate the best model on this many seeded episodes")
    args = p.parse_args(argv)

    overrides = list(args.hp) + _env_overrides(args)
    if args.n_envs is not None:
        overrides.append(f"n_envs={args.n_envs}")
    if args.total_steps is not None:
        overrides.append(f"total_timesteps={args.total_steps}")
    if args.config:
        base = TrainConfig.load(args.config)
        from multirotor_gym.training.config import parse_override

        hp = dict(base.hyperparams)
        for text in overrides:
            key, value = parse_override(text)
            if key.startswith("env_kwargs."):
                hp.setdefault("env_kwargs", {})[key.split(".", 1)[1]] = value
            else:
                hp[key] = value
        config = TrainConfig(algo=base.algo, env_id=base.env_id, seed=args.seed, output=args.output or base.output,
                             hyperparams=hp)
    else:
        task = args.env.split("/")[-1].split("-v")[0].lower()
        output = args.output or f"runs/{task}_{args.algo.lower()}_{args.vehicle or 'quad_x'}"
        config = TrainConfig.build(args.algo, args.env, overrides, seed=args.seed, output=output)
    print(f"training {config.algo} on {config.env_id} ({config.n_envs} envs, {config.total_timesteps:,} steps) "
          f"-> {config.output}")
    out = train(config, progress_bar=not args.no_progress)
    print(f"saved to {out}")
    if args.then_evaluate:
        return evaluate_main([str(out), "--episodes", str(args.then_evaluate)])
    return 0


def evaluate_main(argv: list[str] | None = None) -> int:

    from multirotor_gym.training.evaluate import evaluate_policy_fn, format_table
    from multirotor_gym.training.train import load_policy, policy_fn

    p = argparse.ArgumentParser(prog="multirotor-gym evaluate", description="Evaluate a trained run.")
    p.add_argument("run", help="run folder written by train")
    p.add_argument("--episodes", type=int, default=100)
    p.add_argument("--seed", type=int, default=100_000, help="first episode seed (episode i uses seed + i)")
    p.add_argument("--which", choices=["best", "final"], default="best")
    p.add_argument("--vehicle", action="append", help="evaluate under other vehicles (repeatable)")
    p.add_argument("--wind", action="append", help="evaluate under wind (speed or severity; repeatable)")
    p.add_argument("--model", action="append", help="evaluate under other model variants (repeatable)")
    p.add_argument("--video", help="record one episode to this folder (mp4 needs moviepy)")
    p.add_argument("--plot", help="save a plot of one episode to this PNG file")
    p.add_argument("--checkpoints", action="store_true",
                   help="evaluate every checkpoint (as trained): success against training steps, steps to --target")
    p.add_argument("--target", type=float, default=0.95, help="success rate that counts as solved (with --checkpoints)")
    p.add_argument("--curve", help="with --checkpoints: save success against steps to this PNG file")
    args = p.parse_args(argv)
    if args.checkpoints:
        return _evaluate_checkpoints(args)

    model, normalize_obs, config = load_policy(args.run, args.which)

    act = policy_fn(model, normalize_obs)
    base = config.env_kwargs
    settings = [("as trained", dict(base))]
    for v in args.vehicle or []:
        settings.append((f"vehicle={v}", {**base, "vehicle": v}))
    for w in args.wind or []:
        settings.append((f"wind={w}", {**base, "wind": float(w) if _is_number(w) else w}))
    for m in args.model or []:
        settings.append((f"model={m}", {**base, "model": m}))
    rows = []
    for name, kwargs in settings:
        rows.append((name, evaluate_policy_fn(config.env_id, act, args.episodes, args.seed, **kwargs)))
    print(f"{config.algo} on {config.env_id}, {args.episodes} seeded episodes (seeds {args.seed}..)")
    print(format_table(rows))
    if args.plot or args.video:
        _record(config, model, normalize_obs, args)
    return 0


def _evaluate_checkpoints(args) -> int:
    """Success of every checkpoint of a run and the first that reaches ``args.target``."""
    from pathlib import Path

    from multirotor_gym.training.evaluate import evaluate_policy_fn, format_table
    from multirotor_gym.training.train import checkpoints, load_policy, policy_fn

    found = checkpoints(args.run)
    if not found:
        print(f"no checkpoints in {args.run}/checkpoints")
        return 1
    rows, curve = [], []
    for steps, _, _ in found:
        model, normalize_obs, config = load_policy(args.run, steps)
        summary = evaluate_policy_fn(config.env_id, policy_fn(model, normalize_obs), args.episodes, args.seed,
                                     **config.env_kwargs)
        rows.append((f"{steps:,} steps", summary))
        curve.append((steps, summary["success_rate"]))
        print(f"{steps:>12,} steps: {100 * summary['success_rate']:5.1f}% success", flush=True)
    print(f"{config.algo} on {config.env_id}, checkpoints, {args.episodes} seeded episodes each (seeds {args.seed}..)")
    print(format_table(rows))
    solved = next((steps for steps, rate in curve if rate >= args.target), None)
    timing = Path(args.run, "train_time.txt")
    if solved is None:
        print(f"steps to {100 * args.target:.0f} % success: not reached")
    else:
        text = f"steps to {100 * args.target:.0f} % success: {solved:,}"
        if timing.is_file():  # "<seconds> s for <steps> steps"
            seconds, _, _, total, _ = timing.read_text().split()
            text += f" (about {float(seconds) * solved / int(total):.0f} s of this run's training)"
        print(text)
    if args.curve:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot([c[0] / 1e6 for c in curve], [100 * c[1] for c in curve], "o-")
        ax.axhline(100 * args.target, color="grey", ls="--", lw=1)
        ax.set(xlabel="training steps [millions]", ylabel="success [%]", ylim=(-2, 102),
               title=f"{config.algo} {config.env_id.split('/')[-1]} {config.env_kwargs.get('vehicle', 'quad_x')}")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(args.curve, dpi=120)
        print(f"curve saved to {args.curve}")
    return 0


def _record(config, model, normalize_obs, args) -> None:
    import gymnasium as gym
    import numpy as np

    env = gym.make(config.env_id, render_mode="rgb_array" if args.video else None, **config.env_kwargs)
    if args.video:
        env = gym.wrappers.RecordVideo(env, args.video, episode_trigger=lambda i: i == 0, disable_logger=True)
    obs, _ = env.reset(seed=args.seed)
    times, states, actions, rewards, targets = [], [], [], [], []
    done = False
    while not done:
        action, _ = model.predict(normalize_obs(obs[None]), deterministic=True)
        obs, reward, term, trunc, info = env.step(action[0])
        u = env.unwrapped
        times.append(info["time"])
        states.append(u.state)
        actions.append(action[0])
        rewards.append(reward)
        targets.append(u.batch.task.target[0].copy())
        done = term or trunc
    env.close()
    if args.plot:
        from multirotor_gym.rendering import plot_episode

        plot_episode(np.array(times), np.array(states), np.array(actions), np.array(rewards),
                     spec=env.unwrapped.vehicle, targets=np.array(targets), path=args.plot)
        print(f"plot saved to {args.plot}")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    commands = {"train": train_main, "evaluate": evaluate_main}
    if not argv or argv[0] not in commands:
        print("usage: multirotor-gym {train,evaluate} [options]  (-h after a command for its options)")
        return 2
    return commands[argv[0]](argv[1:])


if __name__ == "__main__":
    sys.exit(main())
