"""Archive: ISBETTER, offers, counters, selection weights, caps, persistence, rebuild."""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from torchrl_goexplore.archive import (
    FORMAT_VERSION,
    Archive,
    ArchiveError,
    SelectionWeights,
    TrajectoryLog,
    is_better,
)
from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.tasks.montezuma import MontezumaCells, MontezumaSelectionWeights

COLUMNS = (
    "cells",
    "score",
    "length",
    "seen",
    "chosen",
    "chosen_since_new",
    "traj_entry",
    "found_at",
)


def mz_key(level, room, keys, x, y):
    return (((level * 256 + room) * 256 + keys) * 256 + x) * 256 + y


# -- ISBETTER ----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("new", "old", "better"),
    [
        ((10, 50), (0, 10), True),  # higher score, longer: better
        ((10, 5), (10, 8), True),  # same score, shorter
        ((10, 8), (10, 8), False),  # same
        ((10, 9), (10, 8), False),  # same score, longer
        ((9, 1), (10, 100), False),  # lower score, however short
        ((-1.0, 0), (-0.5, 3), False),
        ((0.5, 100), (0.25, 1), True),
    ],
)
def test_is_better(new, old, better):
    assert is_better(*new, *old) is better


# -- offers ------------------------------------------------------------------------------
def test_offer_new_better_worse():
    a = Archive()
    assert a.add_start(7, b"s0") == 0
    with pytest.raises(ValueError, match="already"):
        a.add_start(7, b"again")
    assert a.offer(8, 1.0, 3, b"s1", traj_entry=2, found_at=40)
    assert len(a) == 2 and 8 in a and 9 not in a
    row = a.row(8)
    assert (a.score[row], a.length[row], a.traj_entry[row], a.found_at[row]) == (1.0, 3, 2, 40)
    # worse: same score, longer
    assert not a.would_accept(8, 1.0, 5)
    assert not a.offer(8, 1.0, 5, b"s2", traj_entry=4)
    assert a.snapshots[row] == b"s1" and a.improvements == 0
    # better: same score, shorter
    assert a.would_accept(8, 1.0, 2)
    assert a.offer(8, 1.0, 2, b"s3x", traj_entry=6, found_at=99)
    assert (a.length[row], a.traj_entry[row], a.snapshots[row]) == (2, 6, b"s3x")
    assert a.found_at[row] == 40  # the discovery time is kept
    # better: higher score, longer
    assert a.offer(8, 2.0, 10, b"s4", traj_entry=7)
    assert (a.score[row], a.length[row]) == (2.0, 10)
    assert a.improvements == 2
    assert a.snapshot_bytes == len(b"s0") + len(b"s4")
    assert len(a) == 2
    assert a.would_accept(12345, -100.0, 10**6)  # unknown cells are always accepted


def test_counters_kept_or_reset_on_improve():
    for reset in (False, True):
        a = Archive(SelectionWeights(reset_on_improve=reset))
        a.add_start(1, b"s")
        a.offer(2, 0.0, 5, b"t", 0)
        a.add_seen(np.array([2, 2, 1]))
        a.mark_chosen(np.array([1, 1]))
        assert a.seen.tolist() == [1, 2] and a.chosen.tolist() == [0, 2]
        a.offer(2, 0.0, 5, b"u", 0)  # not better: nothing changes
        assert a.seen.tolist() == [1, 2]
        a.offer(2, 1.0, 5, b"u", 0)
        expected = ([1, 0], [0, 0], [0, 0]) if reset else ([1, 2], [0, 2], [0, 2])
        assert (a.seen.tolist(), a.chosen.tolist(), a.chosen_since_new.tolist()) == expected


def test_reset_counters():
    a = Archive()
    for c in range(3):
        a.offer(c, 0.0, 1, b"x", -1)
    a.add_seen(np.array([0, 1, 2]), np.array([4, 5, 6]))
    a.mark_chosen(np.array([0, 1, 2]))
    a.reset_counters(np.array([2, 0]))
    assert a.seen.tolist() == [0, 5, 0]
    assert a.chosen.tolist() == [0, 1, 0] and a.chosen_since_new.tolist() == [0, 1, 0]


