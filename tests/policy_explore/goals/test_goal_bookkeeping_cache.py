"""The goal transform's cached encodings and plain-Python temperature: the same values."""

from __future__ import annotations

import numpy as np
import torch

from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.policy_explore.goals import GoalRewardTransform
from torchrl_goexplore.policy_explore.goals.entropy import entropy_temperature, temperature
from torchrl_goexplore.tasks.montezuma import MontezumaCells


def test_temperature_is_entropy_temperature() -> None:
    for steps in range(0, 400, 7):
        for expected in (0, 1, 13, 50, 120):
            assert temperature(steps, expected) == entropy_temperature(steps, expected)


def test_cached_encodings_are_the_encoders() -> None:
    cells = MontezumaCells(in_key="ram")
    goals = GoalRewardTransform(cells)
    ram = torch.randint(
        0, 256, (64, 128), dtype=torch.uint8, generator=torch.Generator().manual_seed(1)
    )
    keys = [*cells.cells(ram).tolist(), DONE_CELL]
    for _ in range(2):  # computed, then read from the cache
        got = goals.encode(keys)
        assert got.dtype == torch.float32
        assert torch.equal(got, cells.one_hot(torch.tensor(keys)))
    got[0, 0] = 5.0  # a written entry does not reach the cache
    assert torch.equal(goals.encode(keys[:1]), cells.one_hot(torch.tensor(keys[:1])))
    assert np.array_equal(
        goals.encode([keys[3]])[0].numpy(), cells.one_hot(torch.tensor(keys[3])).numpy()
    )
