"""The domain cells of one state or a batch: computed on numpy, the keys of the torch formula."""

from __future__ import annotations

import pytest
import torch

from torchrl_goexplore.tasks.montezuma import MontezumaCells
from torchrl_goexplore.tasks.pitfall import PitfallCells


def _pack(values: list[torch.Tensor]) -> torch.Tensor:
    key = torch.zeros_like(values[0], dtype=torch.int64)
    for v in values:
        key = key * 256 + v.to(torch.int64).clamp(0, 255)
    return key


def montezuma_reference(ram: torch.Tensor, cells: MontezumaCells) -> torch.Tensor:
    ram = ram.to(torch.int64)
    inv = ram[..., 65] & 0x0E
    keys = ((inv >> 1) & 1) + ((inv >> 2) & 1) + ((inv >> 3) & 1)
    values = [
        ram[..., 57],
        ram[..., 3],
        keys,
        ram[..., 42] * cells.x_repeat // cells.grid,
        ram[..., 43] // cells.grid,
    ]
    if cells.lives:
        values.insert(0, ram[..., 58])
    return _pack(values)


def pitfall_reference(ram: torch.Tensor, cells: PitfallCells) -> torch.Tensor:
    ram = ram.to(torch.int64)
    values = [ram[..., 1], ram[..., 97] * cells.x_repeat // cells.grid, ram[..., 105] // cells.grid]
    if cells.lives:
        tally = ram[..., 0] >> 4
        values.insert(0, (tally & 1) + ((tally >> 1) & 1) + ((tally >> 2) & 1) + ((tally >> 3) & 1))
    return _pack(values)


@pytest.mark.parametrize(
    ("cells", "reference"),
    [
        (MontezumaCells(), montezuma_reference),
        (MontezumaCells(lives=True, x_repeat=1, grid=8), montezuma_reference),
        (PitfallCells(), pitfall_reference),
        (PitfallCells(lives=True), pitfall_reference),
    ],
)
def test_cells_match_the_torch_formula_for_any_shape(cells, reference) -> None:
    ram = torch.randint(
        0, 256, (4000, 128), dtype=torch.uint8, generator=torch.Generator().manual_seed(0)
    )
    for obs in (ram, ram[7], ram.reshape(40, 100, 128), ram[:, ::1][::2]):
        keys = cells.cells(obs)
        expected = reference(obs, cells)
        assert keys.dtype == torch.int64 and keys.shape == obs.shape[:-1]
        assert torch.equal(keys, expected)
