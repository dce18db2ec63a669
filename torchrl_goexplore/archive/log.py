"""The trajectory log: every explored step stored once, as a pointer-linked list.

Each entry is ``(parent, action, reward)``; a cell's trajectory is the chain of parents from
its entry back to the start, so cells that share a prefix share its entries.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["TrajectoryLog"]


class _Growable:
    """A numpy array with amortised O(1) append along the first axis."""

    def __init__(self, dtype: Any, shape: tuple[int, ...] = (), capacity: int = 1024) -> None:
        self.data = np.zeros((capacity, *shape), dtype=dtype)
        self.size = 0

    def extend(self, values: np.ndarray) -> int:
        n = len(values)
        start = self.size
        if start + n > len(self.data):
            new = max(2 * len(self.data), start + n)
            grown = np.zeros((new, *self.data.shape[1:]), dtype=self.data.dtype)
            grown[:start] = self.data[:start]
            self.data = grown
        self.data[start : start + n] = values
        self.size += n
        return start

    def view(self) -> np.ndarray:
        return self.data[: self.size]

    def nbytes(self) -> int:
        return self.size * self.data[:1].nbytes


class TrajectoryLog:
    """Pointer-linked log of transitions: entry ``i`` is ``(parent[i], action[i], reward[i])``.

    Entry ``-1`` is the start of the episode. A cell points at the entry of the step that
    reached it; following parents back to ``-1`` gives its trajectory.

    Examples:
        >>> log = TrajectoryLog()
        >>> a = log.append_chain(-1, np.array([1, 2]), np.array([0.0, 1.0]))
        >>> b = log.append_chain(a, np.array([3]), np.array([5.0]))
        >>> log.trajectory(b)[0].tolist(), log.trajectory(b)[1].tolist()
        ([1, 2, 3], [0.0, 1.0, 5.0])
    """

    def __init__(self, action_shape: tuple[int, ...] = (), action_dtype: Any = np.int64) -> None:
        self.action_shape = tuple(action_shape)
        self.parent = _Growable(np.int64)
        self.action = _Growable(action_dtype, self.action_shape)
        self.reward = _Growable(np.float32)

    def __len__(self) -> int:
        return self.parent.size

    def append_chain(self, parent: int, actions: np.ndarray, rewards: np.ndarray) -> int:
        """Appends consecutive steps after ``parent``; returns the entry of the last one."""
        n = len(actions)
        if n == 0:
            return parent
        start = self.parent.size
        parents = np.arange(start - 1, start + n - 1, dtype=np.int64)
        parents[0] = parent
        self.parent.extend(parents)
        self.action.extend(np.asarray(actions).reshape(n, *self.action_shape))
        self.reward.extend(np.asarray(rewards, dtype=np.float32))
        return start + n - 1

    def trajectory(self, entry: int) -> tuple[np.ndarray, np.ndarray]:
        """Actions and rewards from the episode start to ``entry`` (inclusive)."""
        idx = []
        parent = self.parent.view()
        while entry >= 0:
            idx.append(entry)
            entry = int(parent[entry])
        idx = np.array(idx[::-1], dtype=np.int64)
        return self.action.view()[idx], self.reward.view()[idx]

    def nbytes(self) -> int:
        return self.parent.nbytes() + self.action.nbytes() + self.reward.nbytes()
