"""BatchedGymEnv: specs, seeding, done handling, partial resets."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from torchrl.data import Bounded, Categorical, Unbounded

from torchrl_goexplore.envs import AtariExploreEnvFactory, BatchedGymEnv, FetchExploreEnvFactory


def _cartpole():
    return gym.make("CartPole-v1")


def test_specs_cartpole():
    env = BatchedGymEnv(_cartpole, 3)
    assert env.batch_size == (3,)
    assert isinstance(env.observation_spec["observation"], Unbounded)  # infinite bounds
    assert env.observation_spec["observation"].shape == (3, 4)
    assert isinstance(env.action_spec, Categorical)
    assert env.action_spec.space.n == 2 and env.action_spec.shape == (3,)
    assert env.reward_spec.shape == (3, 1)
    assert env.full_done_spec["done"].shape == (3, 1)
    assert len(env.sim_envs) == 3


def test_specs_atari_bounded_uint8():
    env = BatchedGymEnv(AtariExploreEnvFactory("ALE/Pong-v5"), 2)
    spec = env.observation_spec["observation"]
    assert isinstance(spec, Bounded)
    assert spec.dtype == torch.uint8 and spec.shape == (2, 128)
    assert env.action_spec.space.n == 6


def test_specs_fetch_dict_observation_and_box_action():
    env = BatchedGymEnv(FetchExploreEnvFactory("FetchPickAndPlace-v4"), 2)
    assert set(env.observation_spec.keys()) == {"observation", "achieved_goal", "desired_goal"}
    assert env.observation_spec["observation"].shape == (2, 25)
    assert env.observation_spec["desired_goal"].dtype == torch.float64
    assert isinstance(env.action_spec, Bounded)
    assert env.action_spec.shape == (2, 4)
    assert torch.equal(env.action_spec.space.low, -torch.ones(2, 4))
    td = env.reset()
    assert td["desired_goal"].shape == (2, 3)


def test_observation_key():
    env = BatchedGymEnv(_cartpole, 2, observation_key="state")
    assert "state" in env.reset().keys()


def test_invalid_num_envs():
    with pytest.raises(ValueError, match="num_envs"):
        BatchedGymEnv(_cartpole, 0)


def test_unsupported_action_space():
    def make():
        env = gym.make("CartPole-v1")
        env.action_space = gym.spaces.MultiBinary(3)
        return env

    with pytest.raises(TypeError, match="action space"):
        BatchedGymEnv(make, 2)


def test_seeded_reset_is_reproducible_and_per_env():
    a = BatchedGymEnv(_cartpole, 3, seed=5).reset()["observation"]
    b = BatchedGymEnv(_cartpole, 3, seed=5).reset()["observation"]
    assert torch.equal(a, b)
    # sub-env i is seeded with seed + i
    expected = np.stack([_cartpole().reset(seed=5 + i)[0] for i in range(3)])
    np.testing.assert_array_equal(a.numpy(), expected)
    assert not torch.equal(a[0], a[1])


def test_one_seed_per_env():
    obs = BatchedGymEnv(_cartpole, 2, seed=[9, 2]).reset()["observation"]
    expected = np.stack([_cartpole().reset(seed=s)[0] for s in (9, 2)])
    np.testing.assert_array_equal(obs.numpy(), expected)
    with pytest.raises(ValueError, match="seed gives 3 seeds for 2 envs"):
        BatchedGymEnv(_cartpole, 2, seed=[1, 2, 3])


def test_step_matches_individual_envs():
    env = BatchedGymEnv(_cartpole, 2, seed=0)
    refs = [_cartpole() for _ in range(2)]
    for i, r in enumerate(refs):
        r.reset(seed=i)
    td = env.reset()
    for t in range(5):
        td["action"] = torch.tensor([t % 2, (t + 1) % 2])
        out = env.step(td)["next"]
        for i, r in enumerate(refs):
            obs, rew, *_ = r.step(int(td["action"][i]))
            np.testing.assert_array_equal(out["observation"][i].numpy(), obs)
            assert out["reward"][i, 0] == rew
        td = out.exclude("reward")


def test_done_envs_are_frozen_until_reset():
    env = BatchedGymEnv(_cartpole, 2, seed=0)
    td = env.reset()
    # always push left: env 0 falls within a few dozen steps; env 1 is balanced
    done_at = None
    for t in range(200):
        td = td.clone()
        td["action"] = torch.tensor([0, t % 2])
        out = env.step(td)["next"]
        if out["done"][0, 0] and done_at is None:
            done_at = t
            frozen = out["observation"][0].clone()
        elif done_at is not None:
            assert out["done"][0, 0] and out["terminated"][0, 0]
            assert out["reward"][0, 0] == 0.0
            assert torch.equal(out["observation"][0], frozen)
        td = out.exclude("reward")
        if done_at is not None and t > done_at + 3:
            break
    assert done_at is not None
    assert not out["done"][1, 0]
    assert env.done_mask[0] and not env.done_mask[1]
    # a partial reset of env 0 clears done and leaves env 1 as it was
    obs1 = out["observation"][1].clone()
    inp = out.exclude("reward").clone()
    inp["_reset"] = torch.tensor([[True], [False]])
    after = env.reset(inp)
    assert not after["done"].any()
    assert not env.done_mask.any()
    assert torch.equal(after["observation"][1], obs1)
    assert not torch.equal(after["observation"][0], frozen)


def test_write_observation_clears_done():
    env = BatchedGymEnv(_cartpole, 2, seed=0)
    td = env.reset()
    for _ in range(100):  # always pushing left ends both episodes
        td["action"] = torch.tensor([0, 0])
        td = env.step(td)["next"].exclude("reward")
        if env.done_mask.all():
            break
    assert env.done_mask.all()
    # what a restore does: put the simulator in a new state, then write its observation
    obs, _ = env.sim_envs[1].reset(seed=7)
    env.write_observation(1, obs)
    assert env.done_mask.tolist() == [True, False]
    td["action"] = torch.tensor([0, 0])
    out = env.step(td)["next"]
    assert out["done"][0, 0] and not out["done"][1, 0]
    assert out["reward"][0, 0] == 0.0 and out["reward"][1, 0] == 1.0
    ref = _cartpole()
    ref.reset(seed=7)
    np.testing.assert_array_equal(out["observation"][1].numpy(), ref.step(0)[0])


def test_rand_step_and_rollout():
    env = BatchedGymEnv(_cartpole, 3, seed=0)
    env.set_seed(0)
    data = env.rollout(10, break_when_any_done=False)
    assert data.batch_size == (3, 10)
    assert data["next", "reward"].shape == (3, 10, 1)
