"""Restore mid-episode + replay is bit-exact in observations and rewards on MuJoCo tasks,
including those that read quantities MuJoCo derives during a step (Ant: torso position in
its reward, contact forces in its observation and cost; Fetch: body positions)."""

from __future__ import annotations

import gymnasium as gym
import pytest
import torch
from torchrl.envs import GymEnv, TransformedEnv

from torchrl_goexplore.envs import (
    BatchedGymEnv,
    FetchExploreEnvFactory,
    StateRestoreTransform,
    reset_to,
)
from torchrl_goexplore.envs.maze import MazeEnvFactory

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

STEPS_BEFORE, STEPS_AFTER = 15, 60
TASKS = {
    "Hopper-v5": dict(terminate_when_unhealthy=False),
    "Ant-v5": dict(terminate_when_unhealthy=False),  # cfrc_ext in obs and reward
    "HalfCheetah-v5": {},
    "FetchPickAndPlace-v4": {},  # no refresh wrapper: reads stale body positions
    "PointMaze_UMaze-v3": dict(continuing_task=False),  # the agent env inside the maze
    "AntMaze_UMaze-v5": dict(continuing_task=False),
}


def _gym_env(env_id):
    if env_id.startswith(("Fetch", "PointMaze", "AntMaze")):
        import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)
    return TransformedEnv(GymEnv(env_id, **TASKS[env_id]), StateRestoreTransform())


def _actions(env, n, seed):
    spec = env.action_spec
    gen = torch.Generator().manual_seed(seed)
    u = torch.rand((n, *spec.shape), generator=gen, dtype=torch.float64)
    low, high = spec.space.low.double(), spec.space.high.double()
    return (low + u * (high - low)).to(spec.dtype)


def _obs(td):
    keys = [k for k in ("observation", "achieved_goal", "desired_goal") if k in td.keys()]
    return td.select(*keys).clone()


def _replay(env, td, actions):
    obs, rewards = [], []
    for a in actions:
        td = env.step(td.set("action", a))
        obs.append(_obs(td["next"]))
        rewards.append(td["next", "reward"].clone())
        td = env.step_mdp(td)
    return torch.stack(obs), torch.stack(rewards)


def _assert_same(a, b):
    (obs_a, rew_a), (obs_b, rew_b) = a, b
    for key in obs_a.keys():
        assert torch.equal(obs_a[key], obs_b[key]), key
    assert torch.equal(rew_a, rew_b)


@pytest.mark.parametrize("env_id", list(TASKS))
def test_gymenv_restore_and_replay_is_bit_exact(env_id):
    env, other = _gym_env(env_id), _gym_env(env_id)
    env.set_seed(0)
    other.set_seed(1)
    td = env.reset()
    for a in _actions(env, STEPS_BEFORE, seed=2):
        td = env.step_mdp(env.step(td.set("action", a)))
    at_snapshot = _obs(td)
    snap = env.transform.snapshot()
    actions = _actions(env, STEPS_AFTER, seed=3)
    original = _replay(env, td, actions)
    assert not torch.equal(original[0][-1]["observation"], at_snapshot["observation"])

    other.rollout(7, break_when_any_done=False)  # the target has a history of its own
    for target in (other, env):
        restored = reset_to(target, snap)
        for key in at_snapshot.keys():
            assert torch.equal(restored[key], at_snapshot[key]), key
        _assert_same(_replay(target, restored, actions), original)
    env.close()
    other.close()


def _batched_actions(env, n, seed):
    spec = env.action_spec
    gen = torch.Generator().manual_seed(seed)
    u = torch.rand((n, *spec.shape), generator=gen, dtype=torch.float64)
    return (-1 + 2 * u).to(spec.dtype)


@pytest.mark.parametrize(
    "make",
    [
        lambda: gym.make("Ant-v5", terminate_when_unhealthy=False),
        FetchExploreEnvFactory("FetchPickAndPlace-v4", seed=0),
        MazeEnvFactory("PointMaze_Large-v3", seed=0),
    ],
    ids=["ant", "fetch-explore", "pointmaze-explore"],
)
def test_batched_restore_and_replay_is_bit_exact(make):
    env = TransformedEnv(BatchedGymEnv(make, 2, seed=0), StateRestoreTransform())
    td = env.reset()
    for a in _batched_actions(env, STEPS_BEFORE, seed=0):
        td = env.step(td.set("action", a))["next"].exclude("reward")
    snap = env.transform.snapshot()
    # both entries restart from entry 0's state: the second one is restored into an env
    # with another history
    snap[1] = snap[0]
    actions = _batched_actions(env, STEPS_AFTER, seed=1)
    actions[:, 1] = actions[:, 0]
    original = _replay(env, td, actions)
    restored = reset_to(env, snap)
    obs, rewards = _replay(env, restored, actions)
    _assert_same((obs[:, 0], rewards[:, 0]), (original[0][:, 0], original[1][:, 0]))
    _assert_same((obs[:, 1], rewards[:, 1]), (original[0][:, 0], original[1][:, 0]))
    env.close()
