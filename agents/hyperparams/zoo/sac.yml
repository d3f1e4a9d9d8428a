# rl-zoo hyperparameters, generated from agents/hyperparams/sac.toml by multirotor_gym.training.zoo:
# do not edit; edit the TOML and run `python -m multirotor_gym.training.zoo`. Use with
# python -m rl_zoo3.train --algo sac --env ID --gym-packages multirotor_gym --conf-file THIS_FILE
# and the options above the table (docs/rl-zoo.md).

# multirotor_gym/Hover-v0: --eval-freq 200000 --eval-episodes 16 --n-eval-envs 16
multirotor_gym/Hover-v0:
  n_timesteps: 2000000
  policy: MlpPolicy
  n_envs: 16
  normalize: true
  learning_rate: 0.001
  buffer_size: 1000000
  learning_starts: 10000
  batch_size: 256
  gamma: 0.99
  train_freq: 1
  gradient_steps: 2
  policy_kwargs: dict(net_arch=[64, 64])
  vec_env_wrapper:
  - multirotor_gym.training.zoo.native_vec_env:
      env_kwargs: {}
