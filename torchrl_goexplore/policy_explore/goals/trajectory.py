"""Cell trajectories and GETNEXTGOAL, the soft-trajectory rule of Supplementary Algorithm 3.

A returning episode of policy-based Go-Explore follows the stored trajectory of its final
goal cell as a list of sub-goals: the distinct consecutive cells of that trajectory
(:class:`CellTrajectory`). :class:`SoftTrajectoryTracker` keeps an index ``i`` into it; at
each step it looks for the current cell among entries ``i .. i + window - 1``, furthest
first, so an agent that skips sub-goals or takes a shortcut is not held to the stored path.
On a match at entry ``i + k`` the index moves to ``i + k + 1`` and a sub-goal is reached;
the next sub-goal is entry ``i`` (the last cell once the index is past the end). Reaching the
final cell ends the return, wherever it happens (Algorithm 3, line 30).
"""

from __future__ import annotations

import enum
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["CellTrajectory", "GoalEvent", "SoftTrajectoryTracker"]


@dataclass(frozen=True, eq=False)
class CellTrajectory:
    """A stored trajectory as distinct consecutive cells and the actions spent in each.

    Entry ``k`` is a run of equal consecutive cells; ``actions[k]`` counts the actions
    taken from its states, so ``actions[:k].sum()`` is the number of actions the stored
    trajectory took before it first entered entry ``k``. The last entry is the final goal;
    its count is the actions taken in it after arriving (usually 0).

    Args:
        cells: cell keys, ``int64 [N]``, ``N >= 1``, no two consecutive entries equal.
        actions: actions spent in each entry, ``int64 [N]``, each ``>= 0``.

    Raises:
        ValueError: empty or mismatched arrays, negative counts, repeated consecutive cells.

    Examples:
        >>> traj = CellTrajectory.from_step_cells([5, 5, 6, 6, 6, 5, 9])
        >>> traj.cells.tolist(), traj.actions.tolist()
        ([5, 6, 5, 9], [2, 3, 1, 0])
        >>> traj.final_cell, traj.total_actions, traj.actions_before(2)
        (9, 6, 5)
    """

    cells: np.ndarray
    actions: np.ndarray
    _starts: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        cells = np.asarray(self.cells)
        actions = np.asarray(self.actions)
        if cells.ndim != 1 or len(cells) == 0:
            raise ValueError(f"cells must be a non-empty 1-D array, got shape {cells.shape}")
        if not np.issubdtype(cells.dtype, np.integer):
            raise ValueError(f"cells must hold integer cell keys, got dtype {cells.dtype}")
        if actions.shape != cells.shape or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(
                f"actions must be integers of the shape of cells {cells.shape}, "
                f"got {actions.dtype} {actions.shape}"
            )
        if (actions < 0).any():
            raise ValueError(f"actions must be >= 0, got {actions.tolist()}")
        repeated = np.flatnonzero(cells[1:] == cells[:-1])
        if len(repeated):
            raise ValueError(
                f"consecutive entries must be distinct cells; entries {int(repeated[0])} and "
                f"{int(repeated[0]) + 1} are both {int(cells[repeated[0]])} "
                "(build it with CellTrajectory.from_step_cells)"
            )
        cells = cells.astype(np.int64)
        actions = actions.astype(np.int64)
        cells.flags.writeable = False
        actions.flags.writeable = False
        starts = np.concatenate([[0], np.cumsum(actions)]).astype(np.int64)
        starts.flags.writeable = False
        object.__setattr__(self, "cells", cells)
        object.__setattr__(self, "actions", actions)
        object.__setattr__(self, "_starts", starts)

    @classmethod
    def from_step_cells(cls, step_cells: Sequence[int] | np.ndarray) -> CellTrajectory:
        """Builds the trajectory from the cell of every state of an episode.

        Args:
            step_cells: the cell of each state ``s_0, s_1, ..., s_T`` (the start state first;
                what replaying an archive trajectory through a cell representation yields):
                ``T`` actions, ``T + 1`` cells.

        Returns:
            The runs of equal consecutive cells; the actions of a run are its states with an
            action taken from them (all but ``s_T``).
        """
        steps = np.asarray(step_cells)
        if steps.ndim != 1 or len(steps) == 0:
            raise ValueError(
                f"step_cells must be a non-empty 1-D sequence of cell keys, got shape {steps.shape}"
            )
        if not np.issubdtype(steps.dtype, np.integer):
            raise ValueError(f"step_cells must hold integer cell keys, got dtype {steps.dtype}")
        starts = np.concatenate([[0], np.flatnonzero(steps[1:] != steps[:-1]) + 1])
        ends = np.append(starts[1:], len(steps) - 1)
        return cls(cells=steps[starts], actions=ends - starts)

    def __len__(self) -> int:
        return len(self.cells)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CellTrajectory):
            return NotImplemented
        return np.array_equal(self.cells, other.cells) and np.array_equal(
            self.actions, other.actions
        )

    def __hash__(self) -> int:
        return hash((self.cells.tobytes(), self.actions.tobytes()))

    @property
    def final_cell(self) -> int:
        """The final goal: the last entry."""
        return int(self.cells[-1])

    @property
    def total_actions(self) -> int:
        """Actions of the whole stored trajectory."""
        return int(self._starts[-1])

    def actions_before(self, index: int) -> int:
        """Actions the stored trajectory took before it first entered entry ``index``
        (``0 <= index <= len(self)``; ``len(self)`` gives :attr:`total_actions`)."""
        if not 0 <= index <= len(self):
            raise IndexError(f"index must be in 0..{len(self)}, got {index}")
        return int(self._starts[index])


