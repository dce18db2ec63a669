"""Exploration with simulator restore (Supplementary Algorithm 1).

:class:`GoExploreCollector` (a TorchRL ``BaseCollector``) and the kernel it runs in its
workers, the repeated-random exploration policies, its checkpoint files
(:func:`save_collector`, :func:`restore_collector`), and :mod:`~torchrl_goexplore.explore.run`,
the run loop of ``goexplore explore`` (checkpoints, logs, summary).
"""

from torchrl_goexplore.explore.checkpoint import restore_collector, save_collector
from torchrl_goexplore.explore.collector import GoExploreCollector
from torchrl_goexplore.explore.kernel import ExplorationKernel
from torchrl_goexplore.explore.policies import (
    RepeatedRandomContinuousPolicy,
    RepeatedRandomDiscretePolicy,
)

__all__ = [
    "ExplorationKernel",
    "GoExploreCollector",
    "RepeatedRandomContinuousPolicy",
    "RepeatedRandomDiscretePolicy",
    "restore_collector",
    "save_collector",
]
