"""The maze task: position cells on the maze's grid, their neighbours, and exploration,
demonstrations and robustification run end to end on PointMaze."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.cells.packed import NO_NEIGHBOUR
from torchrl_goexplore.cli import main
from torchrl_goexplore.envs.maze import MazeEnvFactory
from torchrl_goexplore.tasks import MazeCells, TaskError, get_task

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

LARGE = "PointMaze_Large-v3"


@pytest.fixture(scope="module")
def large():
    env = MazeEnvFactory(LARGE)()
    yield env.unwrapped.maze
    env.close()


@pytest.mark.parametrize("split", [1, 2, 3])
def test_cells_follow_the_maze_cells(large, split):
    cells = MazeCells(large.maze_map, large.maze_size_scaling, split)
    rng = np.random.default_rng(0)
    free = [(r, c) for r, row in enumerate(large.maze_map) for c, v in enumerate(row) if v != 1]
    rowcol = np.array([free[i] for i in rng.integers(len(free), size=200)])
    xy = np.stack([large.cell_rowcol_to_xy(rc) for rc in rowcol])
    xy += rng.uniform(-0.49, 0.49, xy.shape) * large.maze_size_scaling
    keys = cells.cells(torch.from_numpy(xy)).numpy()
    np.testing.assert_array_equal(cells.maze_cell(keys), rowcol)
    # every position of a key lies within half a cell of the key's centre
    assert np.abs(cells.centre(keys) - xy).max() <= 0.5 * large.maze_size_scaling / split
    assert cells.one_hot(keys).shape == (200, (9 + 12) * split + 2)


def test_neighbours_stop_at_walls(large):
    cells = MazeCells(large.maze_map)
    start = cells.encode({"row": 7, "col": 1})  # bottom-left: wall left, below and above
    left, right, below, above = cells.neighbours(np.array([start]))[0]
    assert (left, below, above) == (NO_NEIGHBOUR,) * 3
    assert {k: int(v) for k, v in cells.decode(right).items()} == {"row": 7, "col": 2}
    assert (cells.neighbours(np.array([DONE_CELL])) == NO_NEIGHBOUR).all()
    fine = MazeCells(large.maze_map, split=2)
    key = fine.encode({"row": 14, "col": 2})  # inside the start cell, its upper-left quarter
    _, right, _, above = fine.neighbours(np.array([key]))[0]
    assert above == NO_NEIGHBOUR  # the cell above the start is a wall
    assert fine.maze_cell(right).tolist() == [7, 1]


def test_bad_settings_name_the_parameter(large):
    with pytest.raises(ValueError, match="split must be >= 1"):
        MazeCells(large.maze_map, split=0)
    with pytest.raises(ValueError, match="exceeds 256"):
        MazeCells(large.maze_map, split=30)
    with pytest.raises(TaskError, match="needs a maze env"):
        get_task("maze").check_env("FetchPickAndPlace-v4")
    with pytest.raises(TaskError, match="layouts with a route"):
        get_task("maze").check_env("PointMaze_Open-v3")


def _check_minari_replays(root, dataset_id, monkeypatch):
    """The Minari export's recovered env (the fixed route included) replays the episode."""
    minari = pytest.importorskip("minari")
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    dataset = minari.load_dataset(dataset_id)
    env = dataset.recover_environment()
    episode = next(iter(dataset.iterate_episodes()))
    obs, _ = env.reset()
    np.testing.assert_array_equal(obs["achieved_goal"], episode.observations["achieved_goal"][0])
    for action, expected in zip(episode.actions, episode.observations["achieved_goal"][1:]):
        obs, reward, terminated, *_ = env.step(action)
        np.testing.assert_array_equal(obs["achieved_goal"], expected)
    assert terminated and reward == 1.0


def test_explore_finds_the_goal_then_demos_and_robustify(tmp_path, monkeypatch):
    run, demos, rob = tmp_path / "explore", tmp_path / "demos", tmp_path / "rob"
    argv = ["explore", "--env", "PointMaze_UMaze-v3", "--cells", "maze", "--seed", "0"]
    assert main([*argv, "--frames", "20000", "--out", str(run), "--stop-score", "1"]) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["success"] and summary["success_found_at_steps"] <= 20000
    assert (run / "archive.png").stat().st_size > 0
    config = json.loads((run / "run.json").read_text())
    assert config["max_episode_steps"] == 300  # the env's limit, stored for what follows
    argv = ["demos", "--archive", str(run), "--out", str(demos), "--count", "1"]
    assert main([*argv, "--minari", "goexplore/umaze-test-v0"]) == 0
    report = json.loads((demos / "report.json").read_text())
    assert report["demos"][0]["score"] == 1.0
    _check_minari_replays(demos / "minari", "goexplore/umaze-test-v0", monkeypatch)
    argv = ["robustify", "--demos", str(demos), "--out", str(rob), "--frames", "64"]
    assert main([*argv, "--num-envs", "2", "--sil-envs", "1", "--rollout-len", "16"]) == 0
    trained = json.loads((rob / "summary.json").read_text())
    assert trained["task"]["task"] == "maze" and trained["task"]["max_episode_steps"] == 300
    assert len(trained["task"]["obs_loc"]) == 4 + 2 + 2  # the measured preset standardises
    # the SIL returns stored with the demonstrations use the discount the run trains with
    assert report["gamma"] == trained["config"]["ppo"]["gamma"] == 0.999
