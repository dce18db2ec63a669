"""The learning layer shared by robustification and policy-based Go-Explore.

One PPO + SIL config (:class:`PPOConfig`, nested in each system's config), the PPO + SIL
update and value estimation (:mod:`~torchrl_goexplore.learning.update`),
learner checkpoints that load without running code (:mod:`~torchrl_goexplore.learning.checkpoint`),
and evaluation statistics (:mod:`~torchrl_goexplore.learning.evaluation`).
"""

from torchrl_goexplore.learning.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
from torchrl_goexplore.learning.config import PPOConfig, merge_settings
from torchrl_goexplore.learning.evaluation import (
    bootstrap_ci,
    evaluate_policy,
    seeded_torch,
    summarise_scores,
)
from torchrl_goexplore.learning.update import (
    collection_policy,
    compute_advantages,
    load_learner_state,
    make_loss,
    next_batch,
    next_state_values,
    ppo_sil_update,
    stale_actor_keys,
)

__all__ = [
    "CheckpointError",
    "PPOConfig",
    "bootstrap_ci",
    "collection_policy",
    "compute_advantages",
    "evaluate_policy",
    "load_checkpoint",
    "load_learner_state",
    "make_loss",
    "merge_settings",
    "next_batch",
    "next_state_values",
    "ppo_sil_update",
    "save_checkpoint",
    "seeded_torch",
    "stale_actor_keys",
    "summarise_scores",
]
