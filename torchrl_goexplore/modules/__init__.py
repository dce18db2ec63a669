"""Networks for robustification."""

from torchrl_goexplore.modules.policies import (
    AtariTorso,
    SharedTorsoCritic,
    make_atari_actor_critic,
    make_fetch_actor_critic,
    make_mlp_actor_critic,
)

__all__ = [
    "AtariTorso",
    "SharedTorsoCritic",
    "make_atari_actor_critic",
    "make_fetch_actor_critic",
    "make_mlp_actor_critic",
]
