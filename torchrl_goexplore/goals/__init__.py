"""Policy-based Go-Explore (Supplementary Algorithm 3): goals, goal rewards, entropy."""

from torchrl_goexplore.goals.encoding import FieldOneHot, GoalEncoder
from torchrl_goexplore.goals.entropy import EXPLORE_EXPECTED_STEPS, entropy_temperature
from torchrl_goexplore.goals.exploration import (
    ExplorationGoal,
    GoalArchive,
    choose_exploration_goal,
)
from torchrl_goexplore.goals.trajectory import CellTrajectory, GoalEvent, SoftTrajectoryTracker
from torchrl_goexplore.goals.transforms import GoalRewardTransform

__all__ = [
    "EXPLORE_EXPECTED_STEPS",
    "CellTrajectory",
    "ExplorationGoal",
    "FieldOneHot",
    "GoalArchive",
    "GoalEncoder",
    "GoalEvent",
    "GoalRewardTransform",
    "SoftTrajectoryTracker",
    "choose_exploration_goal",
    "entropy_temperature",
]
