"""Policy-based Go-Explore (Supplementary Algorithm 3) on Atari games and robot mazes: goal
env, trainer, evaluation."""

from torchrl_goexplore.policy_explore.checkpoint import load_policy_checkpoint
from torchrl_goexplore.policy_explore.config import PolicyExploreConfig
from torchrl_goexplore.policy_explore.envs import ROLES, make_goal_env, make_one_goal_env
from torchrl_goexplore.policy_explore.evaluate import GOALS, evaluate_actor, evaluate_return
from torchrl_goexplore.policy_explore.exploring import ExplorationMode
from torchrl_goexplore.policy_explore.learning import (
    end_returns_at_goal,
    make_policy_networks,
    pack_for_update,
)
from torchrl_goexplore.policy_explore.packing import needed_runs, pack_masked_steps
from torchrl_goexplore.policy_explore.plain import FixedGoal
from torchrl_goexplore.policy_explore.sil import (
    TrajectoryReplay,
    draw_sil_goal,
    sil_returns,
    step_cells,
)
from torchrl_goexplore.policy_explore.tasks import (
    action_dim,
    archive_settings,
    goal_task_names,
    make_cells,
    run_task,
)
from torchrl_goexplore.policy_explore.trainer import PolicyExplorer
from torchrl_goexplore.policy_explore.transforms import GoalSelector, goal_trajectory

__all__ = [
    "GOALS",
    "ROLES",
    "ExplorationMode",
    "FixedGoal",
    "GoalSelector",
    "PolicyExploreConfig",
    "PolicyExplorer",
    "TrajectoryReplay",
    "action_dim",
    "archive_settings",
    "draw_sil_goal",
    "end_returns_at_goal",
    "evaluate_actor",
    "evaluate_return",
    "goal_trajectory",
    "goal_task_names",
    "load_policy_checkpoint",
    "make_cells",
    "make_goal_env",
    "make_one_goal_env",
    "make_policy_networks",
    "needed_runs",
    "pack_for_update",
    "pack_masked_steps",
    "run_task",
    "sil_returns",
    "step_cells",
]
