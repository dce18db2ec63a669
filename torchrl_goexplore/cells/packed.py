"""Cells whose key packs small integer fields, 8 bits each: decode, encode, one-hot goals.

Domain-knowledge representations (the cells of Montezuma's Revenge, Pitfall, Fetch, each
beside its task in :mod:`torchrl_goexplore.tasks`) subclass :class:`PackedCells`: a key
packs the fields into one int64, so it decodes back (for rooms / levels statistics, the
domain selection weights of SI 3.6, and the goal input of policy-based Go-Explore).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch

from torchrl_goexplore.cells.base import DONE_CELL, CellRepresentation

__all__ = ["NO_NEIGHBOUR", "PackedCells", "RAM_OBSERVATION"]

#: What the Atari domain cells read (their ``reads``).
RAM_OBSERVATION = (
    "the console RAM (an ALE env made with obs_type='ram', as AtariExploreEnvFactory makes it)"
)

NO_NEIGHBOUR = -2
"""Marks a missing grid neighbour in the ``neighbours`` of the domain cells
(:meth:`~torchrl_goexplore.tasks.montezuma.MontezumaCells.neighbours`,
:meth:`~torchrl_goexplore.tasks.pitfall.PitfallCells.neighbours`: no room there)."""


# 256 ** k for the 8 byte places of an int64 key, highest first
_PLACES = 256 ** np.arange(7, -1, -1, dtype=np.int64)
_PLACES.flags.writeable = False


def ram_int64(obs: torch.Tensor) -> np.ndarray:
    """The console RAM as ``int64`` numpy: the cells of one state are a few dozen integer
    operations on small arrays, where numpy costs a fraction of torch's per-call overhead."""
    return np.asarray(obs.detach().cpu().numpy(), dtype=np.int64)


def pack_ram(values: list[np.ndarray], obs: torch.Tensor) -> torch.Tensor:
    """:meth:`PackedCells._pack` of numpy fields (integer-valued arrays of one shape), as a
    tensor on ``obs``'s device."""
    # the fields clipped together and packed by one product (exact in int64): cells are
    # computed at every step of every batch, where each numpy call counts
    fields = np.stack(values, axis=-1).astype(np.int64, copy=False)
    np.maximum(fields, 0, out=fields)
    np.minimum(fields, 255, out=fields)
    key = fields @ _PLACES[-len(values) :]
    out = torch.from_numpy(np.asarray(key, dtype=np.int64))
    return out if obs.device.type == "cpu" else out.to(obs.device)


