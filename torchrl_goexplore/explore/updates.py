"""What an exploration iteration's candidates do to the archive (Algorithm 1, lines 9-20).

Candidates (states whose cell a worker found new or better, with their snapshots) are
offered to the archive in the order they were reached; the trajectory log grows by the steps
that lead to stored cells (once per rollout step); finished episodes are recorded where a
score threshold asks for them; the selected cells' chosen counters and every visited cell's
seen counter are updated.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from torchrl_goexplore.archive import Archive

__all__ = ["count_seen", "update_archive"]


def update_archive(
    archive: Archive,
    rows: np.ndarray,
    batch: dict[str, Any],
    frames: int,
    record_finished_min_score: float | None = None,
) -> list[tuple[int, float, int]]:
    """Merges a batch (:func:`~torchrl_goexplore.explore.batches.merge_results`) of the
    rollouts from ``rows`` into ``archive``; returns the ``(cell, score, length)`` stored.

    Args:
        archive: the archive, updated in place.
        rows: the archive rows the rollouts started from.
        batch: the merged results of the iteration.
        frames: the frame count the stored cells are stamped with.
        record_finished_min_score: also record every finished episode scoring at least
            this (``None``: none).
    """
    log = archive.log
    start_score = archive.score[rows].copy()
    start_length = archive.length[rows].copy()
    last_entry = archive.traj_entry[rows].copy()
    appended = np.full(len(rows), -1, dtype=np.int64)  # last rollout step already in the log
    found_new = np.zeros(len(rows), dtype=bool)
    changes: list[tuple[int, float, int]] = []
    actions, rewards = batch["actions"], batch["rewards"]

    def extend_log(env: int, t: int) -> int:
        """Appends rollout ``env``'s steps up to ``t`` (once); returns the entry of ``t``."""
        if t > appended[env]:
            lo = appended[env] + 1
            last_entry[env] = log.append_chain(
                int(last_entry[env]), actions[env, lo : t + 1], rewards[env, lo : t + 1]
            )
            appended[env] = t
        return int(last_entry[env])

    order = np.lexsort((batch["cand_step"], batch["cand_env"]))
    for j in order:
        env, t = int(batch["cand_env"][j]), int(batch["cand_step"][j])
        cell = int(batch["cand_cell"][j])
        score, length = float(batch["cand_score"][j]), int(batch["cand_length"][j])
        if not archive.would_accept(cell, score, length):
            continue
        entry = extend_log(env, t)
        is_new = cell not in archive
        if archive.offer(cell, score, length, batch["cand_snapshots"][j], entry, frames):
            changes.append((cell, score, length))
            found_new[env] |= is_new
    if record_finished_min_score is not None:
        for env, t in zip(*np.nonzero(batch["done"])):
            score = float(start_score[env] + rewards[env, : t + 1].sum(dtype=np.float64))
            if score < record_finished_min_score:
                continue
            entry = extend_log(int(env), int(t))
            archive.add_finished(entry, score, int(start_length[env] + t + 1))
    archive.mark_chosen(rows, found_new)
    count_seen(archive, batch["cells"], batch["valid"])
    weights = archive.weights
    if weights.reset_on_improve and weights.reset_after_iteration and changes:
        # as the reference does: cells stored this iteration start again from zero
        # counts, including the visits of the rollouts that stored them
        archive.reset_counters(np.unique([c for c, _, _ in changes]))
    return changes


def count_seen(archive: Archive, cells: np.ndarray, valid: np.ndarray) -> None:
    """Adds one visit to each archived cell per rollout that reached it (``cells[b, t]``
    where ``valid``)."""
    sentinel = np.iinfo(np.int64).min
    s = np.sort(np.where(valid, cells, sentinel), axis=1)
    first = np.ones_like(s, dtype=bool)
    first[:, 1:] = s[:, 1:] != s[:, :-1]
    first &= s != sentinel
    keys, counts = np.unique(s[first], return_counts=True)
    present = np.fromiter((int(k) in archive for k in keys), dtype=bool, count=len(keys))
    archive.add_seen(keys[present], counts[present])
