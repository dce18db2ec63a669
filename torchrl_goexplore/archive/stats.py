"""The statistics of an exploration archive: cells, best scores, memory, rooms and levels.

Rooms and levels are counted where the cell representation decodes its keys into ``room``
(and ``level``) fields, as the Atari domain cells do; other cells report cells and scores.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from torchrl_goexplore.cells.base import DONE_CELL

__all__ = ["CountedArchive", "archive_stats", "room_stats"]


class CountedArchive(Protocol):
    """What the statistics read of an :class:`~torchrl_goexplore.archive.Archive`."""

    cells: np.ndarray
    score: np.ndarray
    refused_cells: int

    def nbytes(self) -> int:
        """Approximate memory (bytes)."""

    def fields(self) -> dict[str, np.ndarray]:
        """The decoded fields of every row."""


def archive_stats(archive: CountedArchive) -> dict[str, Any]:
    """``cells`` (the end-of-episode cell is not one), ``max_score`` (best finished
    episode, ``None`` if none), ``max_cell_score``, ``refused_cells``, ``archive_bytes``, and
    ``rooms``, ``levels``, ``level_rooms`` where the cells have those fields.

    Examples:
        >>> from torchrl_goexplore.archive import Archive
        >>> a = Archive()
        >>> _ = a.add_start(3, b"s")
        >>> {k: archive_stats(a)[k] for k in ("cells", "max_score", "max_cell_score")}
        {'cells': 1, 'max_score': None, 'max_cell_score': 0.0}
    """
    valid = archive.cells != DONE_CELL
    done = ~valid
    score = archive.score
    out: dict[str, Any] = {
        "cells": int(valid.sum()),
        "max_score": float(score[done].max()) if done.any() else None,
        "max_cell_score": float(score[valid].max()) if valid.any() else None,
        "refused_cells": archive.refused_cells,
        "archive_bytes": int(archive.nbytes()),
    }
    fields = archive.fields()
    if "room" in fields:
        out.update(room_stats(fields, valid))
    return out


def room_stats(fields: dict[str, np.ndarray], valid: np.ndarray) -> dict[str, int]:
    """``rooms`` and, with a ``level`` field, ``levels`` and ``level_rooms`` of the rows
    ``valid`` selects, from each row's decoded ``room`` (and ``level``).

    Examples:
        >>> fields = {"room": np.array([1, 1, 2, 0]), "level": np.array([0, 1, 0, 0])}
        >>> room_stats(fields, np.array([True, True, True, False]))
        {'rooms': 2, 'levels': 2, 'level_rooms': 3}
    """
    rooms = fields["room"][valid]
    out = {"rooms": int(len(np.unique(rooms)))}
    if "level" in fields:
        levels = fields["level"][valid]
        out["levels"] = int(levels.max()) + 1 if len(levels) else 0
        out["level_rooms"] = int(len(np.unique(levels * 256 + rooms)))
    return out