class PackedCells(CellRepresentation):
    """Cells whose key packs several small integer fields, 8 bits each (last field lowest)."""

    fields: tuple[str, ...] = ()

    def _set_grid(self, grid: int, x_repeat: int, lives: bool, in_key: str) -> None:
        """The settings of a screen-position cell: ``x * x_repeat // grid``, ``y // grid``
        (the Atari domain cells share them).

        Raises:
            ValueError: ``grid < 1`` or ``x_repeat`` outside ``1 .. grid``.
        """
        if grid < 1:
            raise ValueError(f"grid must be >= 1 pixel, got {grid}")
        if x_repeat < 1 or x_repeat > grid:
            raise ValueError(f"x_repeat must be in 1..grid ({grid}), got {x_repeat}")
        self.grid, self.x_repeat, self.lives, self.in_key = grid, x_repeat, lives, in_key

    def _pack(self, values: list[torch.Tensor]) -> torch.Tensor:
        key = torch.zeros_like(values[0], dtype=torch.int64)
        for v in values:
            key = key * 256 + v.to(torch.int64).clamp(0, 255)
        return key

    def decode(self, keys: np.ndarray) -> dict[str, np.ndarray]:
        keys = np.asarray(keys, dtype=np.int64)
        out = {}
        for i, name in enumerate(reversed(self.fields)):
            out[name] = (keys >> (8 * i)) & 0xFF
        return {k: out[k] for k in self.fields}

    def encode(self, fields: Mapping[str, np.ndarray]) -> np.ndarray:
        """Packs named fields into keys: the inverse of :meth:`decode`.

        Args:
            fields: one integer array (or number) per name of :attr:`fields`, each in
                ``0 .. 255``, broadcast together.

        Raises:
            ValueError: a missing field or a value outside ``0 .. 255``.

        Examples:
            >>> from torchrl_goexplore.tasks.pitfall import PitfallCells
            >>> cells = PitfallCells(lives=False)
            >>> key = cells.encode({"room": 196, "x": 2, "y": 5})
            >>> {k: int(v) for k, v in cells.decode(key).items()}
            {'room': 196, 'x': 2, 'y': 5}
        """
        missing = [name for name in self.fields if name not in fields]
        if missing:
            raise ValueError(f"fields {missing} missing; a key packs {list(self.fields)}")
        key = np.zeros((), dtype=np.int64)
        for name in self.fields:
            value = np.asarray(fields[name], dtype=np.int64)
            if ((value < 0) | (value > 255)).any():
                raise ValueError(f"field {name!r} must be in 0..255, got {value.tolist()}")
            key = key * 256 + value
        return key

    @property
    def one_hot_sizes(self) -> dict[str, int]:
        """Slots of each field in :meth:`one_hot` (256 each: any byte)."""
        return dict.fromkeys(self.fields, 256)

    @property
    def one_hot_low(self) -> dict[str, int]:
        """The value of each field's first slot in :meth:`one_hot` (0 each): a field whose
        values lie in a band (a position on a lattice offset into the byte) starts there."""
        return dict.fromkeys(self.fields, 0)

    @property
    def one_hot_size(self) -> int:
        """Length of a :meth:`one_hot` encoding: the field slots plus the 2 "done" slots."""
        return sum(self.one_hot_sizes.values()) + 2

    def one_hot(self, keys: torch.Tensor | np.ndarray) -> torch.Tensor:
        """The goal input of a goal-conditioned policy: each field one-hot, concatenated.

        The fields come in the order of :attr:`fields` with :attr:`one_hot_sizes` slots
        each from :attr:`one_hot_low` (a value beyond the last slot is written in the last
        one, below the first in the first), then two "done"
        slots: ``[1, 0]`` for a cell, ``[0, 1]`` for :data:`~torchrl_goexplore.cells.DONE_CELL`,
        whose field slots are all zero.

        Args:
            keys: cell keys of any shape ``S``.

        Returns:
            ``float32`` tensor of shape ``S + (one_hot_size,)``.

        Examples:
            >>> from torchrl_goexplore.tasks.pitfall import PitfallCells
            >>> cells = PitfallCells(lives=False)
            >>> keys = np.array([cells.encode({"room": 196, "x": 2, "y": 5}), DONE_CELL])
            >>> goals = cells.one_hot(keys)
            >>> goals.shape, torch.nonzero(goals[0]).view(-1).tolist()
            (torch.Size([2, 290]), [196, 258, 277, 288])
            >>> torch.nonzero(goals[1]).view(-1).tolist()  # the end-of-episode cell
            [289]
        """
        keys = torch.as_tensor(keys, dtype=torch.int64)
        flat = keys.reshape(-1).cpu().numpy()
        done = flat == DONE_CELL
        rows = np.flatnonzero(~done)
        values = self.decode(flat)
        out = np.zeros((len(flat), self.one_hot_size), dtype=np.float32)
        offset, low = 0, self.one_hot_low
        for name, size in self.one_hot_sizes.items():
            out[rows, offset + (values[name][rows] - low[name]).clip(0, size - 1)] = 1.0
            offset += size
        out[np.arange(len(flat)), offset + done] = 1.0
        return torch.from_numpy(out).reshape(*keys.shape, self.one_hot_size)
