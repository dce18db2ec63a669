"""Replay consistency and RESTOREDEMO on real ALE and Fetch envs."""

import numpy as np
import pytest

from torchrl_goexplore.data import (
    ArchiveTrajectory,
    DemoReplayError,
    discounted_returns,
    extract_atari_demo,
    extract_robotics_demos,
    replay_demonstration,
    restore_demo,
)
from torchrl_goexplore.envs import AtariExploreEnvFactory, FetchExploreEnvFactory
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.tasks.montezuma import MontezumaCells

MR = "ALE/MontezumaRevenge-v5"


@pytest.fixture(scope="module")
def mr_archive():
    collector = GoExploreCollector(
        AtariExploreEnvFactory(MR),
        cell_repr=MontezumaCells(),
        frames_per_batch=1000,
        steps=50,
        total_frames=20_000,
    )
    for _ in collector:
        pass
    collector.close()
    return collector.archive


def test_discounted_returns_hand_computed():
    r = np.array([1.0, 0.0, 2.0])
    assert discounted_returns(r, 0.9).tolist() == pytest.approx([1 + 0.81 * 2, 0.9 * 2, 2.0])
    with pytest.raises(ValueError, match="gamma"):
        discounted_returns(r, 1.5)


def test_atari_demo_replays_and_restores_bit_for_bit(mr_archive):
    trajectory = extract_atari_demo(mr_archive)
    every = max(1, min(20, len(trajectory)))
    env_fn = AtariExploreEnvFactory(MR, obs_type="rgb")
    demo = replay_demonstration(env_fn, trajectory, gamma=0.99, snapshot_every=every)
    n = len(trajectory)
    assert demo.batch_size[0] == n
    assert float(demo["score"][-1]) == trajectory.score
    assert demo["observation"].shape[1:] == (210, 160, 3)
    assert np.allclose(
        demo["returns"].reshape(-1).numpy(),
        discounted_returns(demo["reward"].reshape(-1).numpy(), 0.99),
    )
    env = env_fn()
    env.reset(seed=0)
    rng = np.random.default_rng(1)
    for i in rng.integers(0, n, size=min(25, n)):
        obs = restore_demo(env, demo, int(i))
        assert np.array_equal(obs, demo["observation"][int(i)].numpy())
    with pytest.raises(IndexError):
        restore_demo(env, demo, n)


def test_demo_that_does_not_replay_is_an_error(mr_archive):
    trajectory = extract_atari_demo(mr_archive)
    wrong = ArchiveTrajectory(trajectory.actions, trajectory.rewards, trajectory.score + 1)
    with pytest.raises(DemoReplayError, match="differs"):
        replay_demonstration(
            AtariExploreEnvFactory(MR), wrong, snapshot_every=max(1, min(20, len(wrong)))
        )


def test_until_score_cuts_at_first_step_reaching_it():
    actions = np.zeros(30, dtype=np.int64)
    trajectory = ArchiveTrajectory(actions, np.zeros(30), 0.0)
    with pytest.raises(DemoReplayError, match="never reaches"):
        replay_demonstration(
            AtariExploreEnvFactory(MR), trajectory, snapshot_every=10, until_score=100
        )


def test_fetch_demos_replay_to_success_and_restore(fetch_success_archive):
    env_fn = FetchExploreEnvFactory(seed=0)
    trajectories = extract_robotics_demos(fetch_success_archive, count=3)
    assert len(trajectories) == 3
    for traj in trajectories:
        demo = replay_demonstration(env_fn, traj, gamma=0.99, snapshot_every=5)
        assert float(demo["score"][-1]) == 1.0 and bool(demo["done"][-1])
        env = env_fn()
        env.reset()
        for i in range(len(traj)):
            obs = restore_demo(env, demo, i)
            assert np.array_equal(obs["observation"], demo["observation"][i].numpy())
