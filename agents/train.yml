# train.py's own settings per environment id, beside the Zoo-format hyper-parameters in hyperparams/.
# imitation: behaviour cloning of the tracker before RL (episodes: 0 turns it off); it applies to every
# algorithm (PPO's Gaussian mean, SAC's and TD3's squashed action are fitted to the tracker's actions).
sweeper_env/SweeperOA-v0: &default
  imitation:
    episodes: 40
    noise: 0.15
    epochs: 300
    margin: 1.0
    log_std: -1.6
sweeper_env/SweeperOB-v0: *default
sweeper_env/SweeperOC-v0: *default
sweeper_env/SweeperTour-v0:
  imitation:
    episodes: 40
    noise: 0.15
    epochs: 300
    margin: 1.0
    log_std: -1.6
    dagger_rounds: 2
    dagger_episodes: 20
    dagger_epochs: 100
# The generalist: many drawn queries, and DAgger rounds in which the cloned policy drives; the tracker
# re-plans from wherever the policy drifts to (replan: distance in units), so its labels there are optimal.
sweeper_env/SweeperRandom-v0: &generalist
  imitation:
    episodes: 1000
    noise: 0.15
    epochs: 40
    margin: 1.0
    log_std: -1.6
    replan: 1.0
    dagger_rounds: 3
    dagger_episodes: 400
    dagger_epochs: 20
# drawn scenes: the generalist's cloning and DAgger, its queries drawn on the scenes themselves
sweeper_env/SweeperScenes-v0: *generalist
sweeper_env/SweeperScenesDense-v0: *generalist
# moving obstacles: fine-tuning the CUMCM generalist (random.zip) is the recipe (docs/results/moving.md);
# cloning, where asked for, clones the static tracker
sweeper_env/SweeperMoving-v0: *generalist
