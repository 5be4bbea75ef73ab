"""Other RL libraries on the env as shipped (the ``clients`` extra): Tianshou's high-level PPO trains by id,
TorchRL's ``GymEnv(id, num_envs=4)`` collects and trains, and a ``GymWrapper`` over the native vector env
collects rollouts. These are the batching libraries that refuse infos whose keys or types change between
steps, so they check the info schema from outside."""

import numpy as np
import pytest

import sweeper_env  # noqa: F401  (registers the ids)
from sweeper_env.env.core import info_keys
from sweeper_env.env.episode import NO_VALUE

# a spawned worker process imports the module named before the colon, so the ids are registered there too
SPAWN_SAFE_ID = "sweeper_env:sweeper_env/SweeperOA-v0"


def test_tianshou_high_level_ppo_trains_by_id():
    pytest.importorskip("tianshou")
    import torch
    from tianshou.highlevel.config import OnPolicyTrainingConfig
    from tianshou.highlevel.env import EnvFactoryRegistered, VectorEnvType
    from tianshou.highlevel.experiment import ExperimentConfig, PPOExperimentBuilder

    torch.set_num_threads(1)
    factory = EnvFactoryRegistered(task="sweeper_env/SweeperOA-v0", venv_type=VectorEnvType.DUMMY)
    experiment = PPOExperimentBuilder(
        factory,
        ExperimentConfig(seed=0, device="cpu", watch=False, persistence_enabled=False, log_file_enabled=False),
        OnPolicyTrainingConfig(max_epochs=1, epoch_num_steps=512, num_training_envs=2, num_test_envs=1,
                               test_step_num_episodes=1, collection_step_num_env_steps=256, batch_size=64),
    ).build()
    result = experiment.run()
    stats = result.trainer_result
    # a real run: it collected the epoch's steps (episodes of the strict task end on their own), updated the
    # policy and tested it, with no NaN or ragged info in Tianshou's buffer
    assert stats.train_step >= 512 and stats.update_step >= 1 and stats.train_episode >= 1
    assert np.isfinite(stats.best_reward)


def _torchrl_info_keys(td) -> set:
    return {k for k in td.keys() if isinstance(k, str)} - {"observation", "action", "done", "terminated", "truncated",
                                                           "reward", "next", "final", "state_value"}


def test_torchrl_gymenv_with_four_envs_collects_and_trains():
    pytest.importorskip("torchrl")
    import torch
    from tensordict.nn import NormalParamExtractor, TensorDictModule
    from torchrl.envs import GymEnv
    from torchrl.modules import ProbabilisticActor, TanhNormal
    from torchrl.objectives import ClipPPOLoss

    torch.set_num_threads(1)
    torch.manual_seed(0)
    env = GymEnv(SPAWN_SAFE_ID, num_envs=4)
    try:
        env.set_seed(0)
        net = torch.nn.Sequential(torch.nn.Linear(env.observation_spec["observation"].shape[-1], 32),
                                  torch.nn.Tanh(), torch.nn.Linear(32, 4), NormalParamExtractor())
        actor = ProbabilisticActor(TensorDictModule(net, ["observation"], ["loc", "scale"]), in_keys=["loc", "scale"],
                                   spec=env.action_spec, distribution_class=TanhNormal, return_log_prob=True)
        critic = TensorDictModule(torch.nn.Linear(env.observation_spec["observation"].shape[-1], 1),
                                  ["observation"], ["state_value"])
        loss = ClipPPOLoss(actor, critic)
        optimiser = torch.optim.Adam(loss.parameters(), lr=1e-3)
        before = [p.detach().clone() for p in actor.parameters()]
        for _ in range(2):  # collect 4 x 40 steps, then one PPO update on them
            with torch.no_grad():
                batch = env.rollout(40, actor, break_when_any_done=False)
                loss.value_estimator(batch, params=loss.critic_network_params, target_params=loss.target_critic_network_params)
            out = loss(batch.reshape(-1))
            total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
            assert torch.isfinite(total)
            optimiser.zero_grad()
            total.backward()
            optimiser.step()
        assert batch.batch_size == torch.Size([4, 40])
        assert any(not torch.equal(a, b) for a, b in zip(before, actor.parameters()))
        # every info key, at every step, with the documented sentinel where a figure does not exist yet
        assert _torchrl_info_keys(batch["next"]) == set(info_keys())
        ratio, success = batch["next", "time_ratio"], batch["next", "is_success"]
        assert torch.all((ratio == NO_VALUE) | success)
    finally:
        env.close()


def test_torchrl_gymwrapper_over_the_native_vector_env_collects_rollouts():
    pytest.importorskip("torchrl")
    import gymnasium as gym
    import torch
    from torchrl.envs import GymWrapper
    from torchrl.envs.utils import check_env_specs

    # TorchRL takes SAME_STEP or DISABLED autoreset; Gymnasium passes a vector entry point's arguments only
    # as keyword arguments of make_vec (not vector_kwargs)
    venv = gym.make_vec("sweeper_env/SweeperRandom-v0", num_envs=4, vectorization_mode="vector_entry_point",
                        autoreset_mode="SameStep")
    env = GymWrapper(venv)
    try:
        check_env_specs(env, seed=0)
        rollout = env.rollout(120, break_when_any_done=False)
        assert rollout.batch_size == torch.Size([4, 120])
        done = rollout["next", "done"].squeeze(-1)
        assert done.any(), "no episode ended in 120 random steps: the rollout proves nothing about autoreset"
        assert _torchrl_info_keys(rollout["next"]) == set(info_keys())
        # after an episode's end the next step starts a fresh one (SAME_STEP: the step's obs is the new start)
        cause = rollout["next", "cause"]
        assert set(cause[done].tolist()) <= {1, 2, 3, 4, 5} and (cause[~done] == 0).all()
    finally:
        env.close()
