"""The best cell of an archive: one meaning for both archives.

:func:`best_cell` is what ``Archive.best_cell`` (exploration) and ``PolicyArchive.best_cell``
(policy-based Go-Explore) return, what ``goexplore video --cell BEST`` shows and what
``goexplore evaluate --goal best`` returns to.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from torchrl_goexplore.cells.base import DONE_CELL

__all__ = ["best_cell"]


def best_cell(archive: Any, include_done: bool = False) -> int:
    """The highest-scoring cell that can be returned to; among equal scores the one with
    the longest stored trajectory (the furthest from the start at that score: with every
    score 0 the start cell would be trivial), then the first found. With ``include_done``
    the end-of-episode cell (a finished episode, a success on Fetch) when its score is
    higher than every other cell's.

    ``archive`` is either archive (anything with ``cells``, ``score`` and ``length``).

    Raises:
        ValueError: the archive holds no such cell.

    Examples:
        >>> from types import SimpleNamespace
        >>> a = SimpleNamespace(cells=np.array([5, 6, 7, DONE_CELL]),
        ...     score=np.array([1.0, 1.0, 0.0, 2.0]), length=np.array([3, 9, 20, 30]))
        >>> best_cell(a), best_cell(a, include_done=True) == DONE_CELL
        (6, True)
    """
    cells, score, length = archive.cells, archive.score, archive.length
    valid = cells != DONE_CELL
    if include_done and (~valid).any():
        if not valid.any() or score[~valid].max() > score[valid].max():
            return DONE_CELL
    rows = np.flatnonzero(valid)
    if len(rows) == 0:
        raise ValueError("the archive holds no cell to return to")
    # lexsort: the last key is the primary one; stable, so the first found wins what is left
    order = np.lexsort((-length[rows], -score[rows]))
    return int(cells[rows[order[0]]])
