"""Policy-based Go-Explore (Supplementary Algorithm 3) on Atari: goal env, trainer, evaluation."""

from torchrl_goexplore.policy_explore.atari import (
    CELL_KINDS,
    PixelsAndRam,
    PolicyExploreGymFactory,
    make_cells,
)
from torchrl_goexplore.policy_explore.config import PolicyExploreConfig
from torchrl_goexplore.policy_explore.envs import make_goal_env, make_one_goal_env
from torchrl_goexplore.policy_explore.transforms import (
    ExecutedAction,
    ExplorationMode,
    GoalSelector,
    best_cell,
    goal_trajectory,
)

__all__ = [
    "CELL_KINDS",
    "ExecutedAction",
    "ExplorationMode",
    "GoalSelector",
    "PixelsAndRam",
    "PolicyExploreConfig",
    "PolicyExploreGymFactory",
    "best_cell",
    "goal_trajectory",
    "make_cells",
    "make_goal_env",
    "make_one_goal_env",
]
