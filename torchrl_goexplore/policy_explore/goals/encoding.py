"""The goal input of a goal-conditioned policy: a cell as the one-hot of each of its fields.

Domain cells encode their own keys (:meth:`~torchrl_goexplore.cells.packed.PackedCells.one_hot`
with their :attr:`~torchrl_goexplore.cells.packed.PackedCells.one_hot_sizes`).
:class:`FieldOneHot` encodes the keys of any representation that decodes them into named
fields, given the number of slots of each field.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol, runtime_checkable

import numpy as np
import torch

from torchrl_goexplore.cells.base import DONE_CELL, CellRepresentation

__all__ = ["FieldOneHot", "GoalEncoder"]


@runtime_checkable
class GoalEncoder(Protocol):
    """Maps cell keys ``S`` to goal inputs ``S + (one_hot_size,)`` (``float32``)."""

    @property
    def one_hot_size(self) -> int:
        """Length of one encoding."""

    def one_hot(self, keys: torch.Tensor | np.ndarray) -> torch.Tensor:
        """The encodings of ``keys``."""


class FieldOneHot:
    """One-hot of each decoded field, concatenated, then two "done" slots.

    The layout is that of the domain cells' ``one_hot``: the fields in the order of
    ``sizes``, ``sizes[name]`` slots each, then ``[1, 0]`` for a cell or ``[0, 1]`` for
    :data:`~torchrl_goexplore.cells.DONE_CELL` (whose field slots stay zero).

    Args:
        cells: a representation whose ``decode`` gives every field of ``sizes``.
        sizes: slots per field; a field's values must lie in ``0 .. size - 1``.

    Raises:
        ValueError: no sizes, a size below 1, a field the representation does not decode,
            or (when encoding) a value outside its slots.

    Examples:
        >>> from torchrl_goexplore.envs.toy import CorridorCells
        >>> encoder = FieldOneHot(CorridorCells(), {"position": 4})
        >>> encoder.one_hot(torch.tensor([2, DONE_CELL])).tolist()
        [[0.0, 0.0, 1.0, 0.0, 1.0, 0.0], [0.0, 0.0, 0.0, 0.0, 0.0, 1.0]]
    """

    def __init__(self, cells: CellRepresentation, sizes: Mapping[str, int]) -> None:
        if not sizes:
            raise ValueError("sizes must give the slots of at least one field")
        bad = {name: size for name, size in sizes.items() if int(size) < 1}
        if bad:
            raise ValueError(f"sizes must be >= 1 slot, got {bad}")
        unknown = [name for name in sizes if name not in cells.fields]
        if unknown:
            raise ValueError(
                f"fields {unknown} are not decoded by {type(cells).__name__} "
                f"(its fields: {list(cells.fields)})"
            )
        self.cells = cells
        self.sizes = {name: int(size) for name, size in sizes.items()}

    @property
    def one_hot_size(self) -> int:
        """The field slots plus the 2 "done" slots."""
        return sum(self.sizes.values()) + 2

    def one_hot(self, keys: torch.Tensor | np.ndarray) -> torch.Tensor:
        """Encodes ``keys`` of any shape ``S`` into ``float32 S + (one_hot_size,)``."""
        keys = torch.as_tensor(keys, dtype=torch.int64)
        flat = keys.reshape(-1).cpu().numpy()
        done = flat == DONE_CELL
        rows = np.flatnonzero(~done)
        values = self.cells.decode(flat[rows])
        out = np.zeros((len(flat), self.one_hot_size), dtype=np.float32)
        offset = 0
        for name, size in self.sizes.items():
            v = np.asarray(values[name], dtype=np.int64)
            outside = (v < 0) | (v >= size)
            if outside.any():
                raise ValueError(f"field {name!r} has {size} slots, got value {int(v[outside][0])}")
            out[rows, offset + v] = 1.0
            offset += size
        out[np.arange(len(flat)), offset + done] = 1.0
        return torch.from_numpy(out).reshape(*keys.shape, self.one_hot_size)