def test_add_seen_with_counts_and_mark_chosen():
    a = Archive()
    for c in range(4):
        a.offer(c, 0.0, c, b"x", -1)
    a.add_seen(np.array([0, 3]), np.array([5, 2]))
    a.add_seen(np.array([3]))
    assert a.seen.tolist() == [5, 0, 0, 3]
    rows = np.array([0, 1, 1, 2])
    a.mark_chosen(rows)
    assert a.chosen.tolist() == [1, 2, 1, 0]
    assert a.chosen_since_new.tolist() == [1, 2, 1, 0]
    a.mark_chosen(rows, found_new=np.array([False, True, False, False]))
    assert a.chosen.tolist() == [2, 4, 2, 0]
    assert a.chosen_since_new.tolist() == [2, 0, 2, 0]
    with pytest.raises(KeyError):
        a.add_seen(np.array([99]))


# -- selection ---------------------------------------------------------------------------
def test_selection_weights_hand_formula():
    a = Archive()
    for c in range(4):
        a.offer(c, 0.0, 1, b"x", -1)
    a.add_seen(np.array([1, 2, 3]), np.array([3, 8, 24]))
    np.testing.assert_allclose(a.selection_weights(), [1.0, 1 / 2, 1 / 3, 1 / 5])
    w = SelectionWeights(seen=0.5, chosen=2.0, chosen_since_new=1.0)
    b = Archive(w)
    for c in range(3):
        b.offer(c, 0.0, 1, b"x", -1)
    b.add_seen(np.array([0, 1, 2]), np.array([3, 0, 15]))
    b.mark_chosen(np.array([0, 0, 0, 1]))
    b.mark_chosen(np.array([0]), found_new=np.array([True]))
    seen, chosen, since = np.array([3, 0, 15]), np.array([4, 1, 0]), np.array([0, 1, 0])
    expected = 0.5 / np.sqrt(seen + 1) + 2.0 / np.sqrt(chosen + 1) + 1.0 / np.sqrt(since + 1)
    np.testing.assert_allclose(b.selection_weights(), expected)


def test_done_cell_has_weight_zero_and_is_never_sampled():
    a = Archive()
    a.add_start(5, b"s")
    a.offer(DONE_CELL, 100.0, 3, b"", 2)
    a.offer(6, 0.0, 3, b"t", 1)
    w = a.selection_weights()
    assert w[a.row(DONE_CELL)] == 0.0 and (w[[a.row(5), a.row(6)]] > 0).all()
    cells = a.sample(5000, np.random.default_rng(0))
    assert cells.shape == (5000,)
    assert set(cells.tolist()) == {5, 6}  # never the end-of-episode cell
    assert set(a.rows(cells).tolist()) == {a.row(5), a.row(6)}


def test_sample_raises_with_only_done_cell():
    a = Archive()
    a.offer(DONE_CELL, 1.0, 3, b"", 2)
    with pytest.raises(RuntimeError, match="no selectable cell"):
        a.sample(1, np.random.default_rng(0))
    with pytest.raises(ValueError, match="k must be"):
        a.sample(0, np.random.default_rng(0))


def test_sample_frequencies_follow_weights():
    a = Archive()
    for c in range(3):
        a.offer(c, 0.0, 1, b"x", -1)
    a.add_seen(np.array([1, 2]), np.array([3, 15]))  # weights 1, 1/2, 1/4
    rows = a.sample(40000, np.random.default_rng(1))
    freq = np.bincount(rows, minlength=3) / len(rows)
    np.testing.assert_allclose(freq, np.array([4, 2, 1]) / 7, atol=0.01)


def _montezuma_archive():
    cells = MontezumaCells()
    a = Archive(MontezumaSelectionWeights(), fields_fn=cells.decode)
    layout = {
        "A": (mz_key(0, 1, 0, 5, 3), 3),
        "B": (mz_key(0, 1, 0, 6, 3), 0),  # right neighbour of A
        "C": (mz_key(0, 1, 1, 5, 3), 8),  # A's place, one more key
        "D": (mz_key(1, 2, 0, 0, 4), 1),  # higher level, left border
        "E": (mz_key(1, 2, 2, 7, 4), 0),  # isolated, most keys of its place
        "F": (mz_key(1, 3, 0, 7, 4), 2),  # other room, same (x, y) as E
    }
    for key, seen in layout.values():
        a.offer(key, 0.0, 1, b"x", -1)
        if seen:
            a.add_seen(np.array([key]), np.array([seen]))
    a.offer(DONE_CELL, 5.0, 4, b"", -1)
    a.add_seen(np.array([DONE_CELL]), np.array([5]))
    return a, {k: a.row(v[0]) for k, v in layout.items()}


