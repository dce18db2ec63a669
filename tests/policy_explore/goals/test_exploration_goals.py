"""GETEXPLORATIONGOAL: unknown neighbour (0.1), any neighbour (0.25), else the archive."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.policy_explore.goals import ExplorationGoal, choose_exploration_goal
from torchrl_goexplore.tasks.montezuma import MontezumaCells


def _line(keys: np.ndarray) -> np.ndarray:
    """Neighbours on a line of cells: left and right, nothing below or above."""
    none = np.full_like(keys, -2)
    return np.stack([keys - 1, keys + 1, none, none], axis=1)


class _Archive:
    """The archive interface of the goals, with weights chosen by hand."""

    def __init__(self, cells, weights):
        self.cells = np.asarray(cells, dtype=np.int64)
        self._weights = np.asarray(weights, dtype=np.float64)

    def selection_weights(self):
        return self._weights

    def __contains__(self, cell):
        return int(cell) in self.cells.tolist()


def _draws(n, **kwargs):
    rng = np.random.default_rng(0)
    archive = kwargs.pop("archive", _Archive([10, 50, 60], [1.0, 0.0, 3.0]))
    reached = kwargs.pop("reached", set())
    cell = kwargs.pop("cell", 10)
    return np.array(
        [choose_exploration_goal(cell, _line, archive, reached, rng, **kwargs) for _ in range(n)]
    )


def test_unknown_neighbour_first():
    # 11 is in the archive, 9 is not: only 9 is unknown
    archive = _Archive([10, 11], [1.0, 1.0])
    goals = _draws(50, archive=archive, unknown_prob=1.0)
    assert set(goals.tolist()) == {9}


def test_reached_cells_are_known():
    archive = _Archive([10], [1.0])
    goals = _draws(50, archive=archive, reached={9}, unknown_prob=1.0)
    assert set(goals.tolist()) == {11}


def test_unknown_probability_is_one_tenth():
    archive = _Archive([10, 11], [1.0, 0.0])  # the archive draw always gives 10
    goals = _draws(10_000, archive=archive, neighbour_prob=0.0)
    assert set(goals.tolist()) == {9, 10}
    assert abs((goals == 9).mean() - 0.1) < 0.015


def test_any_neighbour_with_one_quarter():
    # no unknown neighbour: 9 and 11 known; archive weight only on 60
    archive = _Archive([9, 10, 11, 60], [0.0, 0.0, 0.0, 1.0])
    goals = _draws(10_000, archive=archive)
    assert set(goals.tolist()) == {9, 11, 60}
    assert abs(np.isin(goals, [9, 11]).mean() - 0.25) < 0.02
    assert abs((goals == 9).mean() - 0.125) < 0.015


def test_failed_unknown_draw_falls_to_any_neighbour():
    archive = _Archive([10, 11, 60], [0.0, 0.0, 1.0])  # 9 unknown
    goals = _draws(10_000, archive=archive)
    # 9: 0.1 + 0.9 * 0.25 / 2; 11: 0.9 * 0.25 / 2; 60: 0.9 * 0.75
    assert abs((goals == 9).mean() - 0.2125) < 0.02
    assert abs((goals == 11).mean() - 0.1125) < 0.015
    assert abs((goals == 60).mean() - 0.675) < 0.02


def test_archive_draw_by_selection_weight():
    goals = _draws(8_000, unknown_prob=0.0, neighbour_prob=0.0)
    assert set(goals.tolist()) == {10, 60}  # 50 has weight 0
    assert abs((goals == 60).mean() - 0.75) < 0.02


def test_no_neighbours_draws_from_the_archive():
    def nowhere(keys):
        return np.full((len(keys), 4), -2)

    rng = np.random.default_rng(1)
    archive = _Archive([10, 60], [0.0, 1.0])
    assert choose_exploration_goal(10, nowhere, archive, set(), rng, unknown_prob=1.0) == 60


def test_real_archive_and_montezuma_neighbours():
    cells = MontezumaCells()
    ram = np.zeros((1, 128), dtype=np.uint8)
    ram[0, 3], ram[0, 42], ram[0, 43] = 1, 77, 200
    start = int(cells.cells(torch.from_numpy(ram))[0])
    archive = Archive(fields_fn=cells.decode)
    archive.add_start(start, b"s")
    rng = np.random.default_rng(0)
    goals = {
        choose_exploration_goal(start, cells.neighbours, archive, {start}, rng, unknown_prob=1.0)
        for _ in range(100)
    }
    assert goals == set(cells.neighbours(np.array([start]))[0].tolist())


def test_seeded_draws_repeat():
    assert _draws(200).tolist() == _draws(200).tolist()


def test_bad_input():
    archive = _Archive([10], [1.0])
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="unknown_prob"):
        choose_exploration_goal(10, _line, archive, set(), rng, unknown_prob=1.5)
    with pytest.raises(ValueError, match="neighbour_prob"):
        choose_exploration_goal(10, _line, archive, set(), rng, neighbour_prob=-0.1)
    with pytest.raises(ValueError, match=r"\[1, 4\]"):
        choose_exploration_goal(10, lambda k: k, archive, set(), rng)
    empty = _Archive([10], [0.0])
    with pytest.raises(RuntimeError, match="no selectable cell"):
        choose_exploration_goal(10, _line, empty, {9, 11}, rng, neighbour_prob=0.0)


# -- ExplorationGoal ---------------------------------------------------------------------
def _goal(horizon=100, seed=0):
    archive = _Archive([10, 60], [0.0, 1.0])
    return ExplorationGoal(_line, archive, np.random.default_rng(seed), horizon=horizon)


def test_new_goal_when_reached():
    goal = _goal()
    first = goal.start(10, {10})
    assert goal.goal == first
    for _ in range(5):
        assert goal.step(first + 1000, {10}) is False
    assert goal.steps == 5 and goal.goal == first
    assert goal.step(first, {10}) is True
    assert goal.steps == 0


def test_new_goal_after_horizon_steps():
    goal = _goal(horizon=4)
    first = goal.start(10, {10})
    far = first + 1000
    for _ in range(3):
        goal.step(far, {10})
    assert goal.steps == 3 and goal.goal == first
    goal.step(far, {10})  # the 4th step: a new goal, drawn from the cell reached
    assert goal.steps == 0
    assert goal.goal in {far - 1, far + 1, 60}


def test_exploration_goal_bad_input():
    archive = _Archive([10], [1.0])
    with pytest.raises(ValueError, match="horizon"):
        ExplorationGoal(_line, archive, np.random.default_rng(0), horizon=0)
    with pytest.raises(TypeError, match="Generator"):
        ExplorationGoal(_line, archive, 0)
    with pytest.raises(RuntimeError, match="before start"):
        ExplorationGoal(_line, archive, np.random.default_rng(0)).step(10, set())
