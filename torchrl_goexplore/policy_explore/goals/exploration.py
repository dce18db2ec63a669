"""GETEXPLORATIONGOAL: the goals of policy exploration after the final goal (Algorithm 3).

Once a returning episode reaches its final goal it may explore with the policy, which then
needs goals of its own. The candidates are the 4 grid neighbours of the last cell reached
(the domain cells know the grid:
:meth:`~torchrl_goexplore.tasks.montezuma.MontezumaCells.neighbours`,
:meth:`~torchrl_goexplore.tasks.pitfall.PitfallCells.neighbours`). The choice, in order:

1. when a neighbour is unknown (not in the archive and not reached in this episode), one of
   the unknown neighbours, uniformly, with probability ``unknown_prob`` (0.1);
2. otherwise (no unknown neighbour, or that draw failed) any neighbour, uniformly, with
   probability ``neighbour_prob`` (0.25);
3. otherwise an archive cell drawn by its selection weight.

:class:`ExplorationGoal` holds the goal of one episode and draws a new one when the goal is
reached or after ``horizon`` (100) steps without reaching it.
"""

from __future__ import annotations

from collections.abc import Callable, Container
from typing import Protocol

import numpy as np

__all__ = ["ExplorationGoal", "GoalArchive", "choose_exploration_goal"]

#: A neighbour function: cell keys ``[N]`` -> neighbour keys ``[N, 4]``, negative where none.
Neighbours = Callable[[np.ndarray], np.ndarray]


class GoalArchive(Protocol):
    """What exploration goals read from an archive (an
    :class:`~torchrl_goexplore.archive.Archive` has it all)."""

    @property
    def cells(self) -> np.ndarray:
        """The key of every row."""

    def selection_weights(self) -> np.ndarray:
        """The unnormalised selection weight of every row."""

    def __contains__(self, cell: int) -> bool:
        """Whether ``cell`` is a row."""


def choose_exploration_goal(
    cell: int,
    neighbours: Neighbours,
    archive: GoalArchive,
    reached: Container[int],
    rng: np.random.Generator,
    *,
    unknown_prob: float = 0.1,
    neighbour_prob: float = 0.25,
) -> int:
    """Draws one exploration goal for an agent that last reached ``cell``.

    Args:
        cell: the last cell reached.
        neighbours: the grid neighbours of cells (negative keys: no neighbour there).
        archive: the archive (known cells and selection weights).
        reached: the cells reached in this episode (also known).
        rng: the random generator of the draws.
        unknown_prob: probability of an unknown neighbour, when there is one.
        neighbour_prob: probability of any neighbour otherwise.

    Returns:
        The goal's cell key.

    Raises:
        ValueError: a probability outside ``[0, 1]``, or a neighbour function that does not
            return ``[1, 4]`` keys.
        RuntimeError: the archive has to be drawn from and has no selectable cell.

    Examples:
        >>> from torchrl_goexplore.archive import Archive
        >>> archive = Archive()
        >>> _ = archive.add_start(10, b"s")
        >>> line = lambda keys: np.stack([keys - 1, keys + 1, keys * 0 - 1, keys * 0 - 1], 1)
        >>> rng = np.random.default_rng(0)
        >>> goals = [choose_exploration_goal(10, line, archive, {11}, rng) for _ in range(400)]
        >>> sorted(set(goals))  # 9: unknown; 11: reached; 10: the archive's only cell
        [9, 10, 11]
    """
    for name, p in (("unknown_prob", unknown_prob), ("neighbour_prob", neighbour_prob)):
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"{name} must be in [0, 1], got {p}")
    around = np.asarray(neighbours(np.array([cell], dtype=np.int64)))
    if around.shape != (1, 4):
        raise ValueError(f"neighbours must map keys [1] to keys [1, 4], got shape {around.shape}")
    around = around[0][around[0] >= 0]
    unknown = [int(c) for c in around if int(c) not in archive and int(c) not in reached]
    if unknown and rng.random() < unknown_prob:
        return unknown[int(rng.integers(len(unknown)))]
    if len(around) and rng.random() < neighbour_prob:
        return int(around[int(rng.integers(len(around)))])
    weights = np.asarray(archive.selection_weights(), dtype=np.float64)
    total = weights.sum()
    if not total > 0:
        raise RuntimeError("no selectable cell in the archive to draw an exploration goal from")
    return int(archive.cells[rng.choice(len(weights), p=weights / total)])


class ExplorationGoal:
    """The exploration goal of one episode: redrawn when reached or after ``horizon`` steps.

    Args:
        neighbours: the grid neighbours of cells (see :func:`choose_exploration_goal`).
        archive: the archive the goals are drawn from.
        rng: the random generator of the draws (seed it for reproducible goals).
        horizon: steps without reaching the goal before a new one is drawn.
        unknown_prob, neighbour_prob: see :func:`choose_exploration_goal`.

    Examples:
        >>> from torchrl_goexplore.archive import Archive
        >>> archive = Archive()
        >>> _ = archive.add_start(10, b"s")
        >>> line = lambda keys: np.stack([keys - 1, keys + 1, keys * 0 - 1, keys * 0 - 1], 1)
        >>> goal = ExplorationGoal(line, archive, np.random.default_rng(0), horizon=3)
        >>> first = goal.start(10, reached={10})
        >>> goal.step(first, reached={10, first})  # reached: a new goal is drawn
        True
        >>> goal.steps, [goal.step(12, reached={10, 12}) for _ in range(3)], goal.steps
        (0, [False, False, False], 0)
    """

    def __init__(
        self,
        neighbours: Neighbours,
        archive: GoalArchive,
        rng: np.random.Generator,
        *,
        horizon: int = 100,
        unknown_prob: float = 0.1,
        neighbour_prob: float = 0.25,
    ) -> None:
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1 step, got {horizon}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        self.neighbours, self.archive, self.rng = neighbours, archive, rng
        self.horizon = int(horizon)
        self.unknown_prob, self.neighbour_prob = unknown_prob, neighbour_prob
        self.goal: int | None = None
        self.steps = 0

    def _draw(self, cell: int, reached: Container[int]) -> int:
        self.goal = choose_exploration_goal(
            cell,
            self.neighbours,
            self.archive,
            reached,
            self.rng,
            unknown_prob=self.unknown_prob,
            neighbour_prob=self.neighbour_prob,
        )
        self.steps = 0
        return self.goal

    def start(self, cell: int, reached: Container[int]) -> int:
        """Draws the first goal from ``cell`` (where exploration starts) and returns it."""
        return self._draw(int(cell), reached)

    def step(self, cell: int, reached: Container[int]) -> bool:
        """Counts a step that ended in ``cell``; returns whether it reached the goal.

        A new goal (from ``cell``) is drawn when the goal is reached or when ``horizon``
        steps passed without reaching it.
        """
        if self.goal is None:
            raise RuntimeError("ExplorationGoal.step before start: call start(cell, reached)")
        self.steps += 1
        hit = int(cell) == self.goal
        if hit or self.steps >= self.horizon:
            self._draw(int(cell), reached)
        return hit