def test_montezuma_weights_hand_computation():
    a, row = _montezuma_archive()
    w = a.selection_weights()

    def count(seen):
        return 1 / np.sqrt(seen + 1)

    level0, level1 = 0.1 ** (1 - 0), 0.1 ** (1 - 1)
    expected = {
        # missing neighbours x 0.1 + [no cell at the same place with more keys]
        "A": (count(3) + 0.1 * 1 + 0) * level0,  # left (x=4) missing; C has more keys
        "B": (count(0) + 0.1 * 1 + 1) * level0,  # right (x=7) missing
        "C": (count(8) + 0.1 * 2 + 1) * level0,  # both neighbours (with 1 key) missing
        # x=0 is the archive's leftmost column: its left neighbour is room 1's x=7 (E's column)
        "D": (count(1) + 0.1 * 2 + 1) * level1,
        "E": (count(0) + 0.1 * 2 + 1) * level1,
        "F": (count(2) + 0.1 * 2 + 1) * level1,
    }
    for name, value in expected.items():
        assert w[row[name]] == pytest.approx(value), name
    assert w[a.row(DONE_CELL)] == 0.0


def test_montezuma_neighbours_wrap_into_adjacent_rooms():
    cells = MontezumaCells()
    a = Archive(MontezumaSelectionWeights(), fields_fn=cells.decode)
    layout = {
        "room1_right_edge": mz_key(0, 1, 0, 9, 5),
        "room1_inner": mz_key(0, 1, 0, 8, 5),
        "room2_left_edge": mz_key(0, 2, 0, 0, 5),  # room 2 is right of room 1 (pyramid row 0)
        "room0_left_edge": mz_key(0, 0, 0, 0, 5),  # nothing left of room 0
        "room2_other_row": mz_key(0, 2, 0, 9, 6),  # room 2's right: no room
        "room1_keys": mz_key(0, 1, 1, 9, 5),  # same place as the edge cell, one key
    }
    for key in layout.values():
        a.offer(key, 0.0, 1, b"x", -1)
    w = a.selection_weights()
    more_keys = {"room1_right_edge": 0, "room1_inner": 1}
    missing = {
        "room1_right_edge": 0,  # x=8 in room 1 and x=0 in room 2 (same row) both known
        "room1_inner": 1,  # x=7 unknown
        "room2_left_edge": 1,  # left: room 1's x=9 known; right: x=1 unknown
        "room0_left_edge": 2,  # left: no room; right: x=1 unknown
        "room2_other_row": 2,  # left x=8 unknown; right: no room beside room 2
        "room1_keys": 2,  # room 2's x=0 with one key unknown; x=8 with one key unknown
    }
    for name, key in layout.items():
        expected = 1.0 + 0.1 * missing[name] + more_keys.get(name, 1)
        assert w[a.row(key)] == pytest.approx(expected), name


def test_montezuma_neighbours_in_the_same_room_when_not_wrapped():
    cells = MontezumaCells()
    a = Archive(MontezumaSelectionWeights(wrap_neighbours=False), fields_fn=cells.decode)
    layout = {
        "room1_column0": mz_key(0, 1, 0, 0, 5),
        "room1_column1": mz_key(0, 1, 0, 1, 5),
        "room2_column9": mz_key(0, 2, 0, 9, 5),
        "room2_column3": mz_key(0, 2, 0, 3, 6),
    }
    for key in layout.values():
        a.offer(key, 0.0, 1, b"x", -1)
    w = a.selection_weights()
    missing = {
        "room1_column0": 0,  # column 0 has its left neighbour; x=1 is known
        "room1_column1": 1,  # x=2 unknown (wrapped: room 2's column 0, unknown too)
        "room2_column9": 2,  # x=8 unknown, x=10 is no cell
        "room2_column3": 2,  # x=2 and x=4 unknown
    }
    for name, key in layout.items():
        assert w[a.row(key)] == pytest.approx(1.0 + 0.1 * missing[name] + 1.0), name
    wrapped = Archive(MontezumaSelectionWeights(), fields_fn=cells.decode)
    for key in layout.values():
        wrapped.offer(key, 0.0, 1, b"x", -1)
    # wrapped, column 0's left neighbour is room 0's column 9, which is unknown
    assert wrapped.selection_weights()[a.row(layout["room1_column0"])] == pytest.approx(2.1)


