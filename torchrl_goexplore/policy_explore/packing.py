"""Packing the steps a recurrent loss reads into fewer, shorter rows.

Policy-based Go-Explore trains only on the returning part of its episodes (``loss_mask``):
once an episode reaches its final goal, the exploration that follows carries no gradient,
and a new episode starts with a fresh recurrent state. A recurrent loss over the collected
``[envs, time]`` batch still runs the network over every exploring step.
:func:`pack_masked_steps` keeps the steps the loss needs and lays them out in rows of the
same count, as short as the work allows, so that the recurrent network gives every kept
step the output it would have given in the collected batch.
"""

from __future__ import annotations

import heapq

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

__all__ = ["pack_masked_steps", "needed_runs"]


def needed_runs(mask: np.ndarray, is_init: np.ndarray) -> list[tuple[int, int, int]]:
    """``(row, start, stop)`` of the steps a recurrent loss needs, per row in time order.

    A step is needed if the mask keeps it, or if a kept step later in its row reads the
    recurrent state it leaves: every step back to the last ``is_init`` (a fresh state)
    or to the row's start (the state recorded at collection). Each run therefore starts
    at a row's first step or at an ``is_init`` step.

    Examples:
        >>> mask = np.array([[True, True, False, False, True, False]])
        >>> is_init = np.array([[False, False, False, True, False, False]])
        >>> needed_runs(mask, is_init)
        [(0, 0, 2), (0, 3, 5)]
    """
    runs = []
    for row, (kept, init) in enumerate(zip(mask, is_init)):
        needed = np.zeros(len(kept), dtype=bool)
        last_init = 0
        for t in np.flatnonzero(kept | init):
            if init[t]:
                last_init = t
            if kept[t]:
                needed[last_init : t + 1] = True
        edges = np.diff(np.concatenate([[0], needed.astype(np.int8), [0]]))
        starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        runs.extend((row, int(a), int(b)) for a, b in zip(starts, stops))
    return runs


def pack_masked_steps(
    batch: TensorDictBase,
    mask_key: NestedKey = "loss_mask",
    is_init_key: NestedKey = "is_init",
) -> TensorDictBase:
    """The steps of a ``[rows, time]`` batch that a recurrent loss over ``mask_key`` needs
    (:func:`needed_runs`), packed into as many rows, padded to the longest.

    A run that starts at its row's first step without ``is_init`` reads the recurrent
    state recorded there, so it opens a packed row of its own; the runs that start with
    ``is_init`` (a fresh state) fill the rows, longest first, each into the shortest row.
    Padding repeats a row's last step with ``mask_key`` False, so every value stays finite
    and nothing padded reaches a masked loss. The recurrent network then gives each kept
    step the output it had in ``batch``; the loss, a mean over the mask, is the same.

    Args:
        batch: collected steps, shape ``[rows, time]``, with ``mask_key`` and ``is_init_key``.
        mask_key: the boolean entry of the steps the loss uses.
        is_init_key: the entry that marks a fresh recurrent state (TorchRL's ``InitTracker``).

    Returns:
        A batch of shape ``[rows, length]`` with ``length <= time``: ``batch`` itself when
        packing would not shorten it.

    Examples:
        >>> from tensordict import TensorDict
        >>> batch = TensorDict({
        ...     "t": torch.arange(12).reshape(2, 6),
        ...     "loss_mask": torch.tensor([[1, 1, 0, 0, 0, 0], [0, 0, 1, 1, 0, 0]]).bool(),
        ...     "is_init": torch.tensor([[0, 0, 0, 0, 0, 0], [0, 0, 1, 0, 0, 1]]).bool(),
        ... }, [2, 6])
        >>> packed = pack_masked_steps(batch)
        >>> packed["t"].tolist(), packed["loss_mask"].tolist()
        ([[0, 1], [8, 9]], [[True, True], [True, True]])
    """
    if batch.ndim != 2:
        raise ValueError(f"batch must have 2 dimensions (rows, time), got shape {batch.shape}")
    rows, time = batch.shape
    mask = batch.get(mask_key).reshape(rows, time)
    is_init = batch.get(is_init_key).reshape(rows, time)
    runs = needed_runs(mask.cpu().numpy(), is_init.cpu().numpy())
    layout = _layout(runs, rows, is_init.cpu().numpy())
    length = max(1, *(sum(b - a for _, a, b in row) for row in layout))
    if length >= time:
        return batch
    row_index = np.zeros((rows, length), dtype=np.int64)
    time_index = np.zeros((rows, length), dtype=np.int64)
    valid = np.zeros((rows, length), dtype=bool)
    for packed_row, pieces in enumerate(layout):
        steps = [(r, t) for r, a, b in pieces for t in range(a, b)]
        if not steps:
            steps = [(packed_row, 0)]
        else:
            valid[packed_row, : len(steps)] = True
        steps += [steps[-1]] * (length - len(steps))
        row_index[packed_row], time_index[packed_row] = np.array(steps).T
    device = mask.device
    packed = batch[
        torch.as_tensor(row_index, device=device), torch.as_tensor(time_index, device=device)
    ]
    kept = packed.get(mask_key).reshape(rows, length) & torch.as_tensor(valid, device=device)
    packed.set(mask_key, kept.reshape(packed.get(mask_key).shape))
    return packed


def _layout(
    runs: list[tuple[int, int, int]], rows: int, is_init: np.ndarray
) -> list[list[tuple[int, int, int]]]:
    """The runs of each packed row: a continuing run (at its row's start, no ``is_init``)
    first in its own row, then the fresh runs, longest first, each to the shortest row."""
    layout: list[list[tuple[int, int, int]]] = [[] for _ in range(rows)]
    fresh = []
    for run in runs:
        row, start, _ = run
        if start == 0 and not is_init[row, 0]:
            layout[row].append(run)
        else:
            fresh.append(run)
    heap = [(sum(b - a for _, a, b in pieces), i) for i, pieces in enumerate(layout)]
    heapq.heapify(heap)
    for run in sorted(fresh, key=lambda r: r[2] - r[1], reverse=True):
        filled, i = heapq.heappop(heap)
        layout[i].append(run)
        heapq.heappush(heap, (filled + run[2] - run[1], i))
    return layout
