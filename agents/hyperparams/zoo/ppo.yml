# rl-zoo hyperparameters, generated from agents/hyperparams/ppo.toml by multirotor_gym.training.zoo:
# do not edit; edit the TOML and run `python -m multirotor_gym.training.zoo`. Use with
# python -m rl_zoo3.train --algo ppo --env ID --gym-packages multirotor_gym --conf-file THIS_FILE
# and the options above the table (docs/rl-zoo.md).

# multirotor_gym/Hover-v0: --eval-freq 1000000 --eval-episodes 64 --n-eval-envs 64
multirotor_gym/Hover-v0:
  n_timesteps: 20000000
  policy: MlpPolicy
  n_envs: 256
  normalize: true
  n_steps: 64
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  learning_rate: 0.0003
  policy_kwargs: dict(net_arch=[128, 128], log_std_init=-2.5)
  env_kwargs:
    observation_frame: heading
    error_integral: 10.0
    error_integral_radius: 0.5
    action: rotor_speed
    randomize: 0.2
    obs_noise:
    - 0.0
    - 0.01
    wind: light
    reward_weights:
      heading_precision: 1.0
      smoothness: 0.3
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  vec_env_wrapper:
  - multirotor_gym.training.zoo.native_vec_env:
      env_kwargs:
        observation_frame: heading
        error_integral: 10.0
        error_integral_radius: 0.5
        action: rotor_speed
        randomize: 0.2
        obs_noise:
        - 0.0
        - 0.01
        wind: light
        reward_weights:
          heading_precision: 1.0
          smoothness: 0.3

# multirotor_gym/WindHover-v0: --eval-freq 1000000 --eval-episodes 64 --n-eval-envs 64
multirotor_gym/WindHover-v0:
  n_timesteps: 17000000
  policy: MlpPolicy
  n_envs: 256
  normalize: true
  n_steps: 64
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  learning_rate: 0.0003
  policy_kwargs: dict(net_arch=[128, 128], log_std_init=-2.5)
  env_kwargs:
    observation_frame: heading
    error_integral: 2.0
    action: rotor_speed
    randomize: 0.2
    obs_noise:
    - 0.0
    - 0.01
  vec_env_wrapper:
  - multirotor_gym.training.zoo.native_vec_env:
      env_kwargs:
        observation_frame: heading
        error_integral: 2.0
        action: rotor_speed
        randomize: 0.2
        obs_noise:
        - 0.0
        - 0.01

# multirotor_gym/Waypoint-v0: --eval-freq 1000000 --eval-episodes 64 --n-eval-envs 64
multirotor_gym/Waypoint-v0:
  n_timesteps: 40000000
  policy: MlpPolicy
  n_envs: 256
  normalize: true
  n_steps: 64
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  learning_rate: 0.0003
  policy_kwargs: dict(net_arch=[128, 128], log_std_init=-2.5)
  env_kwargs:
    observation_frame: heading
    action: rotor_speed
    randomize: 0.2
    obs_noise:
    - 0.0
    - 0.01
    wind: light
    reward_weights:
      heading: 0.5
      heading_precision: 0.3
      progress: -30.0
      course: -3.0
      guidance: 0.3
  vec_env_wrapper:
  - multirotor_gym.training.zoo.native_vec_env:
      env_kwargs:
        observation_frame: heading
        action: rotor_speed
        randomize: 0.2
        obs_noise:
        - 0.0
        - 0.01
        wind: light
        reward_weights:
          heading: 0.5
          heading_precision: 0.3
          progress: -30.0
          course: -3.0
          guidance: 0.3

# multirotor_gym/Trajectory-v0: --eval-freq 1000000 --eval-episodes 64 --n-eval-envs 64
multirotor_gym/Trajectory-v0:
  n_timesteps: 20000000
  policy: MlpPolicy
  n_envs: 256
  normalize: true
  n_steps: 64
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  learning_rate: 0.0003
  policy_kwargs: dict(net_arch=[128, 128], log_std_init=-2.5)
  env_kwargs:
    observation_frame: heading
    error_integral: 10.0
    error_integral_radius: 0.5
    action: rotor_speed
    randomize: 0.2
    obs_noise:
    - 0.0
    - 0.01
    wind: light
    reward_weights:
      heading: 0.5
      heading_precision: 0.3
  vec_env_wrapper:
  - multirotor_gym.training.zoo.native_vec_env:
      env_kwargs:
        observation_frame: heading
        error_integral: 10.0
        error_integral_radius: 0.5
        action: rotor_speed
        randomize: 0.2
        obs_noise:
        - 0.0
        - 0.01
        wind: light
        reward_weights:
          heading: 0.5
          heading_precision: 0.3

# multirotor_gym/ForwardFlight-v0: --eval-freq 1000000 --eval-episodes 64 --n-eval-envs 64
multirotor_gym/ForwardFlight-v0:
  n_timesteps: 30000000
  policy: MlpPolicy
  n_envs: 256
  normalize: true
  n_steps: 64
  batch_size: 1024
  n_epochs: 5
  gamma: 0.99
  learning_rate: 0.0003
  policy_kwargs: dict(net_arch=[64, 64], log_std_init=-2.5)
  env_kwargs:
    observation_frame: heading
    error_integral: 2.0
    error_integral_radius: 0.5
    action: rotor_speed
    randomize: 0.2
    obs_noise:
    - 0.0
    - 0.01
    reward_weights:
      heading_precision: 0.3
  vec_env_wrapper:
  - multirotor_gym.training.zoo.native_vec_env:
      env_kwargs:
        observation_frame: heading
        error_integral: 2.0
        error_integral_radius: 0.5
        action: rotor_speed
        randomize: 0.2
        obs_noise:
        - 0.0
        - 0.01
        reward_weights:
          heading_precision: 0.3
