"""Pitfall: its cells and the task.

The cells read the console RAM (``obs_type="ram"``): spare lives (tally of
``ram[0] >> 4``), room ``ram[1]``, x ``ram[97]`` and y ``ram[105]`` on a 16-pixel grid.
"""

from __future__ import annotations

import argparse
from typing import Any, ClassVar

import numpy as np
import torch

from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.cells.packed import (
    NO_NEIGHBOUR,
    RAM_OBSERVATION,
    PackedCells,
    pack_ram,
    ram_int64,
)
from torchrl_goexplore.tasks.atari import RamCellsTask

__all__ = ["PITFALL_CELLS", "PitfallCells", "PitfallTask"]

#: The cells of exploration runs: room, x and y on a 16-pixel grid and the spare lives.
PITFALL_CELLS = {"x_repeat": 1, "lives": True}

# Pitfall's player x spans 8 .. 148 (a room is left from the edge and the next entered at the
# other); y grows downwards from the jump's top (0) to the tunnel floor (86), and from y 64 on
# the player is in the tunnel, where a screen is 3 rooms (measured by setting the RAM).
_PITFALL_X_PIXELS, _PITFALL_Y_PIXELS, _PITFALL_TUNNEL_Y = (8, 148), (0, 86), 64


def _pitfall_room_right(room: np.ndarray) -> np.ndarray:
    """The room to the right: one step of Pitfall's 8-bit room LFSR (shift left, feedback
    bits 7, 5, 4, 3), checked against the game for 30 rooms each way."""
    feedback = (room >> 7) ^ (room >> 5) ^ (room >> 4) ^ (room >> 3)
    return ((room << 1) & 0xFF) | (feedback & 1)


def _pitfall_room_left(room: np.ndarray) -> np.ndarray:
    """The room to the left: the inverse step of :func:`_pitfall_room_right`."""
    feedback = room ^ (room >> 4) ^ (room >> 5) ^ (room >> 6)
    return (room >> 1) | ((feedback & 1) << 7)