def test_montezuma_level_factor_and_weights_parameters():
    cells = MontezumaCells()
    weights = MontezumaSelectionWeights(
        neighbour_weight=0.5, more_keys_weight=2.0, level_factor=0.5
    )
    a = Archive(weights, fields_fn=cells.decode)
    a.offer(mz_key(0, 1, 0, 3, 3), 0.0, 1, b"x", -1)
    a.offer(mz_key(2, 1, 0, 3, 3), 0.0, 1, b"x", -1)
    w = a.selection_weights()
    # both: 2 missing neighbours, most keys at their place, seen 0
    base = 1.0 + 0.5 * 2 + 2.0
    np.testing.assert_allclose(w, [base * 0.5**2, base])


def test_selection_weights_validation():
    with pytest.raises(ValueError, match="kind must be one of"):
        SelectionWeights.from_dict({"kind": "pitfall"})
    with pytest.raises(ValueError, match="seen weight"):
        SelectionWeights(seen=-1)
    with pytest.raises(ValueError, match="max_cells"):
        Archive(max_cells=0)
    with pytest.raises(ValueError, match="max_snapshot_bytes"):
        Archive(max_snapshot_bytes=0)


# -- caps --------------------------------------------------------------------------------
def test_max_cells_refuses_new_cells_but_allows_improvements():
    a = Archive(max_cells=2)
    a.add_start(1, b"s")
    assert a.offer(2, 0.0, 10, b"t", 0)
    with pytest.warns(UserWarning, match="archive cap reached"):
        assert not a.offer(3, 0.0, 1, b"u", 0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # warned once only
        assert not a.offer(4, 0.0, 1, b"v", 0)
    assert a.refused_cells == 2 and a.stats()["refused_cells"] == 2
    assert 3 not in a and len(a) == 2
    assert a.offer(2, 0.0, 5, b"better", 0)
    assert a.length[a.row(2)] == 5


def test_max_cells_counts_cells_not_the_end_of_episode_row():
    a = Archive(max_cells=2)
    a.add_start(1, b"s")
    assert a.offer(DONE_CELL, 3.0, 10, b"", 0)  # never refused, and not a cell
    assert a.offer(2, 0.0, 10, b"t", 0)  # the second cell: the cap is 2 cells
    assert a.stats()["cells"] == 2 and a.refused_cells == 0
    with pytest.warns(UserWarning, match="archive cap reached"):
        assert not a.offer(3, 0.0, 1, b"u", 0)
    assert a.stats()["cells"] == 2 and a.refused_cells == 1


def test_max_snapshot_bytes_cap():
    a = Archive(max_snapshot_bytes=10)
    a.add_start(1, b"12345")
    assert a.offer(2, 0.0, 1, b"1234", 0)
    with pytest.warns(UserWarning, match="cap"):
        assert not a.offer(3, 0.0, 1, b"12", 0)
    assert a.snapshot_bytes == 9
    assert a.offer(2, 1.0, 1, b"1", 0)  # an improvement shrinking the snapshot
    assert a.snapshot_bytes == 6
    assert a.offer(3, 0.0, 1, b"12", 0)


# -- trajectory log ----------------------------------------------------------------------
def test_trajectory_log_chains_and_branches():
    log = TrajectoryLog()
    a = log.append_chain(-1, np.array([1, 2]), np.array([0.0, 1.0]))
    b = log.append_chain(a, np.array([3]), np.array([5.0]))
    c = log.append_chain(a, np.array([7, 8]), np.array([0.0, 2.0]))  # branch after a
    d = log.append_chain(c, np.array([], dtype=np.int64), np.array([]))
    assert (a, b, c, d) == (1, 2, 4, 4)
    assert len(log) == 5  # shared prefixes are stored once
    acts, rews = log.trajectory(b)
    assert acts.tolist() == [1, 2, 3] and rews.tolist() == [0.0, 1.0, 5.0]
    assert log.trajectory(c)[0].tolist() == [1, 2, 7, 8]
    assert log.trajectory(a)[0].tolist() == [1, 2]
    assert log.trajectory(-1)[0].tolist() == []
    assert log.parent.view().tolist() == [-1, 0, 1, 1, 3]


def test_trajectory_log_continuous_actions_and_growth():
    log = TrajectoryLog(action_shape=(4,), action_dtype=np.float32)
    rng = np.random.default_rng(0)
    acts = rng.uniform(-1, 1, (3000, 4)).astype(np.float32)  # grows past the capacity
    e = log.append_chain(-1, acts, np.zeros(3000))
    got, rews = log.trajectory(e)
    np.testing.assert_array_equal(got, acts)
    assert got.dtype == np.float32 and rews.shape == (3000,)


def test_archive_trajectory():
    a = Archive()
    a.add_start(1, b"s")
    e = a.log.append_chain(-1, np.array([4, 5, 6]), np.array([0.0, 0.0, 1.0]))
    a.offer(2, 1.0, 3, b"t", e)
    assert a.actions_and_rewards(2)[0].tolist() == [4, 5, 6]
    assert a.actions_and_rewards(1)[0].tolist() == []


# -- stats -------------------------------------------------------------------------------
def test_done_score():
    a = Archive()
    a.add_start(1, b"s")
    assert a.done_score is None
    a.offer(DONE_CELL, 3.0, 10, b"", -1)
    assert a.done_score == 3.0
    a.offer(DONE_CELL, 2.0, 1, b"", -1)  # lower: not kept
    assert a.done_score == 3.0
    a.offer(DONE_CELL, 4.5, 20, b"", -1)
    assert a.done_score == 4.5 == a.stats()["max_score"]


def test_add_finished():
    a = Archive()
    assert [len(v) for v in a.finished.values()] == [0, 0, 0]
    e = a.log.append_chain(-1, np.array([1, 2, 3]), np.array([0.0, 1.0, 0.0]))
    a.add_finished(e, 1.0, 3)
    a.add_finished(e - 1, 1.0, 2)
    f = a.finished
    assert f["entry"].tolist() == [e, e - 1]
    assert f["score"].tolist() == [1.0, 1.0] and f["length"].tolist() == [3, 2]
    assert a.log.trajectory(int(f["entry"][1]))[0].tolist() == [1, 2]
    assert len(a) == 0  # finished episodes are no cells
    b = a.rebuild(np.zeros(0, dtype=np.int64))
    np.testing.assert_array_equal(b.finished["entry"], f["entry"])


def test_stats():
    cells = MontezumaCells()
    a = Archive(fields_fn=cells.decode)
    a.add_start(mz_key(0, 1, 0, 2, 2), b"s")
    assert a.stats()["max_score"] is None
    a.offer(mz_key(0, 4, 0, 2, 2), 3.0, 1, b"t", -1)
    a.offer(mz_key(1, 4, 1, 2, 2), 7.0, 1, b"t", -1)
    a.offer(DONE_CELL, 5.0, 1, b"", -1)
    s = a.stats()
    assert s["cells"] == 3
    assert s["max_score"] == 5.0 and s["max_cell_score"] == 7.0
    assert s["rooms"] == 2 and s["levels"] == 2 and s["level_rooms"] == 3
    assert s["archive_bytes"] >= a.snapshot_bytes > 0
    assert "rooms" not in Archive().stats()


# -- persistence -------------------------------------------------------------------------
def _filled_archive(action_shape=(), action_dtype=np.int64):
    a = Archive(
        SelectionWeights(seen=0.5, chosen=0.1, reset_on_improve=True),
        max_cells=20,
        action_shape=action_shape,
        action_dtype=action_dtype,
    )
    rng = np.random.default_rng(0)
    a.add_start(10, bytes(rng.integers(0, 256, 50, dtype=np.uint8)))
    entry = -1
    for c in range(11, 30):
        n = int(rng.integers(1, 5))
        acts = rng.integers(0, 18, (n, *action_shape)).astype(action_dtype)
        entry = a.log.append_chain(entry, acts, rng.uniform(0, 1, n))
        snap = bytes(rng.integers(0, 256, int(rng.integers(0, 300)), dtype=np.uint8))
        a.offer(c, float(rng.integers(0, 3)), int(rng.integers(1, 50)), snap, entry, c * 4)
    a.offer(DONE_CELL, 2.0, 9, b"", entry)
    a.add_finished(entry, 2.0, 9)
    a.add_finished(entry - 1, 1.5, 8)
    a.add_seen(a.cells, rng.integers(0, 10, len(a)))
    a.mark_chosen(rng.integers(0, len(a), 30), rng.random(30) < 0.3)
    a.offer(11, 10.0, 1, b"improved", 0)
    assert len(a) == 21
    with pytest.warns(UserWarning, match="cap"):
        assert not a.offer(5000, 0.0, 1, b"refused", 0)
    return a


def _assert_archives_equal(a, b):
    for col in COLUMNS:
        np.testing.assert_array_equal(getattr(a, col), getattr(b, col), err_msg=col)
        assert getattr(a, col).dtype == getattr(b, col).dtype, col
    assert a.snapshots == b.snapshots
    assert a.snapshot_bytes == b.snapshot_bytes
    for name in ("parent", "action", "reward"):
        x, y = getattr(a.log, name).view(), getattr(b.log, name).view()
        np.testing.assert_array_equal(x, y, err_msg=name)
        assert x.dtype == y.dtype
    for c in a.cells:
        assert b.row(c) == a.row(c)
        for x, y in zip(a.actions_and_rewards(c), b.actions_and_rewards(c)):
            np.testing.assert_array_equal(x, y)
    assert a.finished.keys() == b.finished.keys()
    for k in a.finished:
        np.testing.assert_array_equal(a.finished[k], b.finished[k], err_msg=k)


@pytest.mark.parametrize(("shape", "dtype"), [((), np.int64), ((4,), np.float32)])
def test_save_load_round_trip(tmp_path, shape, dtype):
    a = _filled_archive(shape, dtype)
    path = tmp_path / "archive.npz"
    a.save(path, metadata={"note": "x", "n": 3})
    assert not list(tmp_path.glob("*.tmp"))
    b = Archive.load(path, fields_fn=MontezumaCells().decode)
    _assert_archives_equal(a, b)
    assert b.weights == a.weights
    assert (b.max_cells, b.max_snapshot_bytes) == (20, None)
    assert (b.refused_cells, b.improvements) == (a.refused_cells, a.improvements) == (1, 1)
    assert b.user_metadata == {"note": "x", "n": 3}
    assert b.log.action_shape == shape
    assert b.fields_fn is not None
    np.testing.assert_array_equal(a.selection_weights(), b.selection_weights())
    # the loaded archive keeps working (and keeps its cap)
    assert b.offer(11, 20.0, 1, b"better", -1)
    with pytest.warns(UserWarning, match="cap"):
        assert not b.offer(999, 0.0, 1, b"new", -1)


def test_save_load_empty_archive(tmp_path):
    Archive().save(tmp_path / "a.npz")
    b = Archive.load(tmp_path / "a.npz")
    assert len(b) == 0 and len(b.log) == 0 and b.snapshots == []


def test_save_overwrites_atomically(tmp_path):
    path = tmp_path / "a.npz"
    a = _filled_archive()
    a.save(path)
    a.offer(11, 50.0, 1, b"z", -1)
    a.save(path)
    b = Archive.load(path)
    assert b.score[b.row(11)] == 50.0 and b.snapshots[b.row(11)] == b"z"


def test_load_missing_file(tmp_path):
    with pytest.raises(ArchiveError, match="no archive"):
        Archive.load(tmp_path / "nope.npz")


@pytest.mark.parametrize("kind", ["text", "bytes", "npz_without_meta", "meta_not_json"])
def test_load_non_archive_file(tmp_path, kind):
    path = tmp_path / "x.npz"
    if kind == "text":
        path.write_text("hello, not an archive")
    elif kind == "bytes":
        path.write_bytes(bytes(range(256)))
    elif kind == "npz_without_meta":
        np.savez(path, keys=np.zeros(3))
    else:
        np.savez(path, meta=np.array("{not json"))
    with pytest.raises(ValueError, match="not an archive"):
        Archive.load(path)


def _damage(path, kind):
    data = path.read_bytes()
    if kind == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "flipped":  # inside the snapshot bytes: only the zip CRC can tell
        with np.load(path) as arrays:
            blob = arrays["snapshot_blob"].tobytes()
        at = data.index(blob[:64]) + 10
        path.write_bytes(data[:at] + bytes([data[at] ^ 0xFF]) + data[at + 1 :])
    elif kind == "missing_column":
        with np.load(path) as arrays:
            kept = {k: arrays[k] for k in arrays.files if k != "log_reward"}
        np.savez(path, **kept)
    elif kind == "npy_file":
        with open(path, "wb") as fh:
            np.save(fh, np.zeros(3))


@pytest.mark.parametrize(
    ("kind", "match"),
    [
        ("truncated", "truncated or corrupt"),
        ("empty", "empty"),
        ("flipped", "truncated or corrupt"),
        ("missing_column", "lacks the columns"),
        ("npy_file", "not an archive"),
    ],
)
def test_load_damaged_archive_names_the_file(tmp_path, kind, match):
    path = tmp_path / "x.npz"
    _filled_archive().save(path)
    _damage(path, kind)
    with pytest.raises(ArchiveError, match=match) as err:
        Archive.load(path)
    assert str(path) in str(err.value)


def test_load_wrong_format_version(tmp_path):
    path = tmp_path / "a.npz"
    _filled_archive().save(path)
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays["meta"]))
    meta["format_version"] = FORMAT_VERSION + 1
    arrays["meta"] = np.array(json.dumps(meta))
    np.savez(path, **arrays)
    with pytest.raises(ValueError, match=f"format version {FORMAT_VERSION + 1}"):
        Archive.load(path)


