"""update_archive and count_seen: an iteration's candidates into the archive."""

import numpy as np
import pytest

from torchrl_goexplore.archive import Archive, SelectionWeights
from torchrl_goexplore.explore.updates import count_seen, update_archive


def _batch(cand_env, cand_step, cand_cell, cand_score, steps=3):
    b = 1
    return {
        "actions": np.arange(b * steps).reshape(b, steps),
        "rewards": np.zeros((b, steps), np.float32),
        "cells": np.array([[0, 5, 5]]),
        "valid": np.ones((b, steps), bool),
        "done": np.zeros((b, steps), bool),
        "cand_env": np.array(cand_env),
        "cand_step": np.array(cand_step),
        "cand_cell": np.array(cand_cell),
        "cand_score": np.array(cand_score, float),
        "cand_length": np.array(cand_step) + 1,
        "cand_snapshots": [b"s"] * len(cand_env),
    }


def test_new_and_better_cells_are_stored_with_their_trajectories():
    archive = Archive()
    archive.add_start(0, b"start")
    rows = np.array([0])
    changes = update_archive(archive, rows, _batch([0, 0], [0, 2], [5, 6], [0.0, 1.0]), 100)
    assert changes == [(5, 0.0, 1), (6, 1.0, 3)]
    assert archive.actions(6).tolist() == [0, 1, 2]  # the log holds the steps to it
    assert archive.found_at[archive.row(6)] == 100
    assert archive.chosen[0] == 1 and archive.chosen_since_new[0] == 0  # it found new cells
    # an equal score in more steps is not better: nothing changes
    assert update_archive(archive, rows, _batch([0], [2], [5], [0.0]), 200) == []


def test_seen_counts_one_visit_per_rollout():
    archive = Archive()
    archive.add_start(0, b"s")
    archive.offer(5, 0.0, 1, b"s", -1)
    count_seen(archive, np.array([[5, 5, 0], [9, 5, 5]]), np.ones((2, 3), bool))
    assert archive.seen[archive.row(5)] == 2  # twice in the first rollout: one visit
    assert archive.seen[archive.row(0)] == 1  # 9 is not in the archive: not counted


@pytest.mark.parametrize(("after_iteration", "seen"), [(True, 0), (False, 1)])
def test_stored_cells_counters_restart_after_the_iteration_or_at_the_store(after_iteration, seen):
    weights = SelectionWeights(reset_on_improve=True, reset_after_iteration=after_iteration)
    archive = Archive(weights)
    archive.add_start(0, b"start")
    # the rollout stores cell 5 at its second step and visits it after: one visit counted
    update_archive(archive, np.array([0]), _batch([0], [1], [5], [0.0]), 100)
    assert archive.seen[archive.row(5)] == seen
    assert archive.seen[archive.row(0)] == 1  # not stored this iteration: its visit counts
