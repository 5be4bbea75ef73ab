# PPO hyper-parameters in the RL Zoo's layout, keyed by environment id and then by task.
# env_kwargs go to gymnasium.make; the rest to stable_baselines3.PPO (n_timesteps and n_envs to train.py).
sweeper_env/Sweeper-v0:
  default: &default
    n_timesteps: 300000
    n_envs: 8
    policy: MlpPolicy
    n_steps: 512
    batch_size: 256
    n_epochs: 10
    gamma: 0.999
    gae_lambda: 0.95
    learning_rate: 1.0e-4
    clip_range: 0.2
    ent_coef: 0.0
    policy_kwargs: "dict(net_arch=[64, 64])"
    normalize_reward: true
    # behaviour cloning of the tracker before PPO (episodes: 0 turns it off)
    imitation:
      episodes: 40
      noise: 0.15
      epochs: 300
      margin: 1.0
      log_std: -1.6
    env_kwargs:
      optimal_time: fastest
      # firmware-style clamp to the rollover limit: exploration noise on curvature then slows the robot
      # instead of rolling it over (without it PPO learned to drive at 4.5 everywhere: time ratio 1.13)
      speed_limiter: true
  O-A:
    <<: *default
  O-B:
    <<: *default
    n_timesteps: 1000000
  O-C:
    <<: *default
    n_timesteps: 1000000
  O-A-B-C-O:
    <<: *default
    n_timesteps: 2000000
