"""The Go-Explore archive: the cell table, selection rules, the trajectory log, archive files."""

from torchrl_goexplore.archive.io import FORMAT_VERSION, ArchiveError
from torchrl_goexplore.archive.log import TrajectoryLog
from torchrl_goexplore.archive.selection import ActionCountWeights, SelectionRule, SelectionWeights
from torchrl_goexplore.archive.table import Archive, is_better

__all__ = [
    "FORMAT_VERSION",
    "Archive",
    "ActionCountWeights",
    "ArchiveError",
    "SelectionRule",
    "SelectionWeights",
    "TrajectoryLog",
    "is_better",
]
