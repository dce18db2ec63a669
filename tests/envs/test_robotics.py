"""Fetch factory: fixed goal, success reward and termination."""

from __future__ import annotations

import numpy as np
import pytest

from torchrl_goexplore.envs import FetchExploreEnvFactory, FetchSuccessWrapper, is_robotics


def test_is_robotics():
    assert is_robotics("FetchPickAndPlace-v4")
    assert not is_robotics("ALE/Pong-v5")


def test_invalid_env_id():
    with pytest.raises(ValueError, match="Fetch task"):
        FetchExploreEnvFactory("ALE/Pong-v5")()


def test_reset_ignores_seed_goal_is_fixed():
    env = FetchExploreEnvFactory("FetchPickAndPlace-v4", seed=3)()
    assert isinstance(env, FetchSuccessWrapper)
    a, _ = env.reset(seed=0)
    b, _ = env.reset(seed=123)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    other, _ = FetchExploreEnvFactory("FetchPickAndPlace-v4", seed=4)().reset()
    assert not np.array_equal(a["desired_goal"], other["desired_goal"])


def test_success_reward_and_termination():
    env = FetchExploreEnvFactory("FetchPickAndPlace-v4", seed=0)()
    obs, _ = env.reset()
    _, reward, terminated, truncated, info = env.step(np.zeros(4))
    assert (reward, terminated, truncated) == (0.0, False, False)
    # move the goal onto the object: the next step is a success
    env.unwrapped.goal = obs["achieved_goal"].copy()
    _, reward, terminated, _, info = env.step(np.zeros(4))
    assert reward == 1.0 and terminated and info["is_success"] > 0.5


def test_time_limit():
    env = FetchExploreEnvFactory("FetchReach-v4", max_episode_steps=5)()
    env.reset()
    truncs = [env.step(np.zeros(4))[3] for _ in range(5)]
    assert truncs == [False] * 4 + [True]
