"""Robustification (Supplementary Algorithm 2): curriculum, env transforms, trainer, evaluation."""

from torchrl_goexplore.robustify.checkpoint import CheckpointError, load_checkpoint
from torchrl_goexplore.robustify.config import RobustifyConfig
from torchrl_goexplore.robustify.curriculum import VIRTUAL_DEMO, BackwardCurriculum, sample_start
from torchrl_goexplore.robustify.envs import (
    make_eval_env,
    make_robustify_env,
    make_train_env,
    num_sil_envs,
    shared_transforms,
)
from torchrl_goexplore.robustify.evaluate import bootstrap_ci, evaluate_policy, summarise_scores
from torchrl_goexplore.robustify.learning import (
    compute_advantages,
    make_loss,
    make_networks,
    next_state_values,
    ppo_sil_update,
    stale_actor_keys,
)
from torchrl_goexplore.robustify.tasks import DownsampleFrames, RobustifyTask
from torchrl_goexplore.robustify.trainer import Robustifier, evaluate_actor
from torchrl_goexplore.robustify.transforms import (
    BackwardStartTransform,
    NoopStart,
    StochasticActions,
)

__all__ = [
    "VIRTUAL_DEMO",
    "BackwardCurriculum",
    "BackwardStartTransform",
    "CheckpointError",
    "DownsampleFrames",
    "NoopStart",
    "Robustifier",
    "RobustifyConfig",
    "RobustifyTask",
    "StochasticActions",
    "bootstrap_ci",
    "compute_advantages",
    "evaluate_actor",
    "evaluate_policy",
    "load_checkpoint",
    "make_eval_env",
    "make_loss",
    "make_networks",
    "make_robustify_env",
    "make_train_env",
    "next_state_values",
    "num_sil_envs",
    "ppo_sil_update",
    "sample_start",
    "shared_transforms",
    "stale_actor_keys",
    "summarise_scores",
]
