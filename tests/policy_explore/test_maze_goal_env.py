"""The goal env on a robot maze (PointMaze, continuous actions): specs, random exploration
in the action bounds, SIL replays of stored float actions, and the maze's settings."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.policy_explore import (
    PolicyExploreConfig,
    PolicyExplorer,
    archive_settings,
    make_cells,
    make_goal_env,
    make_one_goal_env,
    make_policy_networks,
)
from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig
from torchrl_goexplore.policy_explore.goals import PolicyArchive
from torchrl_goexplore.policy_explore.sil import step_cells
from torchrl_goexplore.policy_explore.transforms import goal_trajectory
from torchrl_goexplore.tasks import get_task

UMAZE = "PointMaze_UMaze-v3"


def maze_config(**values) -> PolicyExploreConfig:
    values = {"num_envs": 2, "hidden": 16, "ppo": PolicyExplorePPOConfig(rollout_len=32), **values}
    return PolicyExploreConfig.for_task("maze", UMAZE, **values)


@pytest.fixture(scope="module")
def explorer():
    torch.set_num_threads(1)
    trainer = PolicyExplorer(maze_config())
    for _ in range(6):
        trainer.iteration()
    yield trainer
    trainer.close()


def test_goal_envs_pass_check_env_specs():
    config = maze_config()
    archive = PolicyArchive(**archive_settings(config))
    assert archive.action_dim == 2 and archive.frames_per_step == 1
    for role in ("explore", "sil"):
        env = make_one_goal_env(config, archive, role=role)
        check_env_specs(env, seed=0)
        td = env.reset()
        assert td["observation_vector"].dtype == torch.float32
        assert td["observation_vector"].shape == (8,)  # observation 4, position 2, goal 2
        assert td["achieved_goal"].dtype == torch.float64  # what the cells read, as written
        assert td["demo_action"].shape == td["executed_action"].shape == (2,)
        assert td["goal"].shape == (12,)  # 5 rows, 5 columns, 2 "done" slots
    _, _, gru = make_policy_networks(config)
    env = make_goal_env(config, archive, [gru.make_tensordict_primer()], num_sil_envs=1)
    try:
        check_env_specs(env, seed=0)
        assert env.reset()["recurrent_state"].shape == (3, 1, 16)
    finally:
        env.close()


def test_random_exploration_holds_uniform_actions_in_the_bounds():
    config = maze_config(random_explore_prob=1.0, sticky_prob=0.0)
    archive = PolicyArchive(**archive_settings(config))
    env = make_one_goal_env(config, archive, seed=2)
    td = env.reset()
    executed = []
    for _ in range(300):
        assert bool(td["random_explore"])  # exploring from the start, at random
        td["action"] = torch.zeros(2)  # replaced by the random action
        td = env.step(td)["next"]
        executed.append(td["executed_action"].clone())
        if bool(td["done"]):
            td = env.reset()
    actions = torch.stack(executed)
    assert float(actions.abs().max()) <= 1.0 and float(actions.abs().max()) > 0.9
    changes = (actions[1:] != actions[:-1]).any(-1)
    runs = int(changes.sum()) + 1
    assert 300 / 20 < runs < 300 / 5  # held a mean of hold_mean = 10 steps
    # uniform: the held values spread over the whole box
    held = actions[torch.cat([torch.tensor([True]), changes])]
    assert held.min() < -0.5 and held.max() > 0.5


def test_sil_replays_of_float_actions_walk_the_stored_cells(explorer):
    archive, cells = explorer.archive, explorer.cells
    assert archive.action_dim == 2
    env = make_one_goal_env(explorer.config, archive, seed=5, role="sil")
    rng = np.random.default_rng(0)
    replayed = 0
    for _ in range(4):
        td = env.reset()
        goal = env.transform[3].final_goals[0]  # the GoalSelector
        stored = archive.actions(goal)
        expected = step_cells(archive.trajectory(goal)).tolist()
        seen, demo = [int(cells.cells(td["achieved_goal"]))], []
        while True:
            assert bool(td["sil_mask"])
            demo.append(td["demo_action"].clone())
            td["action"] = torch.as_tensor(rng.uniform(-1, 1, 2), dtype=torch.float32)
            td = env.step(td)["next"]
            seen.append(int(cells.cells(td["achieved_goal"])))
            if bool(td["done"]):
                break
        assert torch.equal(torch.stack(demo), torch.tensor(stored, dtype=torch.float32))
        assert torch.equal(td["executed_action"], torch.tensor(stored[-1], dtype=torch.float32))
        assert seen == expected
        replayed += len(stored)
    assert replayed > 0


def test_the_trainer_reports_the_maze_progress(explorer):
    summary = explorer.summary()
    assert summary["cells"] >= 2 and "rooms" not in summary
    assert isinstance(summary["success"], bool) and isinstance(summary["goal_cell_found"], bool)
    assert summary["frames"] == explorer.archive.frames  # one frame a maze step
    assert summary["config"]["hidden"] == 16 and summary["config"]["return_patience"] == 50
    postfix = explorer.postfix(explorer.history[-1])
    assert list(postfix)[:3] == ["cells", "success", "goal_cell_found"]


def test_a_success_counts_as_a_return_to_the_end_of_episode_cell(explorer):
    """A return to the end-of-episode cell that scores the maze's success reached its goal,
    also where the success radius let it end before the goal's cell was entered."""
    batch = explorer.collect()
    nxt = batch["next"]
    # the first env's last step: a return to that cell ending in the success, not exploring
    for key, value in (("done", True), ("terminated", True), ("exploring", False),
                       ("return_attempt", True), ("final_goal", DONE_CELL)):  # fmt: skip
        nxt[key][0, -1] = value
    nxt["done"][1:] = nxt["return_attempt"][1:] = False  # the other rows end nothing
    nxt["done"][0, :-1] = False
    nxt["episode_score"][0, -1] = 1.0
    before = explorer.return_attempts
    explorer._bookkeep(batch)
    assert explorer.return_attempts == before + 1 and explorer.returns[-1] is True
    nxt["episode_score"][0, -1] = 0.0  # the same end without the success: not reached
    explorer._bookkeep(batch)
    assert explorer.returns[-1] is False


