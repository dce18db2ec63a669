"""Cell representations: domain knowledge (Montezuma, Pitfall, Fetch) and downscaled frames."""

from torchrl_goexplore.cells.base import DONE_CELL, CellRepresentation
from torchrl_goexplore.cells.domain import (
    FetchCells,
    MontezumaCells,
    MontezumaSelectionWeights,
    PackedCells,
    PitfallCells,
)
from torchrl_goexplore.cells.downscale import (
    DownscaleCells,
    DynamicDownscaleSearch,
    FramePool,
    area_downscale,
    area_weights,
    downscale_objective,
    quantised_keys,
    summed_area_table,
)

__all__ = [
    "DONE_CELL",
    "CellRepresentation",
    "DownscaleCells",
    "DynamicDownscaleSearch",
    "FetchCells",
    "FramePool",
    "MontezumaCells",
    "MontezumaSelectionWeights",
    "PackedCells",
    "PitfallCells",
    "area_downscale",
    "area_weights",
    "downscale_objective",
    "quantised_keys",
    "summed_area_table",
]
