"""The Go-Explore collector and its exploration policies."""

from torchrl_goexplore.collectors.explore import DynamicRepresentationConfig, GoExploreCollector
from torchrl_goexplore.collectors.kernel import ExplorationKernel
from torchrl_goexplore.collectors.policies import (
    RepeatedRandomContinuousPolicy,
    RepeatedRandomDiscretePolicy,
)
from torchrl_goexplore.collectors.rollouts import RolloutCollector, RolloutKernel
from torchrl_goexplore.collectors.workers import WorkerError

__all__ = [
    "DynamicRepresentationConfig",
    "ExplorationKernel",
    "GoExploreCollector",
    "RepeatedRandomContinuousPolicy",
    "RepeatedRandomDiscretePolicy",
    "RolloutCollector",
    "RolloutKernel",
    "WorkerError",
]