def test_the_goal_cell_and_the_terminal_goal():
    task = get_task("maze")
    cells = make_cells("maze", UMAZE)
    goal = task.goal_terminal_cell(maze_config())
    assert {k: int(v) for k, v in cells.decode(goal).items()} == {"row": 1, "col": 1}
    assert goal != DONE_CELL and task.goal_success_score() == 1.0


@pytest.mark.parametrize("seed", [0, 1])
def test_antmaze_goals_are_exploration_cells_and_the_terminal_one_holds_the_goal(seed):
    # 4 m maze cells: the goal cells split them 8 x 8 as exploration does, and the
    # terminal goal is the sub-cell of the seed's goal position, inside the goal's maze cell
    from torchrl_goexplore.envs.maze import MazeEnvFactory

    ant = "AntMaze_UMaze-v5"
    task = get_task("maze")
    cells = make_cells("maze", ant)
    assert cells.split == 8 and cells.one_hot_size == 2 * 5 * 8 + 2
    config = PolicyExploreConfig.for_task("maze", ant, seed=seed)
    goal = task.goal_terminal_cell(config)
    env = MazeEnvFactory(ant, seed=seed)()
    position = env.reset()[0]["desired_goal"]
    env.close()
    assert goal == int(cells.cells(torch.as_tensor(position)[None])[0])
    assert cells.maze_cell(np.array([goal])).tolist() == [[1, 1]]


def test_a_success_from_within_the_goal_cell_ends_the_terminal_goals_trajectory():
    """The maze's goal radius reaches into the cells beside the goal's: the terminal state
    may follow a state in the goal's cell or in another one."""
    archive = PolicyArchive()
    col = lambda v, dtype: torch.tensor([v], dtype=dtype).unsqueeze(-1)  # noqa: E731
    for cells, next_cells in (([0, 1, 1], [1, 1, 2]), ([0, 1, 1, 2], [1, 1, 2, 2])):
        done = col([False] * (len(cells) - 1) + [True], torch.bool)
        archive.update_from_batch(
            TensorDict(
                {
                    "cell": torch.tensor([cells]),
                    "next": {
                        "cell": torch.tensor([next_cells]),
                        "reward": col([0.0] * (len(cells) - 1) + [1.0], torch.float32),
                        "done": done,
                        "terminated": done.clone(),
                    },
                },
                [1, len(cells)],
            )
        )
        trajectory = archive.trajectory(DONE_CELL)
        assert trajectory.cells.tolist() == [0, 1, DONE_CELL]  # the first success, shorter
    to_two = goal_trajectory(archive, DONE_CELL, terminal_goal=2)
    to_one = goal_trajectory(archive, DONE_CELL, terminal_goal=1)
    assert to_two.cells.tolist() == [0, 1, 2] and to_one.cells.tolist() == [0, 1]
    assert to_one.total_actions == to_two.total_actions == trajectory.total_actions


def test_maze_settings_are_checked_by_name():
    maze_config().validate()
    for values, match in [
        (dict(frame_stack=2), "frame_stack applies to Atari tasks only"),
        (dict(widths=(2, 2, 2)), "widths applies to Atari tasks only"),
        (dict(frameskip=1), "frameskip applies to Atari tasks only"),
        (dict(end_on_death=True), "end_on_death applies to Atari tasks only"),
    ]:
        with pytest.raises(ValueError, match=match):
            maze_config(**values).validate()
    with pytest.raises(ValueError, match="cells 'maze' do not fit env_id 'ALE/Pong-v5'"):
        PolicyExploreConfig(cells="maze", env_id="ALE/Pong-v5").validate()
    with pytest.raises(ValueError, match="cells 'montezuma' do not fit env_id 'PointMaze"):
        PolicyExploreConfig(cells="montezuma", env_id=UMAZE).validate()
    with pytest.raises(ValueError, match="cells must be one of"):
        PolicyExploreConfig.for_task("corridor", "corridor")