class GoalEvent(enum.IntEnum):
    """What a step did to the return: nothing, a sub-goal reached, or the final goal."""

    NONE = 0
    SUB_GOAL = 1
    FINAL = 2


class SoftTrajectoryTracker:
    """GETNEXTGOAL: follows a :class:`CellTrajectory` with a window of ``window`` entries.

    Besides the current sub-goal it keeps the two last entries reached, from which it gives
    the stored trajectory's pace: :attr:`previous_segment_actions` (``D`` of UPDATEENTROPY
    while returning) and :attr:`segment_actions` (the stored segment of the no-progress rule).

    Args:
        trajectory: the stored trajectory to the final goal.
        window: how many entries, from the current sub-goal on, count as reached.

    Examples:
        >>> traj = CellTrajectory.from_step_cells([0, 0, 1, 1, 2, 3, 3, 4])
        >>> tracker = SoftTrajectoryTracker(traj, window=2)
        >>> tracker.reset(0)  # the start cell is entry 0: the first sub-goal is entry 1
        <GoalEvent.NONE: 0>
        >>> tracker.goal
        1
        >>> tracker.step(2)  # entry 2, inside the window [1, 2]: skips entry 1
        <GoalEvent.SUB_GOAL: 1>
        >>> tracker.goal, tracker.index
        (3, 3)
        >>> tracker.step(9), tracker.step(4)  # off the path, then the final cell
        (<GoalEvent.NONE: 0>, <GoalEvent.FINAL: 2>)
        >>> tracker.finished
        True
    """

    def __init__(self, trajectory: CellTrajectory, window: int = 10) -> None:
        if not isinstance(trajectory, CellTrajectory):
            raise TypeError(f"trajectory must be a CellTrajectory, got {type(trajectory).__name__}")
        if window < 1:
            raise ValueError(f"window must be >= 1 entry, got {window}")
        self.trajectory = trajectory
        self.window = int(window)
        self.index = 0
        self.last_reached = -1
        self.previous_reached = -1
        self.finished = False

    @property
    def goal(self) -> int:
        """The current sub-goal: entry :attr:`index`, the final cell once past the end."""
        return int(self.trajectory.cells[min(self.index, len(self.trajectory) - 1)])

    @property
    def previous_segment_actions(self) -> int:
        """``D`` of UPDATEENTROPY while returning: the actions the stored trajectory spent
        between the two last entries reached. Before two entries are reached (only the
        start, or nothing) there is no such segment, and the upcoming one stands for it:
        :attr:`segment_actions`."""
        if self.previous_reached < 0:
            return self.segment_actions
        before = self.trajectory.actions_before
        return before(self.last_reached) - before(self.previous_reached)

    @property
    def segment_actions(self) -> int:
        """The stored segment the agent is on: the actions the stored trajectory spent from
        the last entry reached (its start when none is) to the current sub-goal."""
        target = min(self.index, len(self.trajectory) - 1)
        before = self.trajectory.actions_before
        return before(target) - before(max(self.last_reached, 0))

    def reset(self, cell: int) -> GoalEvent:
        """Starts a return from a state in ``cell``.

        The start counts as reached like any step (a start inside the window moves the
        index) but pays nothing: no action led there. Returns :attr:`GoalEvent.FINAL` when
        the start is the final goal, :attr:`GoalEvent.NONE` otherwise.
        """
        self.index, self.last_reached, self.previous_reached = 0, -1, -1
        self.finished = False
        event = self.step(cell)
        return GoalEvent.FINAL if event == GoalEvent.FINAL else GoalEvent.NONE

    def step(self, cell: int) -> GoalEvent:
        """Looks for ``cell`` in the window and moves the index past a match.

        Returns:
            :attr:`GoalEvent.FINAL` when ``cell`` is the final goal (from then on every
            step returns :attr:`GoalEvent.NONE`), :attr:`GoalEvent.SUB_GOAL` on a match in
            the window, :attr:`GoalEvent.NONE` otherwise.
        """
        if self.finished:
            return GoalEvent.NONE
        cells = self.trajectory.cells
        cell = int(cell)
        if cell == self.trajectory.final_cell:
            self._reach(len(cells) - 1)
            self.finished = True
            return GoalEvent.FINAL
        window = cells[self.index : self.index + self.window]
        hits = np.flatnonzero(window == cell)
        if len(hits) == 0:
            return GoalEvent.NONE
        self._reach(self.index + int(hits[-1]))
        return GoalEvent.SUB_GOAL

    def _reach(self, entry: int) -> None:
        self.previous_reached, self.last_reached = self.last_reached, entry
        self.index = entry + 1