# -- rebuild -----------------------------------------------------------------------------
def test_rebuild_merges_keeping_best_and_summing_counters():
    a = Archive()
    a.add_start(1, b"s1")  # row 0: score 0, length 0
    a.offer(2, 1.0, 9, b"s2", 3, found_at=10)  # row 1
    a.offer(3, 1.0, 4, b"s3", 5, found_at=20)  # row 2: score of row 1, shorter
    a.offer(4, 0.0, 2, b"s4", 6, found_at=30)  # row 3
    a.offer(DONE_CELL, 2.0, 7, b"", 8)  # row 4
    a.add_seen(a.cells, np.array([1, 2, 3, 4, 5]))
    a.mark_chosen(np.array([0, 1, 1, 2, 3, 3, 3]))
    b = a.rebuild(np.array([100, 100, 100, 200, DONE_CELL]))
    assert len(b) == 3
    assert sorted(b.cells.tolist()) == [DONE_CELL, 100, 200]
    r = b.row(100)
    # rows 0, 1, 2 merge: row 2 (score 1, length 4) wins
    assert (b.score[r], b.length[r], b.snapshots[r]) == (1.0, 4, b"s3")
    assert (b.traj_entry[r], b.found_at[r]) == (5, 20)
    assert b.seen[r] == 1 + 2 + 3 and b.chosen[r] == 1 + 2 + 1
    r = b.row(200)
    assert (b.score[r], b.snapshots[r], b.seen[r], b.chosen[r]) == (0.0, b"s4", 4, 3)
    r = b.row(DONE_CELL)
    assert (b.score[r], b.length[r], b.seen[r]) == (2.0, 7, 5)
    assert b.snapshot_bytes == len(b"s3") + len(b"s4")
    assert b.log is a.log
    assert b.weights is a.weights
    assert len(a) == 5  # the original is left untouched
    with pytest.raises(ValueError, match="new_keys"):
        a.rebuild(np.array([1, 2]))


