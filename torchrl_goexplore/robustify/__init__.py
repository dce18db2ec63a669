"""Robustification: the backward curriculum (work in progress: see the issue tracker)."""

from torchrl_goexplore.robustify.curriculum import VIRTUAL_DEMO, BackwardCurriculum

__all__ = ["VIRTUAL_DEMO", "BackwardCurriculum"]
