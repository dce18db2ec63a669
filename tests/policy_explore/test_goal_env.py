"""The goal env on Montezuma's Revenge and Pitfall: specs, death, sticky actions, config."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from torchrl_goexplore.modules.goal_policy import make_goal_conditioned_actor_critic
from torchrl_goexplore.policy_explore import (
    PolicyExploreConfig,
    make_cells,
    make_goal_env,
    make_one_goal_env,
)
from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig
from torchrl_goexplore.policy_explore.goals import PolicyArchive


def test_batched_goal_env_passes_check_env_specs_with_the_network_primer():
    config = PolicyExploreConfig(num_envs=2)
    cells = make_cells("montezuma")
    _, _, gru = make_goal_conditioned_actor_critic(
        18, cells.one_hot_size, widths=(4, 4, 4), hidden=8
    )
    env = make_goal_env(config, PolicyArchive(), [gru.make_tensordict_primer()])
    try:
        check_env_specs(env, seed=0)
        td = env.reset()
        assert td["pixels"].shape == (2, 12, 105, 80)  # 4 stacked RGB frames
        assert td["goal"].shape == (2, 81) and td["entropy_temperature"].shape == (2, 1)
        assert td["recurrent_state"].shape == (2, 1, 8)
    finally:
        env.close()


def test_montezuma_ends_at_the_first_death_and_pitfall_does_not():
    env = make_one_goal_env(PolicyExploreConfig(), PolicyArchive(), seed=1)
    td = env.reset()
    ale = env.base_env._env.unwrapped.ale
    lives = ale.lives()
    rng = np.random.default_rng(0)
    for _ in range(3000):
        td["action"] = torch.tensor(int(rng.integers(18)))
        td = env.step(td)["next"]
        if bool(td["done"]):
            break
    assert bool(td["terminated"]) and ale.lives() == lives - 1
    assert not PolicyExploreConfig(cells="pitfall", env_id="ALE/Pitfall-v5").resolved_end_on_death()


def test_sticky_actions_repeat_the_executed_action_a_quarter_of_the_time():
    env = make_one_goal_env(PolicyExploreConfig(end_on_death=False), PolicyArchive(), seed=3)
    td = env.reset()
    repeats, steps, previous = 0, 0, None
    for t in range(400):
        action = t % 2 + 2  # alternate two actions: a sticky step executes the other one
        td["action"] = torch.tensor(action)
        td = env.step(td)["next"]
        executed = int(td["executed_action"])
        if previous is not None and not bool(td["random_explore"]):
            repeats += executed == previous and executed != action
            steps += 1
        previous = executed
        if bool(td["done"]):
            td = env.reset()
            previous = None
    assert 0.15 < repeats / steps < 0.35


def test_cells_and_config_errors_name_the_parameter():
    with pytest.raises(ValueError, match="cells must be one of"):
        make_cells("corridor")
    with pytest.raises(ValueError, match="Pitfall"):
        make_cells("pitfall", "ALE/MontezumaRevenge-v5")
    with pytest.raises(ValueError, match="random_explore_prob"):
        PolicyExploreConfig(random_explore_prob=1.5).validate()
    with pytest.raises(ValueError, match="env_id"):
        PolicyExploreConfig(env_id="CartPole-v1").validate()
    with pytest.raises(ValueError, match="minibatches"):
        PolicyExploreConfig(num_envs=2, ppo=PolicyExplorePPOConfig(minibatches=4)).validate()
