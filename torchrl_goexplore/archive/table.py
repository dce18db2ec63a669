"""The Go-Explore archive: one row per cell, columns as numpy arrays, trajectories as a log.

Per cell it keeps the simulator snapshot (bytes, trimmed of padding), the score and the
trajectory length of the best way found to reach it, the seen / chosen / chosen-since-new
counters and a link into :class:`~torchrl_goexplore.archive.log.TrajectoryLog`, a
pointer-linked log of ``(parent, action, reward)`` entries in which every step is stored
once, however many cells share it as a prefix.

``ISBETTER`` (Supplementary Algorithm 1, line 23): a higher score, or an equal score and a
shorter trajectory. The virtual end-of-episode cell (:data:`~torchrl_goexplore.cells.DONE_CELL`,
SI 16) follows the same rule, keeps the best finished score and is never selected.

Which cells are selected is the business of a selection rule
(:mod:`~torchrl_goexplore.archive.selection`), and files that of
:mod:`~torchrl_goexplore.archive.io`.
"""

from __future__ import annotations

import os
import warnings
from typing import Any

import numpy as np

from torchrl_goexplore.archive.best import best_cell
from torchrl_goexplore.archive.io import (
    CELL_COLUMNS,
    ArchiveError,
    archive_arrays,
    archive_meta,
    fill_archive,
    read_archive_file,
    write_archive_file,
)
from torchrl_goexplore.archive.log import TrajectoryLog, _Growable
from torchrl_goexplore.archive.selection import SelectionRule, SelectionWeights
from torchrl_goexplore.archive.stats import archive_stats
from torchrl_goexplore.cells.base import DONE_CELL

__all__ = ["Archive", "is_better"]


def _column(name: str, doc: str) -> property:
    """A read-only view of one of the archive's per-cell columns."""
    return property(lambda self: self._columns[name].view(), doc=doc)


def is_better(score: float, length: int, old_score: float, old_length: int) -> bool:
    """ISBETTER: a higher score, or the same score reached in fewer steps.

    Examples:
        >>> is_better(10, 50, 0, 10), is_better(10, 5, 10, 8), is_better(10, 8, 10, 8)
        (True, True, False)
    """
    return score > old_score or (score == old_score and length < old_length)


