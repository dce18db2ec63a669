"""Loss modules for robustification."""

from torchrl_goexplore.objectives.sil import SILLoss

__all__ = ["SILLoss"]
