"""How a :class:`~torchrl_goexplore.policy_explore.goals.PolicyArchive` holds its cells
and open episodes, and how they become flat arrays and come back (its state dict and file).

The arrays are ragged lists stored as ``values`` plus ``offsets`` (:func:`offsets`); a
file whose offsets do not fit its values is refused naming the array. The kept actions
(``cell_actions``, ``episode_actions``) are one integer a step, ``int64 [M]``, for discrete
actions, and one vector a step, ``float64 [M, action_dim]``, for continuous ones
(:func:`as_actions`): ``float64`` holds a ``float32`` action exactly, so a replay executes
the very action stored.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from torchrl_goexplore.archive.io import ArchiveError, read_npz_file
from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.policy_explore.goals.trajectory import CellTrajectory

__all__ = [
    "ARRAYS",
    "Columns",
    "Episode",
    "actions_from",
    "as_actions",
    "check_offsets",
    "columns_from",
    "concat",
    "concat_actions",
    "episodes_from",
    "offsets",
    "read_policy_archive_file",
    "read_state",
    "split",
    "state_arrays",
]


#: The state-dict arrays and their dtypes (the kept actions': discrete ones').
ARRAYS = {
    "keys": np.int64,
    "score": np.float64,
    "length": np.int64,
    "action_count": np.int64,
    "found_at": np.int64,
    "traj_offsets": np.int64,
    "traj_cells": np.int64,
    "traj_actions": np.int64,
    "episode_rows": np.int64,
    "episode_score": np.float64,
    "episode_offsets": np.int64,
    "episode_cells": np.int64,
    "episode_states": np.int64,
    "keeps_actions": np.int64,
    "cell_action_offsets": np.int64,
    "cell_actions": np.int64,
    "episode_action_offsets": np.int64,
    "episode_actions": np.int64,
    "frames": np.int64,
    "improvements": np.int64,
}


@dataclass
class Episode:
    """The episode of one row so far: runs of equal consecutive cells, states in each."""

    cells: list[int]
    states: list[int]
    score: float = 0.0
    length: int = 0  # actions taken
    actions: list[Any] = field(default_factory=list)  # kept with an action key

    @property
    def cell(self) -> int:
        return self.cells[-1]

    def append(self, cell: int, score: float, action: Any = None) -> None:
        if action is not None:
            self.actions.append(action)
        if cell == self.cells[-1]:
            self.states[-1] += 1
        else:
            self.cells.append(cell)
            self.states.append(1)
        self.score = score
        self.length += 1

    def trajectory(self) -> CellTrajectory:
        # the last state has no action taken from it yet
        actions = np.array(self.states, dtype=np.int64)
        actions[-1] -= 1
        return CellTrajectory(np.array(self.cells, dtype=np.int64), actions)


@dataclass
class Columns:
    """One entry per cell, as lists: the update touches them one scalar at a time."""

    keys: list[int] = field(default_factory=list)
    score: list[float] = field(default_factory=list)
    length: list[int] = field(default_factory=list)
    action_count: list[int] = field(default_factory=list)
    found_at: list[int] = field(default_factory=list)
    trajectory: list[CellTrajectory] = field(default_factory=list)
    actions: list[np.ndarray] = field(default_factory=list)  # empty without an action key


def as_actions(values: Sequence[Any] | np.ndarray, action_dim: int | None) -> np.ndarray:
    """Kept actions in their layout: ``int64 [n]`` (``action_dim`` ``None``: discrete) or
    ``float64 [n, action_dim]``.

    Examples:
        >>> as_actions([3, 1], None).tolist(), as_actions([], 2).shape
        ([3, 1], (0, 2))
    """
    if action_dim is None:
        return np.asarray(values, dtype=np.int64).reshape(-1)
    return np.asarray(values, dtype=np.float64).reshape(-1, action_dim)


def concat_actions(parts: list[Any], action_dim: int | None) -> np.ndarray:
    """The runs of kept actions ``parts``, one after the other, in their layout."""
    if not parts:
        return as_actions([], action_dim)
    return np.concatenate([as_actions(p, action_dim) for p in parts])


def offsets(lengths: list[int]) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths, dtype=np.int64)]).astype(np.int64)


def concat(parts: list[np.ndarray]) -> np.ndarray:
    return np.concatenate(parts).astype(np.int64) if parts else np.zeros(0, dtype=np.int64)


def check_offsets(name: str, offsets: np.ndarray, count: int, total: int) -> None:
    if offsets.shape != (count + 1,) or offsets[0] != 0 or offsets[-1] != total:
        raise ValueError(f"state[{name!r}] must be {count + 1} offsets from 0 to {total}")
    if (np.diff(offsets) < 1).any():
        raise ValueError(f"state[{name!r}] must be increasing (no empty trajectory)")


def split(name: str, offsets: np.ndarray, values: np.ndarray, count: int) -> list[np.ndarray]:
    """``values`` cut at ``offsets`` into ``count`` runs (empty runs allowed)."""
    if offsets.shape != (count + 1,) or offsets[0] != 0 or offsets[-1] != len(values):
        raise ValueError(f"state[{name!r}] must be {count + 1} offsets from 0 to {len(values)}")
    if (np.diff(offsets) < 0).any():
        raise ValueError(f"state[{name!r}] must not decrease")
    return [values[offsets[i] : offsets[i + 1]] for i in range(count)]


def _check_actions(name: str, values: np.ndarray, action_dim: int | None) -> None:
    if action_dim is None:
        if values.ndim != 1 or (values < 0).any():
            raise ValueError(f"state[{name!r}] must be actions >= 0, [M]")
    elif values.ndim != 2 or values.shape[1] != action_dim or not np.isfinite(values).all():
        raise ValueError(
            f"state[{name!r}] must be finite action vectors [M, {action_dim}], got shape "
            f"{list(values.shape)}"
        )


def actions_from(
    arrays: dict[str, np.ndarray],
    columns: Columns,
    episodes: dict[int, Episode],
    keeps: bool,
    action_dim: int | None = None,
) -> None:
    """Fills the kept actions of ``columns`` and ``episodes`` (checked against lengths and
    the layout of ``action_dim``)."""
    for name in ("cell_actions", "episode_actions"):
        _check_actions(name, arrays[name], action_dim)
    n = len(columns.keys)
    cell_runs = split(
        "cell_action_offsets", arrays["cell_action_offsets"], arrays["cell_actions"], n
    )
    rows = sorted(episodes)
    runs = split(
        "episode_action_offsets",
        arrays["episode_action_offsets"],
        arrays["episode_actions"],
        len(rows),
    )
    if not keeps:
        if len(arrays["cell_actions"]) or len(arrays["episode_actions"]):
            raise ValueError("the state holds actions but does not keep them")
        columns.actions.extend(as_actions([], action_dim) for _ in range(n))
        return
    for row, run in enumerate(cell_runs):
        if len(run) != columns.length[row]:
            raise ValueError(
                f"cell {columns.keys[row]} has {len(run)} actions for a length of "
                f"{columns.length[row]}"
            )
        run = run.copy()
        run.flags.writeable = False
        columns.actions.append(run)
    for b, run in zip(rows, runs):
        if len(run) != episodes[b].length:
            raise ValueError(f"the episode of row {b} has {len(run)} actions for its length")
        episodes[b].actions = run.tolist()


def columns_from(arrays: dict[str, np.ndarray]) -> Columns:
    keys = arrays["keys"]
    n = len(keys)
    if keys.ndim != 1 or len(np.unique(keys)) != n:
        raise ValueError("state['keys'] must be distinct cell keys [N]")
    for name in ("score", "length", "action_count", "found_at"):
        if arrays[name].shape != (n,):
            raise ValueError(f"state[{name!r}] must have one value per cell ({n})")
    for name in ("length", "action_count", "found_at"):
        if (arrays[name] < 0).any():
            raise ValueError(f"state[{name!r}] must be >= 0")
    offsets, cells, actions = arrays["traj_offsets"], arrays["traj_cells"], arrays["traj_actions"]
    if cells.ndim != 1 or actions.shape != cells.shape:
        raise ValueError("state['traj_cells'] and state['traj_actions'] must be [M] alike")
    check_offsets("traj_offsets", offsets, n, len(cells))
    trajectories = []
    for row in range(n):
        span = slice(offsets[row], offsets[row + 1])
        traj = CellTrajectory(cells[span], actions[span])
        if traj.final_cell != keys[row] or traj.total_actions != arrays["length"][row]:
            raise ValueError(
                f"the trajectory of cell {int(keys[row])} ends in {traj.final_cell} after "
                f"{traj.total_actions} actions, its length is {int(arrays['length'][row])}"
            )
        trajectories.append(traj)
    return Columns(
        keys=keys.tolist(),
        score=arrays["score"].tolist(),
        length=arrays["length"].tolist(),
        action_count=arrays["action_count"].tolist(),
        found_at=arrays["found_at"].tolist(),
        trajectory=trajectories,
    )


def episodes_from(arrays: dict[str, np.ndarray]) -> dict[int, Episode]:
    rows, scores = arrays["episode_rows"], arrays["episode_score"]
    offsets, cells, states = (
        arrays["episode_offsets"],
        arrays["episode_cells"],
        arrays["episode_states"],
    )
    e = len(rows)
    if rows.ndim != 1 or len(np.unique(rows)) != e or (rows < 0).any():
        raise ValueError("state['episode_rows'] must be distinct rows >= 0")
    if scores.shape != (e,):
        raise ValueError(f"state['episode_score'] must have one value per episode ({e})")
    if cells.ndim != 1 or states.shape != cells.shape or (states < 1).any():
        raise ValueError("state['episode_cells'] and state['episode_states'] (>= 1) must be [M]")
    check_offsets("episode_offsets", offsets, e, len(cells))
    known = set(arrays["keys"].tolist())
    episodes = {}
    for i in range(e):
        span = slice(offsets[i], offsets[i + 1])
        run_cells, run_states = cells[span].tolist(), states[span].tolist()
        if run_cells[-1] not in known or run_cells[-1] == DONE_CELL:
            raise ValueError(f"the episode of row {int(rows[i])} is in an unknown cell")
        if any(a == b for a, b in zip(run_cells, run_cells[1:])):
            raise ValueError(f"the episode of row {int(rows[i])} repeats a run of cells")
        length = sum(run_states) - 1
        episodes[int(rows[i])] = Episode(run_cells, run_states, float(scores[i]), length)
    return episodes


def state_arrays(
    columns: Columns,
    episodes: dict[int, Episode],
    keeps_actions: bool,
    frames: int,
    improvements: int,
    action_dim: int | None = None,
) -> dict[str, np.ndarray]:
    """The arrays of :data:`ARRAYS`: the cells and their trajectories, the open episodes of
    the batch rows in ``episodes``, the counters, and the kept actions in the layout of
    ``action_dim`` (:func:`as_actions`)."""
    trajs = columns.trajectory
    rows = sorted(episodes)
    open_episodes = [episodes[b] for b in rows]
    return {
        "keys": np.array(columns.keys, dtype=np.int64),
        "score": np.array(columns.score, dtype=np.float64),
        "length": np.array(columns.length, dtype=np.int64),
        "action_count": np.array(columns.action_count, dtype=np.int64),
        "found_at": np.array(columns.found_at, dtype=np.int64),
        "traj_offsets": offsets([len(t) for t in trajs]),
        "traj_cells": concat([t.cells for t in trajs]),
        "traj_actions": concat([t.actions for t in trajs]),
        "episode_rows": np.array(rows, dtype=np.int64),
        "episode_score": np.array([e.score for e in open_episodes], dtype=np.float64),
        "episode_offsets": offsets([len(e.cells) for e in open_episodes]),
        "episode_cells": concat([np.array(e.cells, dtype=np.int64) for e in open_episodes]),
        "episode_states": concat([np.array(e.states, dtype=np.int64) for e in open_episodes]),
        "keeps_actions": np.array(int(keeps_actions), dtype=np.int64),
        "cell_action_offsets": offsets([len(a) for a in columns.actions]),
        "cell_actions": concat_actions(list(columns.actions), action_dim),
        "episode_action_offsets": offsets([len(e.actions) for e in open_episodes]),
        "episode_actions": concat_actions([e.actions for e in open_episodes], action_dim),
        "frames": np.array(frames, dtype=np.int64),
        "improvements": np.array(improvements, dtype=np.int64),
    }


def read_state(
    state: dict[str, Any],
    keeps_actions: bool,
    action_key: Any = None,
    action_dim: int | None = None,
) -> tuple[Columns, dict[int, Episode], int, int]:
    """The columns, open episodes, frames and improvements of :func:`state_arrays`.

    Raises:
        ValueError: an array missing, of the wrong dtype or inconsistent, a state that
            keeps actions where the archive keeps none (or the other way round; the message
            names ``action_key``), or kept actions of another layout than ``action_dim``'s.
    """
    missing = sorted(set(ARRAYS) - set(state))
    if missing:
        raise ValueError(f"state lacks the arrays {missing}")
    dtypes = dict(ARRAYS)
    if action_dim is not None:
        dtypes.update(cell_actions=np.float64, episode_actions=np.float64)
    arrays = {}
    for name, dtype in dtypes.items():
        value = np.asarray(state[name])
        kind = "f" if dtype is np.float64 else "iu"
        if value.dtype.kind not in kind:
            raise ValueError(f"state[{name!r}] must be {np.dtype(dtype)}, got {value.dtype}")
        arrays[name] = value.astype(dtype)
    if arrays["keeps_actions"].shape != () or bool(arrays["keeps_actions"]) != keeps_actions:
        stored = "keeps" if bool(arrays["keeps_actions"].reshape(-1)[:1].sum()) else "keeps no"
        raise ValueError(
            f"the state {stored} actions and this archive "
            f"{'keeps' if keeps_actions else 'keeps no'} actions (action_key={action_key!r})"
        )
    columns = columns_from(arrays)
    episodes = episodes_from(arrays)
    actions_from(arrays, columns, episodes, keeps_actions, action_dim)
    for name in ("frames", "improvements"):
        if arrays[name].shape != () or arrays[name] < 0:
            raise ValueError(f"state[{name!r}] must be one count >= 0, got {arrays[name]}")
    return columns, episodes, int(arrays["frames"]), int(arrays["improvements"])


def read_policy_archive_file(path: Path, kind: str, version: int) -> dict[str, np.ndarray]:
    """The arrays of a policy archive file of ``kind`` and format ``version``.

    Raises:
        ArchiveError: a file that is not one (missing, truncated, corrupt, another kind or
            format version), naming it.
    """
    meta, arrays = read_npz_file(path, "policy archive")
    if meta.get("kind") != kind:
        raise ArchiveError(
            f"{path} is not a policy archive written by torchrl-goexplore "
            f"(kind {meta.get('kind')!r})"
        )
    if meta.get("format_version") != version:
        raise ArchiveError(
            f"policy archive format version {meta.get('format_version')} at {path}; "
            f"this library reads version {version}"
        )
    return arrays