class Archive:
    """Cells -> (snapshot, score, length, counters, trajectory link).

    Args:
        weights: the selection rule (:class:`SelectionWeights`).
        max_cells: cap on the number of cells (the end-of-episode row is not one); new cells
            beyond it are refused (counted in ``stats()["refused_cells"]``), improvements of
            known cells still apply.
        max_snapshot_bytes: cap on the bytes of stored snapshots, same policy.
        action_shape, action_dtype: layout of actions in the trajectory log.
        fields_fn: decodes keys into named fields (``CellRepresentation.decode``), used by
            the domain weights and the statistics.

    Examples:
        >>> import numpy as np
        >>> archive = Archive()
        >>> archive.add_start(cell=7, snapshot=b"s0")
        0
        >>> archive.offer(cell=8, score=1.0, length=3, snapshot=b"s1", traj_entry=2)
        True
        >>> archive.offer(cell=8, score=1.0, length=5, snapshot=b"s2", traj_entry=4)
        False
        >>> len(archive), float(archive.score[archive.row(8)])
        (2, 1.0)
        >>> archive.sample(4, np.random.default_rng(0)).shape
        (4,)
    """

    def __init__(
        self,
        weights: SelectionWeights | None = None,
        max_cells: int | None = None,
        max_snapshot_bytes: int | None = None,
        action_shape: tuple[int, ...] = (),
        action_dtype: Any = np.int64,
        fields_fn: Any = None,
    ) -> None:
        if max_cells is not None and max_cells < 1:
            raise ValueError(f"max_cells must be >= 1 or None, got {max_cells}")
        if max_snapshot_bytes is not None and max_snapshot_bytes < 1:
            raise ValueError(f"max_snapshot_bytes must be >= 1 or None, got {max_snapshot_bytes}")
        self.weights = weights or SelectionWeights()
        self.max_cells = max_cells
        self.max_snapshot_bytes = max_snapshot_bytes
        self.fields_fn = fields_fn
        self.log = TrajectoryLog(action_shape, action_dtype)
        self._index: dict[int, int] = {}
        # one growable column per name of the archive file's per-cell arrays
        self._columns = {
            name: _Growable(np.float64 if name == "score" else np.int64) for name in CELL_COLUMNS
        }
        self.keys = self._columns["keys"]
        self._score, self._length = self._columns["score"], self._columns["length"]
        self._seen, self._chosen = self._columns["seen"], self._columns["chosen"]
        self._since_new = self._columns["chosen_since_new"]
        self._traj, self._found_at = self._columns["traj_entry"], self._columns["found_at"]
        self.snapshots: list[bytes] = []
        self.snapshot_bytes = 0
        # finished episodes kept beside the end-of-episode cell: (log entry, score, length)
        self._finished = {
            "entry": _Growable(np.int64),
            "score": _Growable(np.float64),
            "length": _Growable(np.int64),
        }
        self.refused_cells = 0
        self.improvements = 0
        self.user_metadata: dict[str, Any] = {}
        self._warned_cap = False

    # -- columns ---------------------------------------------------------------------
    def __len__(self) -> int:
        return self.keys.size

    def __contains__(self, cell: int) -> bool:
        return int(cell) in self._index

    def row(self, cell: int) -> int:
        """Row index of ``cell`` (KeyError if absent)."""
        return self._index[int(cell)]

    score = _column("score", "Best score reached in each cell.")
    length = _column("length", "Trajectory length (steps) of the best entry of each cell.")
    seen = _column("seen", "Number of rollouts in which each cell was seen.")
    chosen = _column("chosen", "Number of times each cell was selected.")
    chosen_since_new = _column(
        "chosen_since_new", "Selections since the cell last led to a new cell."
    )
    traj_entry = _column(
        "traj_entry", "Trajectory-log entry of the step that reached each cell (-1: start)."
    )
    found_at = _column("found_at", "Frame count at which each cell was first found.")
    cells = _column("keys", "Cell key of each row.")

    # -- building --------------------------------------------------------------------
    def _append(self, cell: int, score: float, length: int, snapshot: bytes, traj: int, t: int):
        row = self.keys.size
        self._index[int(cell)] = row
        values = {"keys": cell, "score": score, "length": length, "traj_entry": traj, "found_at": t}
        for name, col in self._columns.items():
            col.extend(np.array([values.get(name, 0)], dtype=col.data.dtype))
        self.snapshots.append(snapshot)
        self.snapshot_bytes += len(snapshot)
        return row

    def add_start(self, cell: int, snapshot: bytes) -> int:
        """Adds the starting cell (score 0, length 0, empty trajectory)."""
        if int(cell) in self._index:
            raise ValueError(f"cell {cell} already in the archive")
        return self._append(cell, 0.0, 0, snapshot, -1, 0)

    def would_accept(self, cell: int, score: float, length: int) -> bool:
        """Whether :meth:`offer` would store this (new, or ISBETTER than the stored entry)."""
        row = self._index.get(int(cell))
        if row is None:
            return True
        return is_better(score, length, self._score.data[row], self._length.data[row])

    def offer(
        self,
        cell: int,
        score: float,
        length: int,
        snapshot: bytes,
        traj_entry: int,
        found_at: int = 0,
    ) -> bool:
        """Stores the state if the cell is new or the state ISBETTER; returns whether stored."""
        cell = int(cell)
        row = self._index.get(cell)
        if row is None:
            # the end-of-episode row is not a cell: it neither counts nor is refused
            cells = len(self) - (DONE_CELL in self._index)
            full = cell != DONE_CELL and self.max_cells is not None and cells >= self.max_cells
            over = (
                self.max_snapshot_bytes is not None
                and self.snapshot_bytes + len(snapshot) > self.max_snapshot_bytes
            )
            if full or over:
                self.refused_cells += 1
                if not self._warned_cap:
                    warnings.warn(
                        "archive cap reached (max_cells / max_snapshot_bytes): new cells are "
                        "refused from now on, see stats()['refused_cells']",
                        stacklevel=2,
                    )
                    self._warned_cap = True
                return False
            self._append(cell, score, length, snapshot, traj_entry, found_at)
            return True
        if not is_better(score, length, self._score.data[row], self._length.data[row]):
            return False
        self._score.data[row] = score
        self._length.data[row] = length
        self._traj.data[row] = traj_entry
        self.snapshot_bytes += len(snapshot) - len(self.snapshots[row])
        self.snapshots[row] = snapshot
        self.improvements += 1
        if self.weights.reset_on_improve:
            self.reset_counters(np.array([cell]))
        return True

    def reset_counters(self, cells: np.ndarray) -> None:
        """Sets the seen / chosen / chosen-since-new counters of ``cells`` (in the archive) to 0."""
        rows = np.fromiter((self._index[int(c)] for c in cells), dtype=np.int64, count=len(cells))
        self._seen.data[rows] = 0
        self._chosen.data[rows] = 0
        self._since_new.data[rows] = 0

    def add_finished(self, traj_entry: int, score: float, length: int) -> None:
        """Keeps a finished episode (e.g. every success on robotics) for demonstrations."""
        for name, value in (("entry", traj_entry), ("score", score), ("length", length)):
            col = self._finished[name]
            col.extend(np.array([value], dtype=col.data.dtype))

    @property
    def finished(self) -> dict[str, np.ndarray]:
        """Finished episodes kept by :meth:`add_finished`: ``entry``, ``score``, ``length``."""
        return {name: col.view() for name, col in self._finished.items()}

    def add_seen(self, cells: np.ndarray, counts: np.ndarray | None = None) -> None:
        """Adds to the seen counters (``cells`` must be in the archive)."""
        rows = np.fromiter((self._index[int(c)] for c in cells), dtype=np.int64, count=len(cells))
        if counts is None:
            counts = np.ones(len(rows), dtype=np.int64)
        np.add.at(self._seen.data, rows, counts)

    # -- selection -------------------------------------------------------------------
    def fields(self) -> dict[str, np.ndarray]:
        """Decoded fields of every row (``{}`` without ``fields_fn``)."""
        if self.fields_fn is None:
            return {}
        return self.fields_fn(self.cells)

    def selection_weights(self) -> np.ndarray:
        """Unnormalised selection weight of every row (0 for the end-of-episode cell)."""
        return self.weights(self)

    def sample(self, k: int, rng: np.random.Generator) -> np.ndarray:
        """Draws ``k`` cells with replacement, proportionally to the selection weights.

        Returns:
            The cell keys, ``int64 [k]`` (:meth:`rows` gives their rows).
        """
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        w = self.selection_weights()
        total = w.sum()
        if not total > 0:
            raise RuntimeError("no selectable cell in the archive (only the end-of-episode cell)")
        return self.cells[rng.choice(len(w), size=k, p=w / total)]

    def rows(self, cells: np.ndarray) -> np.ndarray:
        """The rows of ``cells``, ``int64`` of their shape.

        Raises:
            KeyError: a cell is not in the archive.
        """
        keys = np.asarray(cells, dtype=np.int64)
        return np.array([self.row(k) for k in keys.reshape(-1)], dtype=np.int64).reshape(keys.shape)

    def mark_chosen(self, rows: np.ndarray, found_new: np.ndarray | None = None) -> None:
        """Counts a selection of ``rows``; rows whose rollout found a new cell reset
        ``chosen_since_new``."""
        np.add.at(self._chosen.data, rows, 1)
        np.add.at(self._since_new.data, rows, 1)
        if found_new is not None:
            self._since_new.data[rows[found_new]] = 0

    # -- queries ---------------------------------------------------------------------
    @property
    def done_score(self) -> float | None:
        """Best score at the end of an episode (the end-of-episode cell), None if none yet."""
        row = self._index.get(DONE_CELL)
        return None if row is None else float(self._score.data[row])

    def best_cell(self, include_done: bool = False) -> int:
        """:func:`~torchrl_goexplore.archive.best.best_cell` of this archive."""
        return best_cell(self, include_done)

    def actions_and_rewards(self, cell: int) -> tuple[np.ndarray, np.ndarray]:
        """Actions and rewards of the best known trajectory to ``cell`` (replayed from the
        start they reach it)."""
        return self.log.trajectory(int(self.traj_entry[self.row(cell)]))

    def actions(self, cell: int) -> np.ndarray:
        """The actions of the best known trajectory to ``cell``, as ``PolicyArchive.actions``."""
        return self.actions_and_rewards(cell)[0]

    def nbytes(self) -> int:
        """Approximate memory: snapshots, columns, index and trajectory log."""
        growables = [*self._columns.values(), *self._finished.values()]
        per_row = 33 + 8 + 100  # bytes object header + list slot, index entry with two ints
        return (
            self.snapshot_bytes
            + per_row * len(self)
            + self.log.nbytes()
            + sum(c.nbytes() for c in growables)
        )

    def stats(self) -> dict[str, Any]:
        """Cells, best scores, refused cells, memory, and rooms / levels when the cells know
        them (:func:`~torchrl_goexplore.archive.stats.archive_stats`)."""
        return archive_stats(self)

    # -- persistence -----------------------------------------------------------------
    def state(self) -> dict[str, np.ndarray]:
        """All columns, the snapshots and the trajectory log as numpy arrays."""
        return archive_arrays(self)

    def state_dict(self) -> dict[str, Any]:
        """The archive in memory: ``meta`` (a JSON-able dict) and ``arrays`` (numpy).

        Examples:
            >>> a = Archive()
            >>> _ = a.add_start(3, b"s")
            >>> b = Archive.from_state_dict(a.state_dict())
            >>> b.cells.tolist(), b.snapshots
            ([3], [b's'])
        """
        meta = archive_meta(self, self.user_metadata)
        return {"meta": meta, "arrays": self.state()}

    @classmethod
    def from_state_dict(cls, state: dict[str, Any], fields_fn: Any = None) -> Archive:
        """The archive of :meth:`state_dict`."""
        return cls._from_arrays(state["arrays"], state["meta"], fields_fn)

    def save(self, path: str | os.PathLike, metadata: dict[str, Any] | None = None) -> None:
        """Writes the archive to ``path`` (``.npz``) atomically (see :mod:`.io`)."""
        write_archive_file(path, archive_meta(self, metadata), self.state())

    @classmethod
    def load(
        cls, path: str | os.PathLike, fields_fn: Any = None, weights: SelectionRule | None = None
    ) -> Archive:
        """Reads an archive written by :meth:`save`, with ``weights`` as its selection rule
        (default: the rule the file names, known once its module is imported; a task's rule
        comes with :mod:`torchrl_goexplore.tasks`).

        Raises:
            ArchiveError: no file at ``path``, or one that is empty, truncated, corrupt
                (zip checksums), of another format version or lacking a column; the message
                names the file.
        """
        meta, arrays = read_archive_file(path)
        try:
            return cls._from_arrays(arrays, meta, fields_fn, weights)
        except (ValueError, TypeError, IndexError, KeyError) as err:
            raise ArchiveError(f"{path}: inconsistent archive ({err})") from err

    @classmethod
    def _from_arrays(
        cls,
        data: dict[str, np.ndarray],
        meta: dict[str, Any],
        fields_fn: Any,
        weights: SelectionRule | None = None,
    ) -> Archive:
        archive = cls(
            weights=weights if weights is not None else SelectionRule.from_dict(meta["weights"]),
            max_cells=meta["max_cells"],
            max_snapshot_bytes=meta["max_snapshot_bytes"],
            action_shape=tuple(meta["action_shape"]),
            action_dtype=np.dtype(meta["action_dtype"]),
            fields_fn=fields_fn,
        )
        fill_archive(archive, data, meta)
        archive._index = {int(k): i for i, k in enumerate(archive.cells)}
        return archive

    def file_columns(self) -> dict[str, _Growable]:
        """The growable arrays (per-cell columns, trajectory log, finished episodes) by
        their names in an archive file (:mod:`~torchrl_goexplore.archive.io`)."""
        log, finished = self.log, self._finished
        return {
            **self._columns,
            **{f"log_{name}": getattr(log, name) for name in ("parent", "action", "reward")},
            **{f"finished_{name}": col for name, col in finished.items()},
        }

    def rebuild(self, new_keys: np.ndarray) -> Archive:
        """A new archive where row ``i`` is re-keyed to ``new_keys[i]`` (the best entry wins
        among rows that merge; counters add up). Used when the representation changes."""
        if len(new_keys) != len(self):
            raise ValueError(f"new_keys has {len(new_keys)} entries for {len(self)} cells")
        out = Archive(
            self.weights,
            self.max_cells,
            self.max_snapshot_bytes,
            self.log.action_shape,
            self.log.action.data.dtype,
            self.fields_fn,
        )
        out.log = self.log
        out.refused_cells, out.improvements = self.refused_cells, self.improvements
        out._finished = self._finished
        order = np.lexsort((self.length, -self.score))  # best first
        for i in order:
            key = int(new_keys[i])
            row = out._index.get(key)
            if row is None:
                row = out._append(
                    key,
                    self.score[i],
                    self.length[i],
                    self.snapshots[i],
                    self.traj_entry[i],
                    self.found_at[i],
                )
            out._seen.data[row] += self.seen[i]
            out._chosen.data[row] += self.chosen[i]
            out._since_new.data[row] += self.chosen_since_new[i]
        return out
