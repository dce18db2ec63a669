"""Cell representations: the protocol, packed domain keys and downscaled frames.

The domain-knowledge cells (Montezuma's Revenge, Pitfall, Fetch) live beside their tasks
in :mod:`torchrl_goexplore.tasks`.
"""

from torchrl_goexplore.cells.base import DONE_CELL, CellRepresentation
from torchrl_goexplore.cells.downscale import (
    DownscaleCells,
    DynamicDownscaleSearch,
    DynamicRepresentationConfig,
    FramePool,
    area_downscale,
    area_weights,
    downscale_objective,
    quantised_keys,
    summed_area_table,
)
from torchrl_goexplore.cells.packed import NO_NEIGHBOUR, PackedCells

__all__ = [
    "DONE_CELL",
    "NO_NEIGHBOUR",
    "CellRepresentation",
    "DownscaleCells",
    "DynamicDownscaleSearch",
    "DynamicRepresentationConfig",
    "FramePool",
    "PackedCells",
    "area_downscale",
    "area_weights",
    "downscale_objective",
    "quantised_keys",
    "summed_area_table",
]
