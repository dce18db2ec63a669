"""The learning side of policy-based Go-Explore: its networks (the task's), the end of a
return at the goal, and the packing of the steps an update reads."""

from __future__ import annotations

from typing import Any

from tensordict import TensorDictBase

from torchrl_goexplore.policy_explore.config import PolicyExploreConfig
from torchrl_goexplore.policy_explore.packing import pack_masked_steps
from torchrl_goexplore.policy_explore.tasks import run_task

__all__ = ["end_returns_at_goal", "make_policy_networks", "pack_for_update"]


def end_returns_at_goal(batch: TensorDictBase, exploring_key: str = "exploring") -> None:
    """Marks the steps that reach the final goal ``done`` and ``terminated`` (in place):
    the return ends there, and the exploration that follows is no part of it.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> f = lambda v: torch.tensor([v])
        >>> batch = TensorDict({"exploring": f([False, False, True]), "next": {
        ...     "exploring": f([False, True, True]), "done": f([[False]] * 3),
        ...     "terminated": f([[False]] * 3)}}, [1, 3])
        >>> end_returns_at_goal(batch)
        >>> batch["next", "done"].squeeze(-1).tolist()
        [[False, True, False]]
    """
    reached = batch.get(("next", exploring_key)) & ~batch.get(exploring_key)
    for key in ("done", "terminated"):
        entry = batch.get(("next", key))
        batch.set(("next", key), entry | reached.reshape(entry.shape))


def pack_for_update(
    batch: TensorDictBase, num_envs: int
) -> tuple[TensorDictBase, TensorDictBase | None]:
    """The steps the update reads (:func:`~torchrl_goexplore.policy_explore.packing.
    pack_masked_steps`): the exploring envs' returning steps (``loss_mask``) and the SIL
    actors' replayed steps (``sil_mask``, ``None`` without SIL actors), each group packed
    in its own rows. The update's losses are those of the whole batch; exploration steps,
    which carry no gradient, cost no forward or backward pass."""
    ppo = pack_masked_steps(batch[:num_envs])
    if batch.shape[0] == num_envs:
        return ppo, None
    return ppo, pack_masked_steps(batch[num_envs:], mask_key="sil_mask")


def make_policy_networks(config: PolicyExploreConfig) -> tuple[Any, Any, Any]:
    """``(actor, critic, gru)`` of a run: the task's goal-conditioned network
    (:meth:`Task.goal_networks <torchrl_goexplore.tasks.Task.goal_networks>`: the paper's
    conv-GRU on Atari, an MLP-GRU with a tanh-Gaussian policy on a maze) for the env's
    actions and the cells' goal encoding."""
    return run_task(config).goal_networks(config)
