"""The Go-Explore collector and its exploration policies."""

from torchrl_goexplore.collectors.explore import (
    DynamicRepresentationConfig,
    ExplorationKernel,
    GoExploreCollector,
)
from torchrl_goexplore.collectors.policies import (
    RepeatedRandomContinuousPolicy,
    RepeatedRandomDiscretePolicy,
)

__all__ = [
    "DynamicRepresentationConfig",
    "ExplorationKernel",
    "GoExploreCollector",
    "RepeatedRandomContinuousPolicy",
    "RepeatedRandomDiscretePolicy",
]
