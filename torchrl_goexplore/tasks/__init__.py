"""Tasks: one module a task, each declaring what the three systems need to know about it.

Built in: ``montezuma`` (:class:`~torchrl_goexplore.tasks.montezuma.MontezumaTask`),
``pitfall`` (:class:`~torchrl_goexplore.tasks.pitfall.PitfallTask`), ``downscaled`` (any
ALE game, :class:`~torchrl_goexplore.tasks.atari.DownscaledAtariTask`), ``fetch``
(:class:`~torchrl_goexplore.tasks.fetch.FetchTask`), ``maze`` (PointMaze and AntMaze,
:class:`~torchrl_goexplore.tasks.maze.MazeTask`) and ``corridor``
(:class:`~torchrl_goexplore.tasks.corridor.CorridorTask`). The command line's ``--cells``
names the task; :func:`get_task` returns it; a :class:`Task` subclass with a ``name``
defined anywhere is a task too (the docs' "Adding a task").
"""

from torchrl_goexplore.tasks.atari import AtariTask, DownscaledAtariTask
from torchrl_goexplore.tasks.base import Task, TaskError
from torchrl_goexplore.tasks.corridor import CorridorTask
from torchrl_goexplore.tasks.fetch import FetchCells, FetchTask
from torchrl_goexplore.tasks.maze import MazeCells, MazeTask
from torchrl_goexplore.tasks.montezuma import (
    MontezumaCells,
    MontezumaSelectionWeights,
    MontezumaTask,
)
from torchrl_goexplore.tasks.pitfall import PitfallCells, PitfallTask
from torchrl_goexplore.tasks.registry import get_task, task_classes, task_names

__all__ = [
    "AtariTask",
    "CorridorTask",
    "DownscaledAtariTask",
    "FetchCells",
    "FetchTask",
    "MazeCells",
    "MazeTask",
    "MontezumaCells",
    "MontezumaSelectionWeights",
    "MontezumaTask",
    "PitfallCells",
    "PitfallTask",
    "Task",
    "TaskError",
    "get_task",
    "task_classes",
    "task_names",
]
