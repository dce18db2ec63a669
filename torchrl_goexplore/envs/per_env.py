"""Per-env settings and reset rows for transforms that keep a state per env of a batch.

Go-Explore's episode transforms (sticky actions, goal selection, exploration modes, SIL
replays) keep a state per env. On an env of batch size ``[B]`` (one process stepping ``B``
simulators, :class:`~torchrl_goexplore.envs.batched.BatchedGymEnv`) they keep ``B`` of them
and read a setting per env; on an env of batch size ``[]`` there is one. These helpers give
them the same conventions: a setting is one value for every env or a sequence of one value
per env, one seed ``s`` seeds env ``i`` with ``s + i``, and a partial reset names its envs
in the root ``"_reset"`` entry.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, TypeVar

import numpy as np
from tensordict import TensorDictBase

__all__ = ["per_env", "per_env_seeds", "reset_rows"]

T = TypeVar("T")


def per_env(value: T | Sequence[T], n: int, name: str) -> list[T]:
    """``value`` for each of ``n`` envs: a sequence (not a string) of ``n`` values, or one
    value repeated.

    Raises:
        ValueError: a sequence whose length is not ``n``, naming ``name``.

    Examples:
        >>> per_env(0.25, 3, "sticky_prob"), per_env([0.25, 0.0], 2, "sticky_prob")
        ([0.25, 0.25, 0.25], [0.25, 0.0])
    """
    if isinstance(value, Sequence) and not isinstance(value, str):
        if len(value) != n:
            raise ValueError(f"{name} gives {len(value)} values for {n} envs: give one or {n}")
        return list(value)
    return [value] * n


def per_env_seeds(seed: int | Sequence[int], n: int) -> list[int]:
    """The seeds of ``n`` envs: ``seed + i`` for env ``i`` from one seed, else one per env.

    Examples:
        >>> per_env_seeds(10, 3), per_env_seeds([4, 9], 2)
        ([10, 11, 12], [4, 9])
    """
    if isinstance(seed, Sequence):
        return [int(s) for s in per_env(seed, n, "seed")]
    return [int(seed) + i for i in range(n)]


def reset_rows(tensordict: TensorDictBase | None, n: int) -> np.ndarray:
    """The envs (of ``n``) a reset resets: those marked in ``tensordict["_reset"]``, or all.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> reset_rows(None, 3).tolist()
        [0, 1, 2]
        >>> td = TensorDict({"_reset": torch.tensor([[False], [True], [False]])}, [3])
        >>> reset_rows(td, 3).tolist()
        [1]
    """
    mask: Any = None if tensordict is None else tensordict.get("_reset", None)
    if mask is None:
        return np.arange(n)
    return np.flatnonzero(mask.reshape(n, -1).any(-1).cpu().numpy())
