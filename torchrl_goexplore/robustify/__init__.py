"""Robustification: backward curriculum and the env transform that starts from demos.

Work in progress: the PPO + SIL training loop and evaluation are not here yet.
"""

from torchrl_goexplore.robustify.curriculum import VIRTUAL_DEMO, BackwardCurriculum, sample_start
from torchrl_goexplore.robustify.transforms import BackwardStartTransform

__all__ = ["VIRTUAL_DEMO", "BackwardCurriculum", "BackwardStartTransform", "sample_start"]
