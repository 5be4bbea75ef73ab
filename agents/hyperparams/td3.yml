# TD3 hyper-parameters in RL Baselines3 Zoo's format, one section per registered environment id.
# Untuned starting points (the RL Zoo's continuous-control defaults); the published results are PPO's.
sweeper_env/SweeperOA-v0: &default
  n_timesteps: 300000
  n_envs: 1
  policy: MlpPolicy
  learning_rate: 1.0e-3
  buffer_size: 300000
  batch_size: 256
  learning_starts: 5000
  gamma: 0.999
  train_freq: 1
  gradient_steps: 1
  noise_type: normal
  noise_std: 0.1
  policy_kwargs: "dict(net_arch=[64, 64])"
sweeper_env/SweeperOB-v0:
  <<: *default
  n_timesteps: 1000000
sweeper_env/SweeperOC-v0:
  <<: *default
  n_timesteps: 1000000
sweeper_env/SweeperTour-v0:
  <<: *default
  n_timesteps: 2000000
sweeper_env/SweeperRandom-v0:
  <<: *default
  n_timesteps: 2000000
sweeper_env/SweeperScenes-v0:
  <<: *default
  n_timesteps: 2000000
sweeper_env/SweeperScenesDense-v0:
  <<: *default
  n_timesteps: 2000000
sweeper_env/SweeperMoving-v0:
  <<: *default
  n_timesteps: 2000000
