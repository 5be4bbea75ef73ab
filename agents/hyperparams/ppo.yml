# PPO hyper-parameters in RL Baselines3 Zoo's format: one flat section per registered environment id.
# The ids carry the training configuration (sweeper_env registers them with the speed limiter on), so
# `python -m rl_zoo3.train --algo ppo --env sweeper_env/SweeperOA-v0 --gym-packages sweeper_env
# --conf-file agents/hyperparams/ppo.yml` trains what train.py trains (without its imitation warm start,
# which is train.py's own setting in agents/train.yml).
sweeper_env/SweeperOA-v0: &default
  n_timesteps: 300000
  n_envs: 8
  policy: MlpPolicy
  normalize: "dict(norm_obs=False, norm_reward=True)"
  n_steps: 512
  batch_size: 256
  n_epochs: 10
  gamma: 0.999
  gae_lambda: 0.95
  learning_rate: 1.0e-4
  clip_range: 0.2
  ent_coef: 0.0
  policy_kwargs: "dict(net_arch=[64, 64])"
sweeper_env/SweeperOB-v0:
  <<: *default
  n_timesteps: 1000000
sweeper_env/SweeperOC-v0:
  <<: *default
  n_timesteps: 1000000
# After cloning, small steps (and a KL target) keep PPO from undoing the clone, as it did on the tour.
sweeper_env/SweeperTour-v0:
  <<: *default
  n_timesteps: 2000000
  learning_rate: 3.0e-5
  target_kl: 0.02
sweeper_env/SweeperRandom-v0:
  <<: *default
  n_timesteps: 1000000
  n_envs: 16
  learning_rate: 3.0e-5
  target_kl: 0.02
  policy_kwargs: "dict(net_arch=[256, 256])"
# A new scene every episode: the generalist's settings (fine-tuning random.zip is the shipped recipe:
# docs/results/scenes.md).
sweeper_env/SweeperScenes-v0: &scenes
  <<: *default
  n_timesteps: 1000000
  n_envs: 16
  learning_rate: 3.0e-5
  target_kl: 0.02
  policy_kwargs: "dict(net_arch=[256, 256])"
sweeper_env/SweeperScenesDense-v0: *scenes
# moving obstacles: the generalist's settings, fine-tuned from random.zip (docs/results/moving.md)
sweeper_env/SweeperMoving-v0: *scenes
