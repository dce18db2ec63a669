"""Extraction rules on hand-built archives with known answers."""

import numpy as np
import pytest

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.data import action_difference, extract_atari_demo, extract_robotics_demos


def _archive_with_ends():
    a = Archive()
    a.add_start(1, b"s")
    # two finished episodes: score 100 in 5 steps, score 100 in 3 steps (the better one)
    e5 = a.log.append_chain(-1, np.array([1, 1, 2, 2, 3]), np.array([0, 0, 100, 0, 0.0]))
    assert a.offer(DONE_CELL, 100.0, 5, b"", e5)
    e3 = a.log.append_chain(-1, np.array([4, 4, 5]), np.array([0, 100, 0.0]))
    assert a.offer(DONE_CELL, 100.0, 3, b"", e3)
    e_low = a.log.append_chain(-1, np.array([7]), np.array([0.0]))
    assert not a.offer(DONE_CELL, 0.0, 1, b"", e_low)
    return a


def test_atari_demo_is_the_shortest_of_the_best_finished():
    demo = extract_atari_demo(_archive_with_ends(), source="run")
    assert demo.actions.tolist() == [4, 4, 5]
    assert demo.score == 100.0 and demo.source == "run"


def test_atari_errors_for_empty_and_unfinished_archives():
    with pytest.raises(ValueError, match="empty"):
        extract_atari_demo(Archive())
    a = Archive()
    a.add_start(1, b"s")
    with pytest.raises(ValueError, match="end of an episode"):
        extract_atari_demo(a)


def test_action_difference_formula():
    assert action_difference(np.array([1, 2, 3]), np.array([1, 2, 3])) == 0.0
    assert action_difference(np.array([1, 2, 3, 4]), np.array([0, 2])) == 0.5
    a = np.array([[0.1, 0.2], [0.3, 0.4]])
    b = np.array([[0.1, 0.2], [0.3, 0.5]])
    assert action_difference(a, b) == 0.5


def _robotics_archive():
    a = Archive(action_shape=(2,), action_dtype=np.float32)
    a.add_start(1, b"s")
    rng = np.random.default_rng(0)
    shared = rng.normal(size=(6, 2)).astype(np.float32)
    base = a.log.append_chain(-1, shared, np.zeros(6))
    # A: shortest success (shares the 6-step prefix), B shares it too, C is independent
    ends = {
        "A": a.log.append_chain(base, rng.normal(size=(2, 2)), np.array([0, 1.0])),
        "B": a.log.append_chain(base, rng.normal(size=(4, 2)), np.array([0, 0, 0, 1.0])),
        "C": a.log.append_chain(-1, rng.normal(size=(9, 2)), np.r_[np.zeros(8), 1.0]),
        "fail": a.log.append_chain(-1, rng.normal(size=(3, 2)), np.zeros(3)),
    }
    a.add_finished(ends["A"], 1.0, 8)
    a.add_finished(ends["B"], 1.0, 10)
    a.add_finished(ends["C"], 1.0, 9)
    a.add_finished(ends["fail"], 0.0, 3)
    return a


def test_robotics_shortest_first_then_most_different():
    demos = extract_robotics_demos(_robotics_archive(), count=3)
    lengths = [len(d) for d in demos]
    # A (8 steps) first; C shares nothing with A (difference 1) so it comes before B
    assert lengths == [8, 9, 10]
    assert all(d.score == 1.0 for d in demos)


def test_robotics_count_caps_and_errors():
    assert len(extract_robotics_demos(_robotics_archive(), count=10)) == 3
    with pytest.raises(ValueError, match="count"):
        extract_robotics_demos(_robotics_archive(), count=0)
    a = Archive()
    a.add_start(1, b"s")
    with pytest.raises(ValueError, match="no successful"):
        extract_robotics_demos(a)
