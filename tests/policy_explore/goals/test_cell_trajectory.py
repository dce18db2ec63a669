"""CellTrajectory and the soft-trajectory rule (GETNEXTGOAL) on hand-built trajectories."""

from __future__ import annotations

import numpy as np
import pytest

from torchrl_goexplore.policy_explore.goals import CellTrajectory, GoalEvent, SoftTrajectoryTracker


def _line(n: int) -> CellTrajectory:
    """Cells 0 .. n-1, one action each (none in the last)."""
    return CellTrajectory(np.arange(n), np.append(np.ones(n - 1, dtype=np.int64), 0))


# -- CellTrajectory ----------------------------------------------------------------------
def test_from_step_cells_runs_and_actions():
    traj = CellTrajectory.from_step_cells([4, 4, 4, 7, 7, 4, 9, 9])
    assert traj.cells.tolist() == [4, 7, 4, 9]
    # actions taken from each run's states; the final state s_T takes none
    assert traj.actions.tolist() == [3, 2, 1, 1]
    assert traj.total_actions == 7 and len(traj) == 4 and traj.final_cell == 9
    assert [traj.actions_before(k) for k in range(5)] == [0, 3, 5, 6, 7]


def test_from_step_cells_single_state():
    traj = CellTrajectory.from_step_cells(np.array([3]))
    assert traj.cells.tolist() == [3] and traj.actions.tolist() == [0]
    assert traj.total_actions == 0


def test_equality():
    a = CellTrajectory.from_step_cells([1, 1, 2])
    assert a == CellTrajectory(np.array([1, 2]), np.array([2, 0]))
    assert a != CellTrajectory.from_step_cells([1, 2])
    assert a != [1, 2]
    assert len({a, CellTrajectory.from_step_cells([1, 1, 2])}) == 1


def test_trajectory_is_read_only():
    traj = CellTrajectory.from_step_cells([1, 2])
    with pytest.raises(ValueError):
        traj.cells[0] = 5


@pytest.mark.parametrize(
    ("cells", "actions", "match"),
    [
        ([], [], "non-empty"),
        ([[1, 2]], [[1, 1]], "non-empty 1-D"),
        ([1.0, 2.0], [1, 1], "integer"),
        ([1, 2], [1], "shape"),
        ([1, 2], [1, -1], ">= 0"),
        ([1, 1, 2], [1, 1, 0], "distinct"),
    ],
)
def test_trajectory_rejects_bad_input(cells, actions, match):
    with pytest.raises(ValueError, match=match):
        CellTrajectory(np.array(cells), np.array(actions))


@pytest.mark.parametrize("steps", [[], [[1, 2]], [0.5, 1.5]])
def test_from_step_cells_rejects_bad_input(steps):
    with pytest.raises(ValueError, match="step_cells"):
        CellTrajectory.from_step_cells(np.array(steps))


def test_actions_before_range():
    with pytest.raises(IndexError, match="0..2"):
        CellTrajectory.from_step_cells([1, 2]).actions_before(3)


# -- SoftTrajectoryTracker ---------------------------------------------------------------
def test_reset_on_the_start_cell_moves_to_entry_one():
    tracker = SoftTrajectoryTracker(_line(20))
    assert tracker.reset(0) == GoalEvent.NONE
    assert tracker.index == 1 and tracker.goal == 1 and tracker.last_reached == 0


def test_reset_off_the_trajectory_keeps_entry_zero():
    tracker = SoftTrajectoryTracker(_line(20))
    assert tracker.reset(55) == GoalEvent.NONE
    assert tracker.index == 0 and tracker.goal == 0 and tracker.last_reached == -1


def test_window_of_ten_entries():
    tracker = SoftTrajectoryTracker(_line(30))
    tracker.reset(0)  # window: entries 1 .. 10
    assert tracker.step(11) == GoalEvent.NONE  # one past the window
    assert tracker.index == 1
    assert tracker.step(10) == GoalEvent.SUB_GOAL  # the window's last entry
    assert tracker.index == 11 and tracker.goal == 11
    assert tracker.step(5) == GoalEvent.NONE  # behind the index: not a sub-goal again
    assert tracker.step(11) == GoalEvent.SUB_GOAL and tracker.goal == 12


def test_window_parameter():
    tracker = SoftTrajectoryTracker(_line(10), window=2)
    tracker.reset(0)  # window: entries 1, 2
    assert tracker.step(3) == GoalEvent.NONE
    assert tracker.step(2) == GoalEvent.SUB_GOAL and tracker.goal == 3
    strict = SoftTrajectoryTracker(_line(10), window=1)
    strict.reset(0)
    assert strict.step(2) == GoalEvent.NONE and strict.step(1) == GoalEvent.SUB_GOAL


def test_furthest_match_first():
    # cell 1 is entries 1 and 3: a visit skips ahead to after entry 3
    traj = CellTrajectory(np.array([0, 1, 2, 1, 3, 4]), np.array([1, 1, 1, 1, 1, 0]))
    tracker = SoftTrajectoryTracker(traj)
    tracker.reset(0)
    assert tracker.step(1) == GoalEvent.SUB_GOAL
    assert tracker.index == 4 and tracker.goal == 3 and tracker.last_reached == 3


def test_window_is_cut_at_the_end_and_goal_is_the_last_cell():
    tracker = SoftTrajectoryTracker(_line(5))
    tracker.reset(0)
    assert tracker.step(3) == GoalEvent.SUB_GOAL
    assert tracker.index == 4 and tracker.goal == 4  # the last entry
    assert tracker.step(4) == GoalEvent.FINAL
    assert tracker.finished and tracker.index == 5 and tracker.goal == 4  # past the end


def test_final_cell_counts_anywhere():
    tracker = SoftTrajectoryTracker(_line(40), window=3)
    tracker.reset(0)
    assert tracker.step(39) == GoalEvent.FINAL  # far outside the window
    assert tracker.step(1) == GoalEvent.NONE and tracker.step(39) == GoalEvent.NONE


def test_reset_on_the_final_cell():
    tracker = SoftTrajectoryTracker(CellTrajectory.from_step_cells([7]))
    assert tracker.reset(7) == GoalEvent.FINAL and tracker.finished
    assert tracker.reset(8) == GoalEvent.NONE and not tracker.finished  # reset clears it


def test_segment_lengths():
    # entries 0..4 spend 3, 2, 4, 1, 0 actions: first entered at 0, 3, 5, 9, 10
    traj = CellTrajectory(np.array([10, 11, 12, 13, 14]), np.array([3, 2, 4, 1, 0]))
    tracker = SoftTrajectoryTracker(traj)
    tracker.reset(10)
    # only the start reached: the upcoming segment stands for the previous one
    assert tracker.segment_actions == 3 and tracker.previous_segment_actions == 3
    tracker.step(12)  # entry 2 (skipping 1): from entry 0 to 2 the stored path took 5
    assert tracker.previous_segment_actions == 5
    assert tracker.segment_actions == 4  # entry 2 to the sub-goal, entry 3
    tracker.step(13)
    assert tracker.previous_segment_actions == 4 and tracker.segment_actions == 1


def test_tracker_rejects_bad_input():
    with pytest.raises(TypeError, match="CellTrajectory"):
        SoftTrajectoryTracker([1, 2])
    with pytest.raises(ValueError, match="window"):
        SoftTrajectoryTracker(_line(3), window=0)
