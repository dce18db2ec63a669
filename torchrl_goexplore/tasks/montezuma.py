"""Montezuma's Revenge: its cells, its selection rule (SI 3.6) and the task.

The cells read the console RAM (``obs_type="ram"``): level ``ram[57]``, room ``ram[3]``,
keys held (bits ``0x0E`` of the inventory ``ram[65]``), x ``ram[42]`` (stretched 2x, as the
paper) and y ``ram[43]`` on a 16-pixel grid; optionally the spare lives ``ram[58]``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

if TYPE_CHECKING:
    from torchrl_goexplore.archive.table import Archive

import numpy as np
import torch

from torchrl_goexplore.archive.selection import SelectionWeights
from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.cells.packed import (
    NO_NEIGHBOUR,
    RAM_OBSERVATION,
    PackedCells,
    pack_ram,
    ram_int64,
)
from torchrl_goexplore.options import count
from torchrl_goexplore.tasks.atari import RamCellsTask
from torchrl_goexplore.tasks.base import TaskError

__all__ = ["MontezumaCells", "MontezumaSelectionWeights", "MontezumaTask"]

# Bit offsets of the Montezuma cell fields the domain weights read (MontezumaCells' layout).
_X_SHIFT, _KEYS_SHIFT, _ROOM_SHIFT = 8, 16, 24
# The rooms of a Montezuma's Revenge level as laid out on screen (SI Fig. 12; -1: no room).
_MONTEZUMA_PYRAMID = (
    (-1, -1, -1, 0, 1, 2, -1, -1, -1),
    (-1, -1, 3, 4, 5, 6, 7, -1, -1),
    (-1, 8, 9, 10, 11, 12, 13, 14, -1),
    (15, 16, 17, 18, 19, 20, 21, 22, 23),
)

# The range of the player's RAM position in a Montezuma room, in pixels, measured by setting
# the RAM (frameskip 1): walking right, room 4 is left from x = 149 and room 5 entered at
# x = 1; walking left, room 4 is left from x = 5 and room 3 entered at x = 152. Climbing down
# the ladders of rooms 0 and 2, y falls to about 134 before the room below, entered at the
# top (y about 250; 255 is the highest row a byte can give after the 16-pixel grid).
_MONTEZUMA_X_PIXELS, _MONTEZUMA_Y_PIXELS = (1, 152), (134, 255)


def _rooms_beside(d_row: int, d_col: int) -> np.ndarray:
    """Room at ``(row + d_row, col + d_col)`` of the pyramid for each room number, -1 if none."""
    beside = np.full(256, -1, dtype=np.int64)
    rows = len(_MONTEZUMA_PYRAMID)
    for r, row in enumerate(_MONTEZUMA_PYRAMID):
        for c, room in enumerate(row):
            rr, cc = r + d_row, c + d_col
            if room >= 0 and 0 <= rr < rows and 0 <= cc < len(row):
                beside[room] = _MONTEZUMA_PYRAMID[rr][cc]
    beside.flags.writeable = False
    return beside


_ROOM_BELOW, _ROOM_ABOVE = _rooms_beside(+1, 0), _rooms_beside(-1, 0)


def _side_rooms(offset: int) -> np.ndarray:
    """Room to the left (``offset=-1``) or right (``+1``) of each room number, -1 if none."""
    side = np.full(256, -1, dtype=np.int64)
    for row in _MONTEZUMA_PYRAMID:
        for i, room in enumerate(row):
            j = i + offset
            if room >= 0 and 0 <= j < len(row):
                side[room] = row[j]
    side.flags.writeable = False
    return side


_LEFT_ROOM, _RIGHT_ROOM = _side_rooms(-1), _side_rooms(+1)

# The keys held for each value of the inventory byte ram[65]: its bits 0x0E set.
_KEYS_HELD = np.array([bin(v & 0x0E).count("1") for v in range(256)], dtype=np.int64)
_KEYS_HELD.flags.writeable = False


class MontezumaCells(PackedCells):
    """Montezuma's Revenge: (level, room, keys, x * x_repeat // grid, y // grid) from the RAM.

    Only Montezuma's Revenge (``ALE/MontezumaRevenge-v5``): :meth:`check_env` refuses other
    games, whose RAM means something else.

    ``ram[42]`` and ``ram[43]`` follow the player's screen column and row one to one (a
    least-squares fit over 20,000 random steps in room 1: column = 0.99 x + 3.5, row =
    261 - 0.99 y, residuals about one pixel). The paper's cells read x on a screen twice as
    wide, so ``x_repeat=2`` (the default) gives its cells, 8 pixels wide and 16 high.
    Measured over 12M frames (seeds 0, 1, 2, with the domain selection weights), the best
    scores were 7,100 / 7,900 / 5,700 with it and 6,100 / 5,700 / 5,700 with
    ``x_repeat=1`` (16-pixel columns), with 1.6-2.1x the cells.

    A lost life respawns the player where the room was entered, with the items it holds.
    When exploration keeps its lives, the trajectory that spends one is often the shortest
    way there, and ISBETTER (higher score, else shorter) keeps it: measured on seed 0, the
    archive stayed at 53 cells in one room from 0.4M to 0.8M frames. With ``lives`` the
    number of spare lives ``ram[58]`` becomes a field of the cell (the highest field, so the
    Montezuma selection weights see the same layout), and a cell reached with more spare
    lives is kept beside the one that spent them. That explores, but slower than ending
    episodes on the first lost life (the default, as the paper's own exploration does):
    after 3M frames of seed 0, 1,035 cells, 10 rooms and a best score of 2,500 against 486
    cells, 11 rooms and 5,500.

    Args:
        grid: pixel size of the position grid (16 in the paper).
        x_repeat: horizontal stretch of the x position before the grid (the paper's 2, the
            default; 1 reads 16-pixel columns).
        lives: whether the number of spare lives is a field of the cell.
        in_key: key of the RAM observation.

    Examples:
        >>> import torch
        >>> ram = torch.zeros(2, 128, dtype=torch.uint8)
        >>> ram[:, 3] = torch.tensor([1, 2]); ram[:, 42] = 77; ram[:, 43] = 235
        >>> cells = MontezumaCells()
        >>> cells.decode(cells.cells(ram).numpy())["x"]
        array([9, 9])
        >>> narrow = MontezumaCells(x_repeat=1)
        >>> narrow.decode(narrow.cells(ram).numpy())["x"]
        array([4, 4])
        >>> ram[1, 65] = 0x02
        >>> cells.decode(cells.cells(ram).numpy())["room"].tolist()
        [1, 2]
        >>> cells.decode(cells.cells(ram).numpy())["keys"].tolist()
        [0, 1]
        >>> ram[:, 58] = 5
        >>> with_lives = MontezumaCells(lives=True)
        >>> with_lives.decode(with_lives.cells(ram).numpy())["lives"]
        array([5, 5])
    """

    games = ("MontezumaRevenge",)
    reads = RAM_OBSERVATION

    def __init__(
        self, grid: int = 16, x_repeat: int = 2, lives: bool = False, in_key: str = "observation"
    ) -> None:
        self._set_grid(grid, x_repeat, lives, in_key)
        base = ("level", "room", "keys", "x", "y")
        self.fields = ("lives", *base) if lives else base

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        ram = ram_int64(obs)
        values = [
            ram[..., 57],
            ram[..., 3],
            _KEYS_HELD[ram[..., 65]],
            ram[..., 42] * self.x_repeat // self.grid,
            ram[..., 43] // self.grid,
        ]
        if self.lives:
            values.insert(0, ram[..., 58])
        return pack_ram(values, obs)

    @property
    def one_hot_sizes(self) -> dict[str, int]:
        """Slots of each field in :meth:`one_hot`: 3 levels (later levels share the last
        slot, as in the published runs), 24 rooms, 0-3 keys, every x and y the grid can
        give, and 0-5 spare lives.

        Examples:
            >>> MontezumaCells().one_hot_sizes
            {'level': 3, 'room': 24, 'keys': 4, 'x': 32, 'y': 16}
            >>> cells = MontezumaCells()
            >>> goal = cells.one_hot(cells.cells(_ram(room=1, x=77)))
            >>> goal.shape, goal.sum().item(), goal[0, 3 + 1].item()
            (torch.Size([1, 81]), 6.0, 1.0)
        """
        sizes = {
            "lives": 6,
            "level": 3,
            "room": 24,
            "keys": 4,
            "x": 255 * self.x_repeat // self.grid + 1,
            "y": 255 // self.grid + 1,
        }
        return {name: sizes[name] for name in self.fields}

    def neighbours(self, keys: np.ndarray) -> np.ndarray:
        """The 4 grid neighbours of each cell: left, right, below and above.

        A step off a room's edge enters the adjacent room of the level's pyramid (SI
        Fig. 12) at its opposite edge; level, keys and lives do not change. The edges are
        the cells of RAM x 1 and 152, where the player enters a room walking right and
        left, and of RAM y 134 and 255, the lowest and highest rows of the ladders between
        rooms (y grows upwards): with the default grid, x cells 0 .. 19 and y cells 8 .. 15.
        The game is not quite a grid: walking right, a room is left from x 149 (cell 18),
        so the right neighbour of cell 18 is cell 19 of the same room, which the player
        reaches only entering the room from the right. One frame of a room change shows
        the new room with the old x (room 3 at x 5, room 5 at x 149).

        Args:
            keys: cell keys ``[N]``.

        Returns:
            ``int64 [N, 4]`` keys; :data:`NO_NEIGHBOUR` where there is no room on that side
            (and for every side of :data:`~torchrl_goexplore.cells.DONE_CELL`).

        Examples:
            >>> cells = MontezumaCells()
            >>> key = cells.cells(_ram(room=1, x=0))  # the left edge of room 1
            >>> left = cells.neighbours(key.numpy())[0, 0]
            >>> {k: int(v) for k, v in cells.decode(left).items()}
            {'level': 0, 'room': 0, 'keys': 0, 'x': 19, 'y': 9}
        """
        keys = np.asarray(keys, dtype=np.int64).reshape(-1)
        fields = self.decode(keys)
        x_lo, x_hi = (p * self.x_repeat // self.grid for p in _MONTEZUMA_X_PIXELS)
        y_lo, y_hi = (p // self.grid for p in _MONTEZUMA_Y_PIXELS)
        room = fields["room"]
        x, y = fields["x"], fields["y"]
        moves = (
            ("x", x - 1, x - 1 < x_lo, x_hi, _LEFT_ROOM),
            ("x", x + 1, x + 1 > x_hi, x_lo, _RIGHT_ROOM),
            ("y", y - 1, y - 1 < y_lo, y_hi, _ROOM_BELOW),
            ("y", y + 1, y + 1 > y_hi, y_lo, _ROOM_ABOVE),
        )
        out = np.full((len(keys), 4), NO_NEIGHBOUR, dtype=np.int64)
        for side, (name, moved, off, entry, rooms) in enumerate(moves):
            new_room = np.where(off, rooms[room], room)
            ok = (new_room >= 0) & (keys != DONE_CELL)
            moved = np.where(off, entry, moved).clip(0, 255)
            new = {**fields, name: moved, "room": new_room.clip(min=0)}
            out[ok, side] = np.broadcast_to(self.encode(new), keys.shape)[ok]
        return out


@dataclass
class MontezumaSelectionWeights(SelectionWeights):
    """The domain-knowledge selection rule of Montezuma's Revenge (SI 3.6).

    ``(pos + counts) * level_factor ** (max_level - level)`` with ``pos =
    neighbour_weight * (missing horizontal neighbours) + more_keys_weight * [no cell at the
    same place holds more keys]``. The horizontal neighbour of a cell in the archive's
    outermost column is the cell at the other end of the adjacent room of the level's
    pyramid (SI Fig. 12). It reads the fields of :class:`MontezumaCells` keys.

    Attributes:
        neighbour_weight: weight of each missing horizontal neighbour.
        more_keys_weight: bonus when no cell at the same place holds more keys.
        level_factor: multiplier per level below the highest one reached.
        wrap_neighbours: the outermost column's outer neighbours are in the adjacent room
            (``False``: every neighbour is the next column of the same room, and a cell in
            column 0 has its left one; then the rightmost column always misses its right
            neighbour and the leftmost, unless in column 0, its left one).

    Examples:
        >>> from torchrl_goexplore.archive import Archive
        >>> cells = MontezumaCells()
        >>> key = lambda room, x: int(cells.cells(_ram(room, x))[0])
        >>> a = Archive(MontezumaSelectionWeights(), fields_fn=cells.decode)
        >>> _ = a.add_start(key(1, 40), b"s")
        >>> _ = a.offer(key(1, 48), 0.0, 1, b"t", -1)
        >>> a.selection_weights().round(2).tolist()  # each misses its outer neighbour
        [2.1, 2.1]
    """

    kind: ClassVar[str] = "montezuma"

    neighbour_weight: float = 0.1
    more_keys_weight: float = 1.0
    level_factor: float = 0.1
    wrap_neighbours: bool = True

    def __call__(self, archive: Archive) -> np.ndarray:
        weight = self.counts(archive) + self.bonus(archive)
        level = archive.fields()["level"]
        valid = archive.cells != DONE_CELL
        top = level[valid].max() if valid.any() else 0
        weight = weight * np.power(self.level_factor, (top - level).clip(min=0))
        return np.where(valid, weight, 0.0)

    def bonus(self, archive: Archive) -> np.ndarray:
        """``pos`` of every row: missing horizontal neighbours and the most-keys bonus."""
        keys = archive.cells
        f = archive.fields()
        valid = keys != DONE_CELL
        present = np.sort(keys[valid])

        def has(k: np.ndarray) -> np.ndarray:
            i = np.searchsorted(present, k).clip(max=max(len(present) - 1, 0))
            return (present[i] == k) if len(present) else np.zeros(len(k), dtype=bool)

        if self.wrap_neighbours:
            missing = _missing_side(keys, f, valid, has, -1) + _missing_side(
                keys, f, valid, has, +1
            )
        else:
            step = np.int64(1 << _X_SHIFT)
            left = np.where(f["x"] > 0, has(keys - step), True)
            missing = (~left).astype(np.float64) + (~has(keys + step)).astype(np.float64)
        place = keys & ~np.int64(0xFF << _KEYS_SHIFT)  # key without the keys field
        order = np.argsort(place, kind="stable")
        uniq, inverse = np.unique(place[order], return_inverse=True)
        most = np.full(len(uniq), -1, dtype=np.int64)
        np.maximum.at(most, inverse, f["keys"][order])
        most_keys = np.empty_like(most, shape=len(keys))
        most_keys[order] = most[inverse]
        no_more_keys = (f["keys"] >= most_keys).astype(np.float64)
        pos = self.neighbour_weight * missing + self.more_keys_weight * no_more_keys
        return np.where(valid, pos, 0.0)


def _missing_side(
    keys: np.ndarray, f: dict[str, np.ndarray], valid: np.ndarray, has: Any, side: int
) -> np.ndarray:
    """1.0 where the horizontal neighbour on ``side`` (-1 left, +1 right) is not a cell.

    The neighbour of a cell in the outermost column (over the whole archive) is the cell
    at the other end of the adjacent room on the same row, with the same keys and level;
    a cell whose room has no room on that side always misses it.
    """
    x, room = f["x"], f["room"]
    if not valid.any():
        return np.zeros(len(keys))
    lo, hi = int(x[valid].min()), int(x[valid].max())
    edge = x == (lo if side < 0 else hi)
    side_room = (_LEFT_ROOM if side < 0 else _RIGHT_ROOM)[room.clip(0, 255)]
    wrapped = (
        keys & ~np.int64((0xFF << _ROOM_SHIFT) | (0xFF << _X_SHIFT))
        | (side_room.clip(min=0) << _ROOM_SHIFT)
        | np.int64((hi if side < 0 else lo) << _X_SHIFT)
    )
    neighbour = np.where(edge, wrapped, keys + side * (1 << _X_SHIFT))
    exists = has(neighbour) & ~(edge & (side_room < 0))
    return (~exists).astype(np.float64)


def _ram(room: int, x: int) -> torch.Tensor:
    """A Montezuma RAM with the player in ``room`` at ``x`` (for the examples)."""
    ram = torch.zeros(1, 128, dtype=torch.uint8)
    ram[0, 3], ram[0, 42], ram[0, 43] = room, x, 148
    return ram


class MontezumaTask(RamCellsTask):
    """Montezuma's Revenge with domain knowledge: RAM cells, the domain selection rule of
    SI 3.6 (counter weights, the level factor, missing-neighbour bonus), the rooms picture.

    Options of ``goexplore explore``: ``--x-repeat`` (x stretched before the 16-pixel grid;
    2, the paper's 8-pixel columns: 12M frames, seeds 0-2, median best score 7,100 against
    5,700 with 16-pixel columns), ``--cell-lives`` (the spare lives a field of the cell),
    ``--generic-weights`` (count weights only), ``--edge-neighbours`` and ``--counter-reset``
    (the selection rule's variants, :class:`MontezumaSelectionWeights`).
    """

    name: ClassVar[str] = "montezuma"
    description: ClassVar[str] = "Montezuma's Revenge, domain cells from the RAM (SI 3.3)"
    cells_class: ClassVar[type[PackedCells]] = MontezumaCells
    pyramid: ClassVar[bool] = True

    def add_explore_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--x-repeat",
            type=count,
            default=None,
            help="montezuma: stretch x before the 16-pixel grid (default 2: the paper's 8-pixel "
            "columns; 1: 16-pixel columns)",
        )
        parser.add_argument(
            "--cell-lives",
            action="store_const",
            const=True,
            default=None,
            help="montezuma: the spare lives are a field of the cell (use with --keep-lives)",
        )
        parser.add_argument(
            "--edge-neighbours",
            choices=("wrap", "same-room"),
            default=None,
            help="montezuma: the outermost column's outer neighbours are in the adjacent room "
            "(wrap, the default) or the next column of the same room (same-room)",
        )
        parser.add_argument(
            "--counter-reset",
            choices=("iteration", "store"),
            default=None,
            help="montezuma: a stored cell's counters restart after the iteration's visits "
            "(iteration, the default, as the published runs) or when stored (store)",
        )
        parser.add_argument(
            "--generic-weights",
            action="store_const",
            const=True,
            default=None,
            help="montezuma: count weights only, no domain weights (SI 3.6)",
        )

    def explore_flags(self) -> dict[str, str]:
        return {
            "x_repeat": "montezuma_cells.x_repeat",
            "cell_lives": "montezuma_cells.lives",
            "generic_weights": "generic_weights",
            "edge_neighbours": "edge_neighbours",
            "counter_reset": "counter_reset",
        }

    def explore_options(self, args: argparse.Namespace) -> dict[str, Any]:
        x_repeat = MontezumaCells().x_repeat if args.x_repeat is None else args.x_repeat
        if not 1 <= x_repeat <= 16:
            raise TaskError(f"--x-repeat must be in 1..16 (the grid), got {x_repeat}")
        return {
            "montezuma_cells": {"x_repeat": x_repeat, "lives": bool(args.cell_lives)},
            "generic_weights": bool(args.generic_weights),
            "edge_neighbours": args.edge_neighbours or "wrap",
            "counter_reset": args.counter_reset or "iteration",
        }

    def selection(self, config: dict[str, Any]) -> SelectionWeights:
        after = config.get("counter_reset", "iteration") == "iteration"
        if config.get("generic_weights"):
            return SelectionWeights(reset_on_improve=True, reset_after_iteration=after)
        return MontezumaSelectionWeights(
            reset_on_improve=True,
            reset_after_iteration=after,
            wrap_neighbours=config.get("edge_neighbours", "wrap") == "wrap",
        )

    def end_on_death(self) -> bool:
        return True  # SI 19: Montezuma's Revenge ends at the first lost life
