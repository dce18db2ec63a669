"""Domain-knowledge cell representations: Montezuma's Revenge, Pitfall, Fetch.

Atari representations read the console RAM (``obs_type="ram"``):

* Montezuma's Revenge: level ``ram[57]``, room ``ram[3]``, keys held (bits ``0x0E`` of the
  inventory ``ram[65]``), x ``ram[42]`` (stretched 2x, as the paper) and y ``ram[43]`` on a
  16-pixel grid; optionally the spare lives ``ram[58]``.
* Pitfall: spare lives (tally of ``ram[0] >> 4``), room ``ram[1]``, x ``ram[97]`` and y
  ``ram[105]`` on a 16-pixel grid.

Keys pack the fields into one int64, so they decode back (for rooms / levels statistics and
the Montezuma selection weights of SI 3.6).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import torch

from torchrl_goexplore.archive.selection import SelectionWeights
from torchrl_goexplore.cells.base import DONE_CELL, CellRepresentation

if TYPE_CHECKING:
    from torchrl_goexplore.archive.table import Archive

__all__ = [
    "NO_NEIGHBOUR",
    "FetchCells",
    "MontezumaCells",
    "MontezumaSelectionWeights",
    "PackedCells",
    "PitfallCells",
]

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

NO_NEIGHBOUR = -2
"""Marks a missing grid neighbour in :meth:`MontezumaCells.neighbours` and
:meth:`PitfallCells.neighbours` (no room there)."""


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


def _ram_int64(obs: torch.Tensor) -> np.ndarray:
    """The console RAM as ``int64`` numpy: the cells of one state are a few dozen integer
    operations on small arrays, where numpy costs a fraction of torch's per-call overhead."""
    return np.asarray(obs.detach().cpu().numpy(), dtype=np.int64)


def _pack_ram(values: list[np.ndarray], obs: torch.Tensor) -> torch.Tensor:
    """:meth:`PackedCells._pack` of numpy fields, as a tensor on ``obs``'s device."""
    key = np.zeros(np.shape(values[0]), dtype=np.int64)
    for v in values:
        key = key * 256 + np.minimum(np.maximum(v, 0), 255)
    out = torch.from_numpy(np.asarray(key, dtype=np.int64))
    return out if obs.device.type == "cpu" else out.to(obs.device)


