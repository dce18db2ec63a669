"""Loss modules for robustification: SIL (equations 8-10) and PPO + SIL + L2 (equation 1)."""

from torchrl_goexplore.objectives.ppo_sil import PPOSILLoss
from torchrl_goexplore.objectives.sil import SILLoss

__all__ = ["PPOSILLoss", "SILLoss"]
