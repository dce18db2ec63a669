"""SIL actors: replays of archive trajectories toward their cells, feeding PPOSILLoss's SIL term."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torchrl.envs.utils import check_env_specs

from torchrl_goexplore.policy_explore import PolicyExploreConfig, make_one_goal_env
from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig
from torchrl_goexplore.policy_explore.goals import CellTrajectory, PolicyArchive
from torchrl_goexplore.policy_explore.sil import (
    TrajectoryReplay,
    draw_sil_goal,
    sil_returns,
    step_cells,
)
from torchrl_goexplore.policy_explore.trainer import PolicyExplorer

TINY = dict(
    num_envs=2,
    num_sil_envs=1,
    hidden=8,
    widths=(2, 2, 2),
    ppo=PolicyExplorePPOConfig(rollout_len=32),
)


@pytest.fixture(scope="module")
def explorer():
    trainer = PolicyExplorer(PolicyExploreConfig(**TINY))
    for _ in range(3):
        trainer.iteration()
    yield trainer
    trainer.close()


def test_a_sil_replay_walks_the_stored_cells_of_its_goal(explorer):
    """The archive keeps the executed (sticky) actions: replayed in the deterministic
    emulator they go through the stored cells, to the goal."""
    archive, cells = explorer.archive, explorer.cells
    env = make_one_goal_env(explorer.config, archive, seed=5, role="sil")
    rng = np.random.default_rng(0)
    checked = 0
    for _ in range(4):
        td = env.reset()
        goal = env.transform[3].final_goals[0]  # the GoalSelector
        expected = step_cells(archive.trajectory(goal)).tolist()
        actions = archive.actions(goal).tolist()
        seen, demo = [int(cells.cells(td["ram"]))], []
        while True:
            demo.append(int(td["demo_action"]))
            assert bool(td["sil_mask"])
            td["action"] = torch.tensor(int(rng.integers(18)))  # replaced by the replay
            td = env.step(td)["next"]
            seen.append(int(cells.cells(td["ram"])))
            if bool(td["done"]):
                break
        assert demo == actions and seen == expected
        assert bool(td["truncated"]) and not bool(td["sil_mask"])
        checked += len(actions)
    assert checked > 0


def test_sil_rows_feed_the_sil_term_and_not_the_archive(explorer):
    stats = explorer.iteration()
    assert stats["sil_replayed"] > 0 and "loss_sil_policy" in stats
    frames = explorer.archive.frames
    assert frames == explorer.frames  # SIL steps count no frames
    assert explorer.summary()["sil_steps"] == 4 * 32


def test_no_sil_has_no_sil_actors():
    trainer = PolicyExplorer(
        PolicyExploreConfig(**{**TINY, "ppo": PolicyExplorePPOConfig(rollout_len=32, sil_coef=0.0)})
    )
    try:
        assert trainer.env.batch_size[0] == 2
    finally:
        trainer.close()


def test_sil_env_specs_and_sil_goal_draw():
    archive = PolicyArchive(action_key=("next", "executed_action"))
    env = make_one_goal_env(PolicyExploreConfig(), archive, role="sil")
    check_env_specs(env, seed=0)
    assert draw_sil_goal(archive, 0, np.random.default_rng(0)) is None
    with pytest.raises(ValueError, match="role"):
        make_one_goal_env(PolicyExploreConfig(), archive, role="teacher")
    with pytest.raises(ValueError, match="action_key"):
        TrajectoryReplay(env.transform[3], env.transform[4], PolicyArchive())


def test_sil_returns_follow_the_soft_trajectory_rewards():
    traj = CellTrajectory.from_step_cells([0, 0, 1, 2, 2, 3])
    returns = sil_returns(
        step_cells(traj), traj, window=10, sub_goal_reward=1.0, final_reward=3.0, gamma=1.0
    )
    assert returns.tolist() == [5.0, 5.0, 4.0, 3.0, 3.0]  # 1 + 1 + 3 ahead of the start
    final_only = CellTrajectory(np.array([3]), np.array([0]))
    returns = sil_returns(
        step_cells(traj), final_only, window=10, sub_goal_reward=1.0, final_reward=3.0, gamma=0.5
    )
    assert returns.tolist() == [0.1875, 0.375, 0.75, 1.5, 3.0]