def test_rebuild_identity_keeps_everything():
    a = _filled_archive()
    b = a.rebuild(a.cells.copy())
    assert len(b) == len(a)
    for c in a.cells:
        i, j = a.row(c), b.row(c)
        for col in COLUMNS:
            assert getattr(a, col)[i] == getattr(b, col)[j], col
        assert a.snapshots[i] == b.snapshots[j]


def test_rebuild_keeps_run_counters():
    a = Archive(max_cells=2)
    a.add_start(1, b"s")
    a.offer(2, 0.0, 5, b"t", -1)
    with pytest.warns(UserWarning):
        a.offer(3, 0.0, 1, b"u", -1)
    a.offer(2, 1.0, 5, b"v", -1)
    b = a.rebuild(a.cells.copy())
    assert (b.refused_cells, b.improvements) == (1, 1)
    assert b.stats()["refused_cells"] == 1


def test_load_names_an_unknown_rule_and_takes_the_callers(tmp_path, monkeypatch):
    a = Archive()
    a.add_start(5, b"s")
    monkeypatch.setattr(a.weights, "to_dict", lambda: {"kind": "not-a-rule"})
    a.save(tmp_path / "a.npz")
    with pytest.raises(ArchiveError, match="not-a-rule.*import torchrl_goexplore.tasks"):
        Archive.load(tmp_path / "a.npz")
    b = Archive.load(tmp_path / "a.npz", weights=SelectionWeights(seen=2.0))
    assert b.weights.seen == 2.0 and b.cells.tolist() == [5]
