"""Worker plumbing shared by the systems: kernels in processes or Ray actors, rollouts.

:mod:`~torchrl_goexplore.collectors.workers` runs any kernel in the caller's process, in a
process or in a Ray actor; :class:`RolloutCollector` collects plain policy rollouts with
those workers. The exploration collector is :class:`torchrl_goexplore.explore.GoExploreCollector`.
"""

from torchrl_goexplore.collectors.rollouts import RolloutCollector, RolloutKernel
from torchrl_goexplore.collectors.workers import WorkerError

__all__ = ["RolloutCollector", "RolloutKernel", "WorkerError"]
