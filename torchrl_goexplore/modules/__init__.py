"""Networks for robustification and policy-based Go-Explore."""

from torchrl_goexplore.modules.goal_policy import (
    JointHead,
    TemperedLogits,
    make_goal_conditioned_actor_critic,
)
from torchrl_goexplore.modules.policies import (
    AtariTorso,
    SharedTorsoCritic,
    make_atari_actor_critic,
    make_fetch_actor_critic,
    make_mlp_actor_critic,
    make_mlp_gaussian_actor_critic,
)

__all__ = [
    "AtariTorso",
    "JointHead",
    "SharedTorsoCritic",
    "TemperedLogits",
    "make_atari_actor_critic",
    "make_fetch_actor_critic",
    "make_goal_conditioned_actor_critic",
    "make_mlp_actor_critic",
    "make_mlp_gaussian_actor_critic",
]
