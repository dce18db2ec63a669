"""Robustification (Supplementary Algorithm 2): curriculum, env transforms, trainer."""

from torchrl_goexplore.robustify.config import RobustifyConfig
from torchrl_goexplore.robustify.curriculum import VIRTUAL_DEMO, BackwardCurriculum, sample_start
from torchrl_goexplore.robustify.demos import load_demos
from torchrl_goexplore.robustify.envs import make_robustify_env
from torchrl_goexplore.robustify.evaluation import evaluate_actor
from torchrl_goexplore.robustify.single_env import (
    make_eval_env,
    make_train_env,
    num_sil_envs,
    shared_transforms,
)
from torchrl_goexplore.robustify.tasks import RobustifyTask, make_networks
from torchrl_goexplore.robustify.trainer import Robustifier
from torchrl_goexplore.robustify.transforms import BackwardStartTransform, NoopStart

__all__ = [
    "VIRTUAL_DEMO",
    "BackwardCurriculum",
    "BackwardStartTransform",
    "NoopStart",
    "Robustifier",
    "RobustifyConfig",
    "RobustifyTask",
    "evaluate_actor",
    "load_demos",
    "make_eval_env",
    "make_networks",
    "make_robustify_env",
    "make_train_env",
    "num_sil_envs",
    "sample_start",
    "shared_transforms",
]
