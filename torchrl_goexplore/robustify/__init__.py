"""Robustification (Supplementary Algorithm 2): curriculum, env transforms, trainer, evaluation."""

from torchrl_goexplore.robustify.curriculum import VIRTUAL_DEMO, BackwardCurriculum, sample_start
from torchrl_goexplore.robustify.evaluate import bootstrap_ci, evaluate_policy, summarise_scores
from torchrl_goexplore.robustify.tasks import DownsampleFrames, RobustifyTask
from torchrl_goexplore.robustify.trainer import (
    Robustifier,
    RobustifyConfig,
    make_eval_env,
    make_train_env,
    shared_transforms,
)
from torchrl_goexplore.robustify.transforms import (
    BackwardStartTransform,
    NoopStart,
    StochasticActions,
)

__all__ = [
    "VIRTUAL_DEMO",
    "BackwardCurriculum",
    "BackwardStartTransform",
    "DownsampleFrames",
    "NoopStart",
    "Robustifier",
    "RobustifyConfig",
    "RobustifyTask",
    "StochasticActions",
    "bootstrap_ci",
    "evaluate_policy",
    "make_eval_env",
    "make_train_env",
    "sample_start",
    "shared_transforms",
    "summarise_scores",
]