class PitfallCells(PackedCells):
    """Pitfall: (spare lives, room, x * x_repeat // grid, y // grid) from the RAM.

    Only Pitfall (``ALE/Pitfall-v5``): :meth:`check_env` refuses other games.

    The room is ``ram[1]`` (the byte of Pitfall's room generator, 255 rooms in a ring), x
    ``ram[97]`` and y ``ram[105]`` (surface ``y`` is about 32, the tunnel about 86, so the y
    field tells the tunnel from the surface). The spare lives are the tally marks of
    ``ram[0] >> 4`` (``0b1010``: 2, ``0b1000``: 1, ``0``: none).

    Pitfall respawns a lost life at the left edge of the same room, so losing a life moves
    the player left past whatever is in the room (a swamp, a tar pit). The trajectory that
    does so is often the shortest to the cells on the left, and ISBETTER (higher score, else
    shorter) keeps it: without ``lives`` the archive fills with cells that have no life left,
    from which the next hazard ends the game. With ``lives`` a cell reached with more spare
    lives is a cell of its own, kept beside the one that spent them.

    Args:
        grid: pixel size of the position grid (16 in the paper).
        x_repeat: horizontal stretch of the x position before the grid. The paper's
            Pitfall cells read x on a screen twice as wide (``x_repeat=2``: cells 8 pixels
            wide); the default keeps 16 pixels, which makes half as many cells.
        lives: whether the number of spare lives is a field of the cell.
        in_key: key of the RAM observation.

    Examples:
        >>> import torch
        >>> ram = torch.zeros(2, 128, dtype=torch.uint8); ram[:, 1] = 196; ram[:, 97] = 40
        >>> ram[:, 105] = 32; ram[0, 0] = 0xA0
        >>> cells = PitfallCells()
        >>> {k: v.tolist() for k, v in cells.decode(cells.cells(ram).numpy()).items()}
        {'lives': [2, 0], 'room': [196, 196], 'x': [2, 2], 'y': [2, 2]}
        >>> PitfallCells(lives=False).decode(np.array([(196 * 256 + 2) * 256]))
        {'room': array([196]), 'x': array([2]), 'y': array([0])}
    """

    games = ("Pitfall",)
    reads = RAM_OBSERVATION

    def __init__(
        self, grid: int = 16, x_repeat: int = 1, lives: bool = True, in_key: str = "observation"
    ) -> None:
        self._set_grid(grid, x_repeat, lives, in_key)
        self.fields = ("lives", "room", "x", "y") if lives else ("room", "x", "y")

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        ram = ram_int64(obs)
        values = [
            ram[..., 1],
            ram[..., 97] * self.x_repeat // self.grid,
            ram[..., 105] // self.grid,
        ]
        if self.lives:
            tally = ram[..., 0] >> 4
            spare = (tally & 1) + ((tally >> 1) & 1) + ((tally >> 2) & 1) + ((tally >> 3) & 1)
            values.insert(0, spare)
        return pack_ram(values, obs)

    @property
    def one_hot_sizes(self) -> dict[str, int]:
        """Slots of each field in :meth:`one_hot`: 0-4 spare lives (tally bits), every room
        byte, every x and y the grid can give.

        Examples:
            >>> PitfallCells().one_hot_sizes
            {'lives': 5, 'room': 256, 'x': 16, 'y': 16}
        """
        sizes = {
            "lives": 5,
            "room": 256,
            "x": 255 * self.x_repeat // self.grid + 1,
            "y": 255 // self.grid + 1,
        }
        return {name: sizes[name] for name in self.fields}

    def neighbours(self, keys: np.ndarray) -> np.ndarray:
        """The 4 grid neighbours of each cell: left, right, below and above.

        A step off a room's side enters the next room of Pitfall's ring at its other side:
        one room on the surface, three in the tunnel (cells whose first row is RAM y 64 or
        more: y grows downwards), as the game does. No room is above or below another: past
        the top (RAM y 0) and the tunnel floor (86) there is no neighbour. The lives do
        not change. The sides are the cells of RAM x 8 and 148.

        Args:
            keys: cell keys ``[N]``.

        Returns:
            ``int64 [N, 4]`` keys; :data:`NO_NEIGHBOUR` where there is none (and for every
            side of :data:`~torchrl_goexplore.cells.DONE_CELL`).

        Examples:
            >>> cells = PitfallCells(lives=False)
            >>> start = cells.encode({"room": 196, "x": 9, "y": 2})  # surface, right side
            >>> {k: int(v) for k, v in cells.decode(cells.neighbours(start)[0, 1]).items()}
            {'room': 137, 'x': 0, 'y': 2}
            >>> tunnel = cells.encode({"room": 196, "x": 9, "y": 5})
            >>> int(cells.decode(cells.neighbours(tunnel)[0, 1])["room"])
            37
        """
        keys = np.asarray(keys, dtype=np.int64).reshape(-1)
        fields = self.decode(keys)
        x_lo, x_hi = (p * self.x_repeat // self.grid for p in _PITFALL_X_PIXELS)
        y_lo, y_hi = (p // self.grid for p in _PITFALL_Y_PIXELS)
        room, x, y = fields["room"], fields["x"], fields["y"]
        screens = np.where(y * self.grid >= _PITFALL_TUNNEL_Y, 3, 1)
        left, right = room.copy(), room.copy()
        for k in range(3):
            left = np.where(k < screens, _pitfall_room_left(left), left)
            right = np.where(k < screens, _pitfall_room_right(right), right)
        sides = (
            {"x": np.where(x - 1 < x_lo, x_hi, x - 1), "room": np.where(x - 1 < x_lo, left, room)},
            {"x": np.where(x + 1 > x_hi, x_lo, x + 1), "room": np.where(x + 1 > x_hi, right, room)},
            {"y": (y + 1).clip(max=255)},
            {"y": (y - 1).clip(min=0)},
        )
        exists = (
            np.ones(len(keys), dtype=bool),
            np.ones(len(keys), dtype=bool),
            y + 1 <= y_hi,
            y - 1 >= y_lo,
        )
        out = np.full((len(keys), 4), NO_NEIGHBOUR, dtype=np.int64)
        for side, (moved, ok) in enumerate(zip(sides, exists, strict=True)):
            ok = ok & (keys != DONE_CELL)
            out[ok, side] = np.broadcast_to(self.encode({**fields, **moved}), keys.shape)[ok]
        return out


class PitfallTask(RamCellsTask):
    """Pitfall with domain knowledge: RAM cells (room, x, y, spare lives), count weights,
    the rooms picture. Exploration keeps the lives, as the paper's (an episode ends at game
    over): a lost life respawns the player at the left edge of the same room, one of the
    ways to the rooms on the left."""

    name: ClassVar[str] = "pitfall"
    description: ClassVar[str] = "Pitfall, domain cells from the RAM (SI 3.3)"
    cells_class: ClassVar[type[PackedCells]] = PitfallCells

    def end_on_life_loss(self) -> bool:
        return False

    def explore_options(self, args: argparse.Namespace) -> dict[str, Any]:
        return {"pitfall_cells": dict(PITFALL_CELLS)}
