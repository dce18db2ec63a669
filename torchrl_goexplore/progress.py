"""What the exploration progress bar shows, from the collector's statistics."""

from __future__ import annotations

from typing import Any

__all__ = ["best_score", "explore_postfix"]


def best_score(stats: dict[str, Any]) -> float:
    """The best score found: of a cell, or at the end of an episode (``summary.json``'s
    ``max_cell_score`` and ``max_score``), 0 before any.

    On Fetch the success reward ends the episode, so a success shows only in ``max_score``.

    Examples:
        >>> best_score({"max_score": 1.0, "max_cell_score": 0.0})
        1.0
        >>> best_score({"max_score": None, "max_cell_score": None})
        0.0
    """
    scores = [stats.get(k) for k in ("max_score", "max_cell_score")]
    return max((float(s) for s in scores if s is not None), default=0.0)


def explore_postfix(stats: dict[str, Any], fetch: bool) -> dict[str, Any]:
    """The fields of the progress bar: cells, best score, rooms (when the cells know them)
    and, on Fetch, whether a success was found (an episode ended with score >= 1, the rule
    of ``summary.json``'s ``success``).

    Examples:
        >>> explore_postfix({"cells": 40, "max_score": 1.0, "max_cell_score": 0.0}, fetch=True)
        {'cells': 40, 'score': 1.0, 'success': 'yes'}
        >>> explore_postfix({"cells": 9, "max_score": None, "max_cell_score": 100.0, "rooms": 2},
        ...                 fetch=False)
        {'cells': 9, 'score': 100.0, 'rooms': 2}
    """
    out: dict[str, Any] = {"cells": stats["cells"], "score": best_score(stats)}
    if stats.get("rooms") is not None:
        out["rooms"] = stats["rooms"]
    if fetch:
        done = stats.get("max_score")
        out["success"] = "yes" if done is not None and done >= 1 else "no"
    return out
