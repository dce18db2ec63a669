"""The archive's position grids (``plot_cell_grids``)."""

from __future__ import annotations

import matplotlib.image
import numpy as np
import pytest

from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.plot import plot_cell_grids
from torchrl_goexplore.tasks.montezuma import MontezumaCells


def _archive():
    cells = MontezumaCells()
    fields = {
        "level": np.array([0, 0, 0, 0, 0]),
        "room": np.array([1, 1, 1, 0, 0]),
        "keys": np.array([0, 0, 1, 0, 0]),
        "x": np.array([3, 4, 4, 7, 0]),
        "y": np.array([9, 9, 10, 12, 0]),
    }
    keys = np.array([*cells.encode({k: v[:4] for k, v in fields.items()}), DONE_CELL])
    return keys, cells.decode(np.where(keys == DONE_CELL, 0, keys))


def test_one_panel_per_group_of_the_other_fields(tmp_path):
    keys, fields = _archive()
    path = tmp_path / "cells.png"
    # (room 1, keys 0), (room 1, keys 1), (room 0, keys 0); the done cell draws nothing
    assert plot_cell_grids(keys, fields, np.arange(5) * 10, path, goal=int(keys[2])) == 3
    assert matplotlib.image.imread(path).shape[-1] in (3, 4)


def test_max_panels_keeps_the_largest_groups(tmp_path):
    keys, fields = _archive()
    assert plot_cell_grids(keys, fields, np.ones(5), tmp_path / "c.png", max_panels=1) == 1


def test_a_missing_position_field_is_named(tmp_path):
    keys, fields = _archive()
    with pytest.raises(KeyError, match="'col' is not a field"):
        plot_cell_grids(keys, fields, np.ones(5), tmp_path / "c.png", x_field="col")


def test_only_the_done_cell_draws_nothing(tmp_path):
    path = tmp_path / "c.png"
    fields = {"room": np.array([0]), "x": np.array([0]), "y": np.array([0])}
    assert plot_cell_grids(np.array([DONE_CELL]), fields, np.ones(1), path) == 0
    assert not path.exists()
