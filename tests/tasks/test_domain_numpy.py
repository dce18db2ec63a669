"""The domain and maze cells of one state or a batch: computed on numpy, the keys of the torch
formula."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from torchrl_goexplore.tasks.maze import MazeCells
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


def maze_reference(xy: torch.Tensor, cells: MazeCells) -> torch.Tensor:
    xy = xy.to(torch.float64)
    per = cells.scaling / cells.split
    col = torch.floor((xy[..., 0] + cells.x_center) / per)
    row = torch.floor((cells.y_center - xy[..., 1]) / per)
    return _pack([row, col])


@pytest.mark.parametrize(("scaling", "split"), [(1.0, 1), (1.0, 3), (4.0, 8)])
@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_maze_cells_match_the_torch_formula(scaling, split, dtype) -> None:
    walls = [[1] * 12] + [[1] + [0] * 10 + [1] for _ in range(7)] + [[1] * 12]
    cells = MazeCells(walls, scaling=scaling, split=split)
    gen = torch.Generator().manual_seed(0)
    # positions inside the maze, past its walls (clamped keys) and on the cells' edges
    xy = (torch.rand(2990, 2, generator=gen, dtype=torch.float64) - 0.5) * 16 * scaling
    edges = torch.arange(-6, 7, dtype=torch.float64) * scaling / split
    xy = torch.cat([xy, torch.stack([edges, edges.flip(0)], -1)]).to(dtype)
    for obs in (xy, xy[5], xy.reshape(-1, 13, 2)[:, ::2]):
        keys = cells.cells(obs)
        assert keys.dtype == torch.int64 and keys.shape == obs.shape[:-1]
        assert torch.equal(keys, maze_reference(obs, cells))


def fetch_reference(obs: torch.Tensor, goal: torch.Tensor, cells) -> torch.Tensor:
    obs, goal = obs.to(torch.float64), goal.to(torch.float64)
    obj, rel = obs[..., 3:6], obs[..., 6:9]
    grid = torch.floor(obj / cells.grid).to(torch.int64) + 128
    dist = (obj - goal).norm(dim=-1)
    values = [
        grid[..., 0],
        grid[..., 1],
        grid[..., 2],
        torch.bucketize(dist, torch.as_tensor(cells.goal_bins)),
        rel.norm(dim=-1) < cells.near,
        obj[..., 2] > cells.table_height + cells.lift,
        dist < cells.distance_threshold,
    ]
    return _pack(values)


def test_fetch_cells_match_the_torch_formula() -> None:
    from torchrl_goexplore.envs.robotics import FetchExploreEnvFactory
    from torchrl_goexplore.tasks.fetch import FetchCells

    cells = FetchCells()
    gen = torch.Generator().manual_seed(0)
    # positions around the table, the floor and beyond, distances across every bin's edge
    obs = torch.rand(20000, 25, generator=gen, dtype=torch.float64) * 2.0 - 0.2
    goal = obs[:, 3:6] + (torch.rand(20000, 3, generator=gen, dtype=torch.float64) - 0.5) * 0.8
    # the states of a real episode under held random actions, in float32 as a buffer holds them
    env = FetchExploreEnvFactory("FetchPickAndPlace-v4", seed=0)()
    o, _ = env.reset()
    rng = np.random.default_rng(0)
    steps, action = [], np.zeros(4)
    for t in range(300):
        if t % 10 == 0:
            action = rng.uniform(-1, 1, 4)
        o, *_ = env.step(action.astype(np.float32))
        steps.append(np.concatenate([o["observation"], o["desired_goal"]]))
    env.close()
    real = torch.as_tensor(np.stack(steps))
    for o, g in (
        (obs, goal),
        (real[:, :25], real[:, 25:]),
        (real[:, :25].float(), real[:, 25:].float()),
    ):
        keys = cells.cells_from(o, g)
        assert keys.dtype == torch.int64 and keys.shape == o.shape[:-1]
        assert torch.equal(keys, fetch_reference(o, g, cells))
    assert cells.cells_from(obs[0], goal[0]).shape == ()  # one state
