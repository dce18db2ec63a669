"""PolicyArchive: BETTER along episodes, action counts, selection, persistence."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from torchrl_goexplore.archive import ActionCountWeights, Archive, ArchiveError
from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.policy_explore.goals import (
    CellTrajectory,
    GoalEvent,
    PolicyArchive,
    SoftTrajectoryTracker,
    choose_exploration_goal,
)
from torchrl_goexplore.policy_explore.goals.archive import POLICY_ARCHIVE_FORMAT_VERSION

KIND = "torchrl_goexplore.PolicyArchive"  # the kind a saved file's metadata names


def make_batch(
    cells,
    next_cells,
    rewards=None,
    done=None,
    *,
    terminated=None,
    is_init=None,
    sil=None,
    mask=None,
    trailing=True,
):
    """A collector-like batch [B, T] from per-step arrays (flags with a trailing 1)."""
    cells = np.atleast_2d(np.asarray(cells, dtype=np.int64))
    shape = cells.shape

    def arr(x, dtype, default=0):
        x = np.full(shape, default, dtype=dtype) if x is None else np.asarray(x, dtype=dtype)
        t = torch.from_numpy(np.array(x).reshape(shape))
        return t.unsqueeze(-1) if trailing else t

    done = arr(done, bool)
    td = TensorDict(
        {
            "cell": torch.from_numpy(cells),
            "next": {
                "cell": torch.from_numpy(np.asarray(next_cells, dtype=np.int64).reshape(shape)),
                "reward": arr(rewards, np.float32),
                "done": done,
                "terminated": done.clone() if terminated is None else arr(terminated, bool),
            },
        },
        batch_size=list(shape),
    )
    if is_init is not None:
        td["is_init"] = arr(is_init, bool)
    if sil is not None:
        td["sil_mask"] = arr(sil, bool)
    if mask is not None:
        td["collector", "mask"] = torch.from_numpy(np.asarray(mask, dtype=bool).reshape(shape))
    return td


def random_rollout(seed, rows=4, steps=60, n_cells=12, p_done=0.05, p_sil=0.0):
    """Consistent rollouts of a walk on a line: root cell t = next cell t - 1, or 0 after
    an end (``is_init``); rewards in {0, 1}; some ends terminated, some truncated."""
    rng = np.random.default_rng(seed)
    cells = np.zeros((rows, steps), dtype=np.int64)
    next_cells = np.zeros_like(cells)
    done = rng.random((rows, steps)) < p_done
    terminated = done & (rng.random((rows, steps)) < 0.5)
    is_init = np.zeros((rows, steps), dtype=bool)
    is_init[:, 0] = True
    for b in range(rows):
        c = 0
        for t in range(steps):
            cells[b, t] = c
            c = int(np.clip(c + rng.integers(-1, 2), 0, n_cells - 1))
            next_cells[b, t] = c
            if done[b, t]:
                c = 0
                if t + 1 < steps:
                    is_init[b, t + 1] = True
    rewards = (rng.random((rows, steps)) < 0.1).astype(np.float32)
    sil = np.zeros((rows, steps), dtype=bool)
    if p_sil:
        sil[rng.random(rows) < p_sil] = True
    return {
        "cells": cells,
        "next_cells": next_cells,
        "rewards": rewards,
        "done": done,
        "terminated": terminated,
        "is_init": is_init,
        "sil": sil,
    }


def batch_of(roll, span=slice(None)):
    return make_batch(
        roll["cells"][:, span],
        roll["next_cells"][:, span],
        roll["rewards"][:, span],
        roll["done"][:, span],
        terminated=roll["terminated"][:, span],
        is_init=roll["is_init"][:, span],
        sil=roll["sil"][:, span],
    )


def assert_same_state(a: PolicyArchive, b: PolicyArchive) -> None:
    sa, sb = a.state_dict(), b.state_dict()
    assert sorted(sa) == sorted(sb)
    for name in sa:
        np.testing.assert_array_equal(sa[name], sb[name], err_msg=name)


# -- BETTER -------------------------------------------------------------------------
def test_higher_score_wins_even_when_longer():
    archive = PolicyArchive()
    # row 0 reaches cell 5 with score 1 in 2 actions; row 1 with score 2 in 3 actions
    archive.update_from_batch(
        make_batch([[0, 1, 5], [0, 2, 3]], [[1, 5, 5], [2, 3, 5]], [[1, 0, 0], [1, 0, 1]])
    )
    row = archive.row(5)
    assert archive.score[row] == 2.0 and archive.length[row] == 3
    assert archive.trajectory(5) == CellTrajectory.from_step_cells([0, 2, 3, 5])
    assert archive.stats()["improvements"] == 1


def test_equal_score_fewer_actions_wins_and_ties_keep_the_first():
    archive = PolicyArchive()
    archive.update_from_batch(make_batch([[0, 1, 2, 3]], [[1, 2, 3, 5]]))
    assert archive.length[archive.row(5)] == 4
    archive.update_from_batch(
        make_batch([[0, 4], [0, 7]], [[4, 5], [7, 5]], is_init=[[1, 0], [1, 0]])
    )
    row = archive.row(5)
    assert archive.score[row] == 0.0 and archive.length[row] == 2
    # rows 0 and 1 tie at 2 actions: the first processed (row 0) stays
    assert archive.trajectory(5) == CellTrajectory.from_step_cells([0, 4, 5])
    archive.update_from_batch(make_batch([[0, 1, 2]], [[1, 2, 5]], is_init=[[1, 0, 0]]))
    assert archive.length[row] == 2  # longer at the same score: not better


def test_staying_in_a_cell_does_not_lengthen_its_trajectory():
    archive = PolicyArchive()
    archive.update_from_batch(make_batch([[0, 1, 1, 1]], [[1, 1, 1, 1]], [[0, 0, 0, 0]]))
    assert archive.length[archive.row(1)] == 1
    assert archive.trajectory(1) == CellTrajectory.from_step_cells([0, 1])


def test_score_rising_inside_a_cell_replaces_its_trajectory():
    archive = PolicyArchive()
    archive.update_from_batch(make_batch([[0, 1, 1]], [[1, 1, 1]], [[0, 0, 2]]))
    row = archive.row(1)
    assert archive.score[row] == 2.0 and archive.length[row] == 3
    assert archive.trajectory(1) == CellTrajectory(np.array([0, 1]), np.array([1, 2]))


# -- episodes across batches ----------------------------------------------------------
def test_a_trajectory_spans_two_batches():
    roll = random_rollout(0, rows=3, steps=80)
    whole = PolicyArchive()
    whole.update_from_batch(batch_of(roll))
    split = PolicyArchive()
    split.update_from_batch(batch_of(roll, slice(0, 37)))
    assert split.stats()["open_episodes"] > 0
    split.update_from_batch(batch_of(roll, slice(37, None)))
    assert_same_state(whole, split)


def test_trajectory_goes_on_in_the_next_batch():
    archive = PolicyArchive()
    archive.update_from_batch(make_batch([[0, 1]], [[1, 2]], [[0, 1]]))
    archive.update_from_batch(make_batch([[2, 2]], [[2, 3]], [[0, 1]]))
    row = archive.row(3)
    assert archive.score[row] == 2.0 and archive.length[row] == 4
    assert archive.trajectory(3) == CellTrajectory.from_step_cells([0, 1, 2, 2, 3])


def test_a_done_in_the_previous_batch_starts_a_new_episode():
    archive = PolicyArchive()
    archive.update_from_batch(
        make_batch([[0, 1]], [[1, 2]], [[0, 5]], [[0, 1]], terminated=[[0, 0]])
    )
    assert archive.score[archive.row(2)] == 5.0  # truncated: its own cell, not DONE_CELL
    archive.update_from_batch(make_batch([[0, 1]], [[1, 3]], [[0, 0]]))  # no is_init entry
    row = archive.row(3)
    assert archive.score[row] == 0.0 and archive.length[row] == 2
    assert archive.trajectory(3) == CellTrajectory.from_step_cells([0, 1, 3])


def test_is_init_starts_a_new_episode():
    archive = PolicyArchive()
    archive.update_from_batch(
        make_batch([[0, 1, 9, 8]], [[1, 2, 8, 7]], [[3, 0, 0, 0]], is_init=[[1, 0, 1, 0]])
    )
    assert archive.score[archive.row(2)] == 3.0
    assert archive.trajectory(7) == CellTrajectory.from_step_cells([9, 8, 7])
    assert archive.score[archive.row(7)] == 0.0 and archive.score[archive.row(9)] == 0.0


def test_terminated_steps_arrive_in_the_done_cell():
    archive = PolicyArchive()
    archive.update_from_batch(make_batch([[0, 1]], [[1, 2]], [[1, 1]], [[0, 1]]))
    assert 2 not in archive and DONE_CELL in archive
    assert archive.trajectory(DONE_CELL) == CellTrajectory.from_step_cells([0, 1, DONE_CELL])
    stats = archive.stats()
    assert stats == {
        "cells": 2,
        "max_score": 1.0,
        "finished_score": 2.0,
        "frames": 2,
        "actions": 2,
        "improvements": 0,
        "open_episodes": 0,
        "longest_trajectory": 2,
    }
    assert archive.selection_weights()[archive.row(DONE_CELL)] == 0.0
    assert DONE_CELL not in archive.sample(500, np.random.default_rng(0))


def test_without_terminated_key_ends_are_not_terminal():
    archive = PolicyArchive(terminated_key=None)
    batch = make_batch([[0, 1]], [[1, 2]], [[1, 1]], [[0, 1]])
    del batch["next", "terminated"]
    archive.update_from_batch(batch)
    assert 2 in archive and DONE_CELL not in archive


def test_score_key_reads_a_running_score():
    roll = random_rollout(1)
    summed = PolicyArchive()
    summed.update_from_batch(batch_of(roll))
    batch = batch_of(roll)
    score = np.zeros_like(roll["rewards"], dtype=np.float64)
    for b in range(score.shape[0]):
        running = 0.0
        for t in range(score.shape[1]):
            running = roll["rewards"][b, t] + (0.0 if roll["is_init"][b, t] else running)
            score[b, t] = running
    batch["next", "episode_score"] = torch.from_numpy(score)
    batch["next", "reward"] = torch.full_like(batch["next", "reward"], 99.0)  # not read
    read = PolicyArchive(score_key=("next", "episode_score"))
    read.update_from_batch(batch)
    assert_same_state(summed, read)


# -- SIL, masks and action counts -----------------------------------------------------
def test_sil_rows_are_not_counted():
    archive = PolicyArchive()
    archive.update_from_batch(
        make_batch(
            [[0, 1, 2], [0, 7, 8]],
            [[1, 2, 3], [7, 8, 9]],
            [[0, 0, 0], [5, 5, 5]],
            sil=[[0, 0, 0], [1, 1, 1]],
        )
    )
    assert archive.cells.tolist() == [0, 1, 2, 3]
    assert archive.action_count.tolist() == [1, 1, 1, 0]
    assert archive.frames == 3 and archive.stats()["open_episodes"] == 1


def test_a_sil_step_ends_the_tracked_episode():
    archive = PolicyArchive()
    archive.update_from_batch(
        make_batch([[0, 1, 4, 5]], [[1, 4, 5, 6]], [[2, 0, 0, 0]], sil=[[0, 1, 0, 0]])
    )
    # the SIL step 1 -> 4 is not seen; a new episode starts in cell 4 with score 0
    assert 4 in archive and archive.score[archive.row(6)] == 0.0
    assert archive.trajectory(6) == CellTrajectory.from_step_cells([4, 5, 6])
    assert archive.action_count[archive.row(1)] == 0


def test_masked_steps_are_skipped():
    masked = PolicyArchive()
    masked.update_from_batch(make_batch([[0, 1, 2, 3]], [[1, 2, 3, 4]], mask=[[1, 1, 0, 0]]))
    plain = PolicyArchive()
    plain.update_from_batch(make_batch([[0, 1]], [[1, 2]]))
    assert_same_state(masked, plain)


def test_action_counts_are_the_actions_taken_from_each_cell():
    roll = random_rollout(2, rows=5, steps=200, p_sil=0.4)
    assert roll["sil"].any() and not roll["sil"].all()
    archive = PolicyArchive(frames_per_step=4)
    archive.update_from_batch(batch_of(roll, slice(0, 111)))
    archive.update_from_batch(batch_of(roll, slice(111, None)))
    taken = roll["cells"][~roll["sil"]]
    expected = np.bincount(taken, minlength=archive.cells.max() + 1)
    counts = dict(zip(archive.cells.tolist(), archive.action_count.tolist()))
    for cell in range(len(expected)):
        assert counts.get(cell, 0) == expected[cell]
    assert archive.frames == 4 * len(taken) and archive.stats()["actions"] == len(taken)
    assert archive.found_at.min() >= 0 and archive.found_at.max() <= archive.frames


def test_found_at_counts_frames_in_step_order():
    archive = PolicyArchive(frames_per_step=4)
    archive.update_from_batch(make_batch([[0, 1], [0, 2]], [[1, 3], [2, 4]]))
    found = dict(zip(archive.cells.tolist(), archive.found_at.tolist()))
    assert found == {0: 0, 1: 4, 2: 8, 3: 12, 4: 16}


def test_one_env_batches_and_flat_flags():
    flat = make_batch([[0, 1, 2]], [[1, 2, 3]], [[0, 1, 0]], trailing=False)
    a = PolicyArchive()
    a.update_from_batch(flat[0])  # batch [T]
    b = PolicyArchive()
    b.update_from_batch(make_batch([[0, 1, 2]], [[1, 2, 3]], [[0, 1, 0]]))
    assert_same_state(a, b)


# -- selection ------------------------------------------------------------------------
def test_selection_weights_follow_the_action_counts():
    archive = PolicyArchive(ActionCountWeights(0.5))
    archive.update_from_batch(make_batch([[0, 0, 0, 0, 1, 1, 2]], [[0, 0, 0, 1, 1, 2, 3]]))
    assert archive.action_count.tolist() == [4, 2, 1, 0]
    np.testing.assert_allclose(archive.selection_weights(), [1 / 3, 1 / 2, 1 / 1.5, 1.0])


def test_sampling_frequencies_follow_the_weights():
    archive = PolicyArchive()
    step_cells = [0] * 9 + [1] * 3 + [2] * 2 + [3]  # counts 9, 3, 2, 0 in cells 0..3
    archive.update_from_batch(make_batch([step_cells[:-1]], [step_cells[1:]]))
    weights = 1.0 / (1.0 + 0.5 * np.array([9, 3, 2, 0]))
    draws = archive.sample(100_000, np.random.default_rng(123))
    freq = np.bincount(draws, minlength=4) / len(draws)
    np.testing.assert_allclose(freq, weights / weights.sum(), atol=0.01)
    again = archive.sample(100_000, np.random.default_rng(123))
    np.testing.assert_array_equal(draws, again)


def test_a_policy_archive_serves_exploration_goals_and_returns():
    archive = PolicyArchive()
    archive.update_from_batch(make_batch([[0, 1, 2]], [[1, 2, 3]]))
    no_neighbours = lambda keys: np.full((len(keys), 4), -1)  # noqa: E731
    goal = choose_exploration_goal(3, no_neighbours, archive, set(), np.random.default_rng(0))
    assert goal in archive
    tracker = SoftTrajectoryTracker(archive.trajectory(3))
    tracker.reset(0)
    assert [tracker.step(c) for c in (1, 2, 3)][-1] == GoalEvent.FINAL


# -- persistence ----------------------------------------------------------------------
def filled(seed=3):
    roll = random_rollout(seed, rows=4, steps=90)
    archive = PolicyArchive()
    archive.update_from_batch(batch_of(roll, slice(0, 50)))
    return archive, roll


def test_state_dict_round_trip():
    archive, _ = filled()
    copy = PolicyArchive()
    copy.load_state_dict(archive.state_dict())
    assert_same_state(archive, copy)
    for cell in archive.cells:
        assert copy.trajectory(cell) == archive.trajectory(cell)


def test_save_load_round_trip(tmp_path):
    archive, _ = filled()
    path = tmp_path / "policy_archive.npz"
    archive.save(path)
    loaded = PolicyArchive.load(path)
    assert_same_state(archive, loaded)
    assert loaded.stats() == archive.stats()
    weighted = PolicyArchive.load(path, weights=ActionCountWeights(2.0))  # the caller's rule
    assert weighted.weights.count_weight == 2.0
    np.testing.assert_allclose(
        weighted.selection_weights()[0], 1 / (1 + 2 * archive.action_count[0])
    )
    assert not list(tmp_path.glob("*.tmp"))  # the temporary file was renamed


def test_resume_continues_identically(tmp_path):
    archive, roll = filled()
    path = tmp_path / "policy_archive.npz"
    archive.save(path)
    resumed = PolicyArchive.load(path)
    for a in (archive, resumed):
        a.update_from_batch(batch_of(roll, slice(50, None)))
    assert_same_state(archive, resumed)
    straight = PolicyArchive()
    straight.update_from_batch(batch_of(roll))
    assert_same_state(archive, straight)
    rng_a, rng_b = np.random.default_rng(7), np.random.default_rng(7)
    np.testing.assert_array_equal(archive.sample(50, rng_a), resumed.sample(50, rng_b))


def damage(path, kind):
    data = path.read_bytes()
    if kind == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind.startswith("flipped"):
        at = int(len(data) * float(kind.split("_")[1]))
        path.write_bytes(data[:at] + bytes([data[at] ^ 0xFF]) + data[at + 1 :])
    elif kind == "garbage":
        path.write_bytes(b"\x00garbage{")
    elif kind == "missing":
        path.unlink()


@pytest.mark.parametrize(
    "kind", ["truncated", "empty", "flipped_0.3", "flipped_0.5", "garbage", "missing"]
)
def test_damaged_files_are_refused_naming_the_file(tmp_path, kind):
    path = tmp_path / "policy_archive.npz"
    filled()[0].save(path)
    damage(path, kind)
    with pytest.raises(ArchiveError) as err:
        PolicyArchive.load(path)
    assert str(path) in str(err.value)


def rewrite(path, meta=None, **arrays):
    with np.load(path) as data:
        content = {k: data[k] for k in data.files}
    if meta is not None:
        content["meta"] = np.array(json.dumps(meta))
    content.update(arrays)
    np.savez(path, **content)


def test_wrong_version_is_refused(tmp_path):
    path = tmp_path / "policy_archive.npz"
    filled()[0].save(path)
    meta = {"format_version": POLICY_ARCHIVE_FORMAT_VERSION + 1, "kind": KIND}
    rewrite(path, meta)
    wrong = POLICY_ARCHIVE_FORMAT_VERSION + 1
    with pytest.raises(ArchiveError, match=f"format version {wrong}") as err:
        PolicyArchive.load(path)
    assert str(path) in str(err.value)


def test_an_exploration_archive_file_is_refused(tmp_path):
    path = tmp_path / "archive.npz"
    explore = Archive()
    explore.add_start(3, b"s")
    explore.save(path)
    with pytest.raises(ArchiveError, match="not a policy archive") as err:
        PolicyArchive.load(path)
    assert str(path) in str(err.value)


def test_an_inconsistent_file_is_refused(tmp_path):
    path = tmp_path / "policy_archive.npz"
    archive = filled()[0]
    archive.save(path)
    length = archive.length
    length[-1] += 1
    rewrite(path, length=length)
    with pytest.raises(ArchiveError, match="inconsistent") as err:
        PolicyArchive.load(path)
    assert str(path) in str(err.value)


def test_a_refused_state_leaves_the_archive_as_it_was():
    archive, _ = filled()
    before = archive.state_dict()
    bad = dict(before)
    bad["found_at"] = before["found_at"][:-1]
    with pytest.raises(ValueError, match="found_at"):
        archive.load_state_dict(bad)
    with pytest.raises(ValueError, match="lacks"):
        archive.load_state_dict({"keys": before["keys"]})
    repeated = dict(before)
    runs = before["episode_cells"].copy()
    first_long = int(np.flatnonzero(np.diff(before["episode_offsets"]) > 1)[0])
    start = before["episode_offsets"][first_long]
    runs[start + 1] = runs[start]
    repeated["episode_cells"] = runs
    with pytest.raises(ValueError, match="repeats a run"):
        archive.load_state_dict(repeated)
    with pytest.raises(ValueError, match="must be float64"):
        archive.load_state_dict({**before, "score": before["score"].astype(np.int64) > 0})
    for name, value in archive.state_dict().items():
        np.testing.assert_array_equal(value, before[name])


# -- bad input -------------------------------------------------------------------------
def test_bad_settings_name_the_parameter():
    with pytest.raises(ValueError, match="count_weight"):
        PolicyArchive(ActionCountWeights(-1))
    with pytest.raises(ValueError, match="frames_per_step"):
        PolicyArchive(frames_per_step=0)


def test_bad_batches_are_refused():
    archive = PolicyArchive()
    batch = make_batch([[0, 1]], [[1, 2]])
    with pytest.raises(ValueError, match="batch must be"):
        archive.update_from_batch(batch.unsqueeze(0))
    with pytest.raises(KeyError, match="cell"):
        archive.update_from_batch(batch.exclude(("next", "cell")))
    with pytest.raises(KeyError, match="reward"):
        archive.update_from_batch(batch.exclude(("next", "reward")))
    floats = batch.clone()
    floats["cell"] = floats["cell"].float()
    with pytest.raises(ValueError, match="integer"):
        archive.update_from_batch(floats)
    wrong = batch.clone()
    wrong["next", "done"] = torch.zeros(1, 2, 3, dtype=torch.bool)
    with pytest.raises(ValueError, match="one value a step"):
        archive.update_from_batch(wrong)
    assert len(archive) == 0


def test_bad_queries_are_refused():
    archive = PolicyArchive()
    with pytest.raises(RuntimeError, match="no selectable cell"):
        archive.sample(1, np.random.default_rng(0))
    archive.update_from_batch(make_batch([[0]], [[1]]))
    with pytest.raises(ValueError, match="k must be"):
        archive.sample(0, np.random.default_rng(0))
    with pytest.raises(TypeError, match="rng"):
        archive.sample(1, 0)
    with pytest.raises(KeyError, match="cell 9"):
        archive.trajectory(9)
