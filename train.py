"""Train an agent on a sweeper-env task, then evaluate it beside the tracker and the planner's optimum.

    python train.py                                   # PPO on O-A, hyper-parameters from agents/hyperparams/ppo.yml
    python train.py --algo sac --task O-B --timesteps 500000 --seed 1 --out runs/O-B-sac-1
    python train.py --hyperparams learning_rate:3e-4 n_envs:4 --env-kwargs shaping:0.5
    python train.py --out runs/O-B-1 --resume         # continue a killed run from its last checkpoint
    python train.py --task O-A-B-C-O --trained-agent agents/pretrained/O-A-B-C-O.zip --env-kwargs route_hint:True
                                                      # fine-tune a trained model (the shipped tour's options)

Hyper-parameters are read in RL Baselines3 Zoo's format (one section per registered environment id, in
``agents/hyperparams/ALGO.yml``); train.py's own settings (the behaviour-cloning warm start) come from
``agents/train.yml``. A run directory holds the model (model.zip, best_model.zip), the reward
normalisation (vecnormalize.pkl), checkpoints, TensorBoard logs (tb/), the periodic evaluations (eval/),
evaluation.json and the plots.

Nothing is lost to a stop. SIGINT (Ctrl-C) or SIGTERM during training stops it at the next step and saves
the model, the normalisation and a checkpoint at that step (the periodic evaluations are on disk already),
then exits with 130 or 143; a second signal stops at once. Every file is written whole or not at all.
``--resume`` continues from the newest checkpoint that loads, falling back past a damaged one, appends to
the evaluation history, and refuses a command line that disagrees with the run's config.json unless
``--allow-mismatch``. A run that fails before training starts leaves no run directory behind.
"""

from agents.training import cli, main, parse_args  # noqa: F401  (the command's body lives in the agents package)
from agents.runs import SIGNAL_EXIT, SignalStop  # noqa: F401

if __name__ == "__main__":
    cli()
