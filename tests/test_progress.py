"""The exploration progress bar agrees with summary.json."""

from __future__ import annotations

import numpy as np

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.progress import explore_postfix


def test_fetch_success_shows_after_the_episode_ends():
    # as on Fetch: the success reward ends the episode, so no cell ever holds score 1
    archive = Archive(action_shape=(4,), action_dtype=np.float32)
    archive.add_start(1, b"")
    entry = archive.log.append_chain(-1, np.zeros((3, 4), np.float32), np.array([0, 0, 1.0]))
    archive.offer(2, 0.0, 2, b"", entry)
    assert explore_postfix(archive.stats(), fetch=True) == {
        "cells": 2,
        "score": 0.0,
        "success": "no",
    }
    archive.offer(DONE_CELL, 1.0, 3, b"", entry)
    stats = archive.stats()
    assert stats["max_cell_score"] == 0.0 and stats["max_score"] == 1.0
    assert explore_postfix(stats, fetch=True) == {"cells": 2, "score": 1.0, "success": "yes"}


def test_atari_best_score_is_the_best_of_cells_and_episodes():
    stats = {"cells": 5, "max_score": 100.0, "max_cell_score": 400.0, "rooms": 3}
    assert explore_postfix(stats, fetch=False) == {"cells": 5, "score": 400.0, "rooms": 3}
