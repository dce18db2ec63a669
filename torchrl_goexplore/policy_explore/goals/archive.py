"""PolicyArchive: the archive of policy-based Go-Explore, updated from every step (Algorithm 3).

Per cell it keeps the best score reached in it, the length (actions) of the trajectory that
reached it with that score, that trajectory as a
:class:`~torchrl_goexplore.policy_explore.goals.trajectory.CellTrajectory` (what
:meth:`~torchrl_goexplore.policy_explore.goals.transforms.GoalRewardTransform.set_goal_trajectory`
takes),
the action count ``n`` (actions taken from states in the cell, outside SIL) and the frame it
was first found at. With ``action_key`` it also keeps the actions of each cell's trajectory
(:meth:`PolicyArchive.actions`), which a SIL actor replays toward the cell (read the
action the emulator executed: after sticky actions, not the policy's): one integer a step,
or, with ``action_dim``, one vector of continuous action a step, kept exactly.

:meth:`PolicyArchive.update_from_batch` reads a collector batch ``[B, T]`` (or ``[T]``) and,
along each row's episode, applies lines 43-46 of Algorithm 3 to every step that is not a SIL
step: the cell arrived in is added when new, and its score and trajectory replaced when the
episode's is BETTER (a higher score, or the same score in fewer actions:
:func:`~torchrl_goexplore.archive.table.is_better`); the action taken counts in the cell it
was taken from. Episodes span batches: the archive keeps, per row of the batch, the score and
cell trajectory of the episode so far.

* An episode starts at a row's first step, after a step with ``("next", "done")``, at a step
  flagged ``is_init`` (TorchRL's :class:`~torchrl.envs.InitTracker`), and at the first
  non-SIL step after SIL steps. Its start cell (the root ``cell`` entry) is offered with
  score 0 and no action (line 3).
* A terminated step arrives in the virtual end-of-episode cell
  :data:`~torchrl_goexplore.cells.DONE_CELL` instead of the terminal state's cell (the
  virtual cell of SI 16; the "done" cell of the published policy-based runs): a terminal
  state cannot be continued from, so it is no goal. That row keeps the best finished score
  and its trajectory and is never selected. A truncated step arrives in its state's own
  cell, a state like any other.
* Steps masked out by the collector (``("collector", "mask")`` False) are skipped; SIL
  steps (``sil_mask`` True) are neither offered nor counted nor counted as frames (a SIL
  actor replays a stored trajectory, it explores nothing).

Selection (SELECTCELL, line 5) draws cells with weight ``1 / (1 + 0.5 n)``.
:meth:`~PolicyArchive.save` writes one versioned ``.npz`` atomically;
:meth:`~PolicyArchive.load` refuses, naming the file, anything else.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

from torchrl_goexplore.archive.best import best_cell
from torchrl_goexplore.archive.io import ArchiveError, write_archive_file
from torchrl_goexplore.archive.selection import ActionCountWeights, SelectionRule
from torchrl_goexplore.archive.table import is_better
from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.policy_explore.goals.steps import step_actions, step_column, step_flags
from torchrl_goexplore.policy_explore.goals.storage import (
    Columns,
    Episode,
    as_actions,
    read_policy_archive_file,
    read_state,
    state_arrays,
)
from torchrl_goexplore.policy_explore.goals.trajectory import CellTrajectory

__all__ = ["POLICY_ARCHIVE_FORMAT_VERSION", "PolicyArchive"]

POLICY_ARCHIVE_FORMAT_VERSION = 2
"""Version of the :meth:`PolicyArchive.save` file layout; other versions are refused."""

_KIND = "torchrl_goexplore.PolicyArchive"


class PolicyArchive:
    """Cells -> (best score, its length and cell trajectory, action count, first frame).

    Args:
        weights: the selection rule (default
            :class:`~torchrl_goexplore.archive.ActionCountWeights`: ``1 / (1 + 0.5 n)``).
        frames_per_step: frames a step counts (4 for Atari with frame skip 4); SIL steps
            count none.
        cell_key: the cell of the state an action is taken from (read at episode starts).
        next_cell_key: the cell of the state arrived in.
        reward_key: the game reward, summed along the episode into its score; use the
            env's own reward, not one a goal transform rewrote (read when ``score_key`` is
            ``None``).
        score_key: the episode's score after the step (e.g. a
            :class:`~torchrl.envs.RewardSum` of the game reward); ``None``: sum
            ``reward_key``.
        done_key: the end of an episode.
        terminated_key: the end of an episode in a terminal state (arrives in
            :data:`~torchrl_goexplore.cells.DONE_CELL`); ``None``: no end is terminal.
        is_init_key: flags the first step of an episode, used when in the batch.
        sil_key: flags SIL steps, used when in the batch.
        mask_key: the collector's mask of valid steps, used when in the batch.
        action_key: the action of each step, kept along each cell's trajectory
            (:meth:`actions`); ``None``: no actions are kept.
        action_dim: ``None``: one integer action a step (``int64 [n]`` kept, discrete
            actions); else the length of a continuous action vector (``float64
            [n, action_dim]`` kept).

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> archive = PolicyArchive()
        >>> def batch(cells, next_cells, rewards, done):  # one env, T steps
        ...     flag = lambda x: torch.tensor([x]).unsqueeze(-1)
        ...     return TensorDict({
        ...         "cell": torch.tensor([cells]),
        ...         "next": {"cell": torch.tensor([next_cells]), "reward": flag(rewards).float(),
        ...                  "done": flag(done), "terminated": flag(done)},
        ...     }, batch_size=[1, len(cells)])
        >>> archive.update_from_batch(batch([0, 0, 1], [0, 1, 2], [0, 0, 1], [0, 0, 0]))
        >>> archive.cells.tolist(), archive.score.tolist(), archive.action_count.tolist()
        ([0, 1, 2], [0.0, 0.0, 1.0], [2, 1, 0])
        >>> archive.trajectory(2)
        CellTrajectory(cells=array([0, 1, 2]), actions=array([2, 1, 0]))
        >>> # the next batch goes on with the same episode, which terminates
        >>> archive.update_from_batch(batch([2, 3], [3, 4], [0, 0], [0, 1]))
        >>> archive.cells.tolist(), float(archive.score[-1])  # -1: the end of an episode
        ([0, 1, 2, 3, -1], 1.0)
        >>> archive.selection_weights().round(3).tolist()
        [0.5, 0.667, 0.667, 0.667, 0.0]
        >>> archive.sample(3, np.random.default_rng(0)).tolist()  # never -1
        [2, 1, 0]
    """

    def __init__(
        self,
        weights: SelectionRule | None = None,
        *,
        frames_per_step: int = 1,
        cell_key: NestedKey = "cell",
        next_cell_key: NestedKey = ("next", "cell"),
        reward_key: NestedKey = ("next", "reward"),
        score_key: NestedKey | None = None,
        done_key: NestedKey = ("next", "done"),
        terminated_key: NestedKey | None = ("next", "terminated"),
        is_init_key: NestedKey = "is_init",
        sil_key: NestedKey = "sil_mask",
        mask_key: NestedKey = ("collector", "mask"),
        action_key: NestedKey | None = None,
        action_dim: int | None = None,
    ) -> None:
        if frames_per_step < 1:
            raise ValueError(f"frames_per_step must be >= 1, got {frames_per_step}")
        if action_dim is not None and (action_key is None or action_dim < 1):
            raise ValueError(
                f"action_dim must be >= 1 with an action_key (None: discrete actions), got "
                f"action_dim={action_dim}, action_key={action_key!r}"
            )
        self.weights = weights if weights is not None else ActionCountWeights()
        self.frames_per_step = int(frames_per_step)
        self.cell_key, self.next_cell_key = cell_key, next_cell_key
        self.reward_key, self.score_key = reward_key, score_key
        self.done_key, self.terminated_key = done_key, terminated_key
        self.is_init_key, self.sil_key, self.mask_key = is_init_key, sil_key, mask_key
        self.action_key, self.action_dim = action_key, action_dim
        self._clear()

    def _clear(self) -> None:
        self._columns = Columns()
        self._index: dict[int, int] = {}
        self._episodes: dict[int, Episode] = {}
        self.frames = 0
        self.improvements = 0

    # -- columns -------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._columns.keys)

    def __contains__(self, cell: object) -> bool:
        return int(cell) in self._index  # type: ignore[call-overload]

    def row(self, cell: int) -> int:
        """The row of ``cell``.

        Raises:
            KeyError: ``cell`` is not in the archive.
        """
        try:
            return self._index[int(cell)]
        except KeyError:
            raise KeyError(f"cell {int(cell)} is not in the archive") from None

    @property
    def cells(self) -> np.ndarray:
        """The key of every row, ``int64 [N]``, in the order found."""
        return np.array(self._columns.keys, dtype=np.int64)

    @property
    def score(self) -> np.ndarray:
        """The best score reached in each cell, ``float64 [N]``."""
        return np.array(self._columns.score, dtype=np.float64)

    @property
    def length(self) -> np.ndarray:
        """The actions of the trajectory that reached each cell with its score, ``int64 [N]``."""
        return np.array(self._columns.length, dtype=np.int64)

    @property
    def action_count(self) -> np.ndarray:
        """``n``: the actions taken from states in each cell outside SIL, ``int64 [N]``."""
        return np.array(self._columns.action_count, dtype=np.int64)

    @property
    def found_at(self) -> np.ndarray:
        """The frame count when each cell was first found (the frames of the steps up to
        the one that arrived in it, that one included; a start cell: the steps before),
        ``int64 [N]``."""
        return np.array(self._columns.found_at, dtype=np.int64)

    def trajectory(self, cell: int) -> CellTrajectory:
        """The stored cell trajectory to ``cell``: from the start cell of its episode to
        ``cell``, with the actions spent in each entry.

        Raises:
            KeyError: ``cell`` is not in the archive.
        """
        return self._columns.trajectory[self.row(cell)]

    def best_cell(self, include_done: bool = False) -> int:
        """:func:`~torchrl_goexplore.archive.best.best_cell` of this archive (the test's
        goal of ``evaluate --goal best``)."""
        return best_cell(self, include_done)

    def actions(self, cell: int) -> np.ndarray:
        """The actions of the stored trajectory to ``cell``, ``int64 [length]`` (or
        ``float64 [length, action_dim]``): replayed from the start of its episode they lead
        to ``cell``.

        Raises:
            KeyError: ``cell`` is not in the archive.
            RuntimeError: the archive keeps no actions (no ``action_key``).
        """
        if self.action_key is None:
            raise RuntimeError("this archive keeps no actions: construct it with action_key=")
        return self._columns.actions[self.row(cell)]

    # -- selection -----------------------------------------------------------------
    def selection_weights(self) -> np.ndarray:
        """The rule's weight of every row (0 for the end-of-episode cell)."""
        return self.weights(self)

    def sample(self, k: int, rng: np.random.Generator) -> np.ndarray:
        """Draws ``k`` cells with replacement, proportionally to :meth:`selection_weights`.

        Returns:
            The cell keys, ``int64 [k]``.

        Raises:
            ValueError: ``k < 1``.
            TypeError: ``rng`` is not a numpy ``Generator``.
            RuntimeError: no selectable cell (empty, or only the end-of-episode cell).
        """
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy Generator, got {type(rng).__name__}")
        weights = self.selection_weights()
        total = weights.sum()
        if not total > 0:
            raise RuntimeError("no selectable cell in the archive (empty or only DONE_CELL)")
        return self.cells[rng.choice(len(weights), size=k, p=weights / total)]

    # -- updates -------------------------------------------------------------------
    def _offer(self, cell: int, episode: Episode) -> None:
        """Lines 43-45: adds ``cell`` when new, replaces its entry when BETTER."""
        cols = self._columns
        row = self._index.get(cell)
        if row is None:
            self._index[cell] = len(cols.keys)
            cols.keys.append(cell)
            cols.score.append(episode.score)
            cols.length.append(episode.length)
            cols.action_count.append(0)
            cols.found_at.append(self.frames)
            cols.trajectory.append(episode.trajectory())
            cols.actions.append(self._episode_actions(episode))
        elif is_better(episode.score, episode.length, cols.score[row], cols.length[row]):
            cols.score[row] = episode.score
            cols.length[row] = episode.length
            cols.trajectory[row] = episode.trajectory()
            cols.actions[row] = self._episode_actions(episode)
            self.improvements += 1

    def _episode_actions(self, episode: Episode) -> np.ndarray:
        values = as_actions(episode.actions, self.action_dim)
        values.flags.writeable = False
        return values

    def update_from_batch(self, batch: TensorDictBase) -> None:
        """Applies lines 43-46 of Algorithm 3 to every valid, non-SIL step of ``batch``.

        Args:
            batch: a collector batch ``[B, T]`` (``B`` envs, ``T`` consecutive steps each;
                row ``b`` of every batch is the same env) or ``[T]`` (one env). Entries of
                one value a step, optionally with a trailing dimension of 1.

        Raises:
            ValueError: a batch of another shape, or an entry not of one value a step.
            KeyError: a required entry (cells, reward or score, done, terminated) missing.
        """
        if batch.batch_dims == 1:
            batch = batch.unsqueeze(0)
        if batch.batch_dims != 2:
            raise ValueError(f"batch must be [B, T] or [T], got batch size {list(batch.shape)}")
        keys = (self.cell_key, self.next_cell_key, self.done_key, self.terminated_key)
        for key in (*keys, self.action_key):
            if key is not None and key not in batch.keys(include_nested=True):
                raise KeyError(f"the batch has no {key!r} entry")
        score_source = self.reward_key if self.score_key is None else self.score_key
        if score_source not in batch.keys(include_nested=True):
            raise KeyError(f"the batch has no {score_source!r} entry")
        cells = step_column(batch, self.cell_key, np.int64)
        next_cells = step_column(batch, self.next_cell_key, np.int64)
        scores = step_column(batch, score_source, np.float64)
        done = step_column(batch, self.done_key, bool)
        terminated = step_flags(batch, self.terminated_key)
        if terminated is not None:
            next_cells = np.where(terminated, DONE_CELL, next_cells)
            done = done | terminated
        is_init = step_flags(batch, self.is_init_key)
        sil = step_flags(batch, self.sil_key)
        valid = step_flags(batch, self.mask_key)
        actions = step_actions(batch, self.action_key, self.action_dim)
        rows, steps = batch.shape
        counts = self._columns.action_count
        # time outer, envs inner: found_at and BETTER ties follow the order steps happened
        for t in range(steps):
            for b in range(rows):
                if valid is not None and not valid[b, t]:
                    continue
                if sil is not None and sil[b, t]:
                    self._episodes.pop(b, None)
                    continue
                episode = self._episodes.get(b)
                if episode is None or (is_init is not None and is_init[b, t]):
                    start = int(cells[b, t])
                    episode = self._episodes[b] = Episode([start], [1])
                    self._offer(start, episode)
                counts[self._index[episode.cell]] += 1
                self.frames += self.frames_per_step
                score = float(scores[b, t])
                if self.score_key is None:
                    score += episode.score
                cell = int(next_cells[b, t])
                if actions is None:
                    action = None
                elif self.action_dim is None:
                    action = int(actions[b, t])
                else:
                    action = actions[b, t]
                episode.append(cell, score, action)
                self._offer(cell, episode)
                if done[b, t]:
                    del self._episodes[b]

    # -- statistics ----------------------------------------------------------------
    def stats(self) -> dict[str, Any]:
        """Cells (the end-of-episode cell is not one), best scores, frames and counts.

        Returns:
            ``cells``; ``max_score`` (best score in a cell, ``None`` if none);
            ``finished_score`` (best score at the end of an episode, ``None`` if none);
            ``frames``; ``actions`` (the sum of ``n``); ``improvements`` (BETTER
            replacements); ``open_episodes`` (rows with an episode in progress);
            ``longest_trajectory`` (actions).
        """
        keys = self.cells
        cell_rows = keys != DONE_CELL
        score = self.score
        done = self._index.get(DONE_CELL)
        return {
            "cells": int(cell_rows.sum()),
            "max_score": float(score[cell_rows].max()) if cell_rows.any() else None,
            "finished_score": None if done is None else float(score[done]),
            "frames": self.frames,
            "actions": int(self.action_count.sum()),
            "improvements": self.improvements,
            "open_episodes": len(self._episodes),
            "longest_trajectory": int(self.length.max()) if len(self) else 0,
        }

    # -- persistence ---------------------------------------------------------------
    def state_dict(self) -> dict[str, np.ndarray]:
        """The cells, their trajectories, the episodes in progress and the counters, as
        numpy arrays (the settings are the constructor's, not part of the state).

        Examples:
            >>> a = PolicyArchive()
            >>> b = PolicyArchive()
            >>> b.load_state_dict(a.state_dict())
            >>> sorted(a.state_dict()) == sorted(b.state_dict())
            True
        """
        return state_arrays(
            self._columns, self._episodes, self.action_key is not None, self.frames,
            self.improvements, self.action_dim,
        )  # fmt: skip

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Replaces the archive's state with ``state`` (of :meth:`state_dict`).

        Raises:
            ValueError: missing or inconsistent arrays (the archive is left as it was).
        """
        columns, episodes, frames, improvements = read_state(
            state, self.action_key is not None, self.action_key, self.action_dim
        )
        self._columns = columns
        self._index = {cell: row for row, cell in enumerate(columns.keys)}
        self._episodes = episodes
        self.frames, self.improvements = frames, improvements

    def save(self, path: str | os.PathLike) -> None:
        """Writes the archive's state to ``path`` (``.npz``) atomically: through a temporary
        file and a rename, so a reader sees the old file or the new one."""
        meta = {"format_version": POLICY_ARCHIVE_FORMAT_VERSION, "kind": _KIND}
        write_archive_file(path, meta, self.state_dict())

    @classmethod
    def load(cls, path: str | os.PathLike, **kwargs: Any) -> PolicyArchive:
        """An archive of the settings ``kwargs`` (see the class) with the state :meth:`save`
        wrote to ``path``; it goes on exactly where the saved one was.

        Raises:
            ArchiveError: no file at ``path``, or one that is empty, truncated, corrupt
                (zip checksums), of another kind or format version, or inconsistent; the
                message names the file.

        Examples:
            >>> import tempfile
            >>> with tempfile.TemporaryDirectory() as tmp:
            ...     PolicyArchive().save(f"{tmp}/policy_archive.npz")
            ...     len(PolicyArchive.load(f"{tmp}/policy_archive.npz"))
            0
        """
        arrays = read_policy_archive_file(Path(path), _KIND, POLICY_ARCHIVE_FORMAT_VERSION)
        archive = cls(**kwargs)
        try:
            archive.load_state_dict(arrays)
        except ValueError as err:
            raise ArchiveError(f"{path}: inconsistent policy archive ({err})") from err
        return archive