class PackedCells(CellRepresentation):
    """Cells whose key packs several small integer fields, 8 bits each (last field lowest)."""

    fields: tuple[str, ...] = ()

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
    def one_hot_size(self) -> int:
        """Length of a :meth:`one_hot` encoding: the field slots plus the 2 "done" slots."""
        return sum(self.one_hot_sizes.values()) + 2

    def one_hot(self, keys: torch.Tensor | np.ndarray) -> torch.Tensor:
        """The goal input of a goal-conditioned policy: each field one-hot, concatenated.

        The fields come in the order of :attr:`fields` with :attr:`one_hot_sizes` slots
        each (a value beyond the last slot is written in the last one), then two "done"
        slots: ``[1, 0]`` for a cell, ``[0, 1]`` for :data:`~torchrl_goexplore.cells.DONE_CELL`,
        whose field slots are all zero.

        Args:
            keys: cell keys of any shape ``S``.

        Returns:
            ``float32`` tensor of shape ``S + (one_hot_size,)``.

        Examples:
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
        offset = 0
        for name, size in self.one_hot_sizes.items():
            out[rows, offset + values[name][rows].clip(0, size - 1)] = 1.0
            offset += size
        out[np.arange(len(flat)), offset + done] = 1.0
        return torch.from_numpy(out).reshape(*keys.shape, self.one_hot_size)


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

    def __init__(
        self, grid: int = 16, x_repeat: int = 2, lives: bool = False, in_key: str = "observation"
    ) -> None:
        if grid < 1:
            raise ValueError(f"grid must be >= 1 pixel, got {grid}")
        if x_repeat < 1 or x_repeat > grid:
            raise ValueError(f"x_repeat must be in 1..grid ({grid}), got {x_repeat}")
        self.grid = grid
        self.x_repeat = x_repeat
        self.lives = lives
        self.in_key = in_key
        base = ("level", "room", "keys", "x", "y")
        self.fields = ("lives", *base) if lives else base

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        ram = _ram_int64(obs)
        inv = ram[..., 65] & 0x0E
        keys = ((inv >> 1) & 1) + ((inv >> 2) & 1) + ((inv >> 3) & 1)
        values = [
            ram[..., 57],
            ram[..., 3],
            keys,
            ram[..., 42] * self.x_repeat // self.grid,
            ram[..., 43] // self.grid,
        ]
        if self.lives:
            values.insert(0, ram[..., 58])
        return _pack_ram(values, obs)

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

        missing = _missing_side(keys, f, valid, has, -1) + _missing_side(keys, f, valid, has, +1)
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

    def __init__(
        self, grid: int = 16, x_repeat: int = 1, lives: bool = True, in_key: str = "observation"
    ) -> None:
        if grid < 1:
            raise ValueError(f"grid must be >= 1 pixel, got {grid}")
        if x_repeat < 1 or x_repeat > grid:
            raise ValueError(f"x_repeat must be in 1..grid ({grid}), got {x_repeat}")
        self.grid = grid
        self.x_repeat = x_repeat
        self.lives = lives
        self.in_key = in_key
        self.fields = ("lives", "room", "x", "y") if lives else ("room", "x", "y")

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        ram = _ram_int64(obs)
        values = [
            ram[..., 1],
            ram[..., 97] * self.x_repeat // self.grid,
            ram[..., 105] // self.grid,
        ]
        if self.lives:
            tally = ram[..., 0] >> 4
            spare = (tally & 1) + ((tally >> 1) & 1) + ((tally >> 2) & 1) + ((tally >> 3) & 1)
            values.insert(0, spare)
        return _pack_ram(values, obs)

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


class FetchCells(PackedCells):
    """Fetch pick-and-place: an object-centred cell.

    Fields: the object position on a ``grid`` (metres) lattice, the object-to-goal distance
    bin, whether the object is near the gripper (touching / grasped), whether it is lifted
    off the table and whether it is at the target (``distance_threshold``).

    Args:
        grid: object position resolution in metres (0.08: with 0.04 the archive grew past
            20,000 cells and found no success in 200,000 steps on FetchPickAndPlace seed 0;
            with 0.08 seeds 0, 1 and 2 succeeded after 4.8k, 137k and 43k steps).
        goal_bins: upper edges of the distance-to-goal bins in metres.
        near: gripper-object distance below which the object counts as touched (metres).
        lift: height above the object's resting height that counts as lifted (metres).
        table_height: the object's resting height (0.42470 in FetchPickAndPlace).
        distance_threshold: the env's success distance (0.05).

    Examples:
        >>> import torch
        >>> obs = torch.zeros(1, 25); obs[0, 3:6] = torch.tensor([1.3, 0.75, 0.4247])
        >>> goal = torch.tensor([[1.3, 0.75, 0.4247]])
        >>> c = FetchCells()
        >>> c.decode(c.cells_from(obs, goal).numpy())["at_target"].tolist()
        [1]
    """

    fields = ("ox", "oy", "oz", "goal_bin", "near", "lifted", "at_target")

    games = ("Fetch",)

    def __init__(
        self,
        grid: float = 0.08,
        goal_bins: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3),
        near: float = 0.03,
        lift: float = 0.02,
        table_height: float = 0.42470,
        distance_threshold: float = 0.05,
        in_key: str = "observation",
        goal_key: str = "desired_goal",
    ) -> None:
        if grid <= 0:
            raise ValueError(f"grid must be > 0 metres, got {grid}")
        self.grid = grid
        self.goal_bins = torch.tensor(goal_bins, dtype=torch.float64)
        self.near = near
        self.lift = lift
        self.table_height = table_height
        self.distance_threshold = distance_threshold
        self.in_key = in_key
        self.goal_key = goal_key

    def __call__(self, tensordict):
        prefix = ("next",) if ("next", self.in_key) in tensordict.keys(True) else ()
        return self.cells_from(
            tensordict.get((*prefix, self.in_key)), tensordict.get((*prefix, self.goal_key))
        )

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        raise TypeError("FetchCells needs the goal too: call cells_from(obs, goal)")

    def cells_from(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Cell keys from Fetch observations ``[B, 25]`` and goals ``[B, 3]``."""
        obs = obs.to(torch.float64)
        goal = goal.to(torch.float64)
        obj = obs[..., 3:6]
        rel = obs[..., 6:9]
        grid = torch.floor(obj / self.grid).to(torch.int64) + 128
        dist = (obj - goal).norm(dim=-1)
        goal_bin = torch.bucketize(dist, self.goal_bins)
        near = (rel.norm(dim=-1) < self.near).to(torch.int64)
        lifted = (obj[..., 2] > self.table_height + self.lift).to(torch.int64)
        at_target = (dist < self.distance_threshold).to(torch.int64)
        return self._pack(
            [grid[..., 0], grid[..., 1], grid[..., 2], goal_bin, near, lifted, at_target]
        )
