"""Policy-based Go-Explore (Supplementary Algorithm 3): goals, rewards, entropy, archive."""

from torchrl_goexplore.policy_explore.goals.archive import (
    POLICY_ARCHIVE_FORMAT_VERSION,
    PolicyArchive,
)
from torchrl_goexplore.policy_explore.goals.encoding import FieldOneHot, GoalEncoder
from torchrl_goexplore.policy_explore.goals.entropy import (
    EXPLORE_EXPECTED_STEPS,
    entropy_temperature,
)
from torchrl_goexplore.policy_explore.goals.exploration import (
    ExplorationGoal,
    GoalArchive,
    choose_exploration_goal,
)
from torchrl_goexplore.policy_explore.goals.trajectory import (
    CellTrajectory,
    GoalEvent,
    SoftTrajectoryTracker,
)
from torchrl_goexplore.policy_explore.goals.transforms import GoalRewardTransform

__all__ = [
    "EXPLORE_EXPECTED_STEPS",
    "POLICY_ARCHIVE_FORMAT_VERSION",
    "CellTrajectory",
    "ExplorationGoal",
    "FieldOneHot",
    "GoalArchive",
    "GoalEncoder",
    "GoalEvent",
    "GoalRewardTransform",
    "PolicyArchive",
    "SoftTrajectoryTracker",
    "choose_exploration_goal",
    "entropy_temperature",
]
