"""The columns of a collector batch ``[B, T]`` (or ``[T]``) that the policy archive reads,
as numpy arrays of one value (or one action) a step, refused by name when their shape or
type is not that."""

from __future__ import annotations

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

__all__ = ["step_actions", "step_column", "step_flags"]


def _numpy(value: object) -> np.ndarray:
    if isinstance(value, torch.Tensor):
        value = value.detach().cpu().numpy()
    return np.asarray(value)


def step_column(batch: TensorDictBase, key: NestedKey, dtype: type) -> np.ndarray:
    """One value a step of ``key`` (a trailing 1 dropped), as ``dtype``.

    Raises:
        ValueError: another shape, or a non-integer column read as ``int64`` cell keys.

    Examples:
        >>> from tensordict import TensorDict
        >>> td = TensorDict({"cell": torch.tensor([[3], [4]])}, [2])
        >>> step_column(td, "cell", np.int64).tolist()
        [3, 4]
    """
    value = _numpy(batch.get(key))
    if value.shape == (*batch.shape, 1):
        value = value[..., 0]
    if value.shape != tuple(batch.shape):
        raise ValueError(
            f"{key!r} must have one value a step, shape {list(batch.shape)} (or with a "
            f"trailing 1), got {list(value.shape)}"
        )
    if dtype is np.int64 and not np.issubdtype(value.dtype, np.integer):
        raise ValueError(f"{key!r} must hold integer cell keys, got dtype {value.dtype}")
    return value.astype(dtype)


def step_flags(batch: TensorDictBase, key: NestedKey | None) -> np.ndarray | None:
    """The boolean column ``key``; ``None`` when no key is given or the batch lacks it."""
    if key is None or key not in batch.keys(include_nested=True):
        return None
    return step_column(batch, key, bool)


def step_actions(
    batch: TensorDictBase, key: NestedKey | None, action_dim: int | None
) -> np.ndarray | None:
    """The actions of ``batch``: ``int64 [B, T]`` (discrete, ``action_dim`` None) or
    ``float64 [B, T, action_dim]``; ``None`` without a ``key``.

    Raises:
        ValueError: continuous actions of another shape or a non-float type.
    """
    if key is None:
        return None
    if action_dim is None:
        return step_column(batch, key, np.int64)
    value = _numpy(batch.get(key))
    if value.shape != (*batch.shape, action_dim) or value.dtype.kind != "f":
        raise ValueError(
            f"{key!r} must hold one float action of {action_dim} values a step, shape "
            f"{[*batch.shape, action_dim]}, got {list(value.shape)} {value.dtype}"
        )
    return value.astype(np.float64)
