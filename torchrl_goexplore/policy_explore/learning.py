"""The learning side of policy-based Go-Explore: its networks, the end of a return at
the goal, and the packing of the steps an update reads."""

from __future__ import annotations

from typing import Any

import numpy as np
from tensordict import TensorDictBase

from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.modules.goal_policy import make_goal_conditioned_actor_critic
from torchrl_goexplore.policy_explore.atari import PolicyExploreGymFactory, make_cells
from torchrl_goexplore.policy_explore.config import PolicyExploreConfig
from torchrl_goexplore.policy_explore.packing import pack_masked_steps

__all__ = ["count_rooms", "end_returns_at_goal", "make_policy_networks", "pack_for_update"]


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


def count_rooms(cells: Any, keys: np.ndarray) -> int:
    """Distinct (level, room) pairs among cell keys (the end-of-episode cell left out).

    Examples:
        >>> from torchrl_goexplore.tasks.montezuma import MontezumaCells
        >>> cells = MontezumaCells()
        >>> keys = [cells.encode({"level": 0, "room": r, "keys": 0, "x": 1, "y": 1})
        ...         for r in (1, 1, 0)]
        >>> count_rooms(cells, np.array(keys + [-1]))
        2
    """
    keys = np.asarray(keys, dtype=np.int64)
    keys = keys[keys != DONE_CELL]
    if len(keys) == 0:
        return 0
    fields = cells.decode(keys)
    level = fields.get("level", np.zeros_like(keys))
    return len(set(zip(level.tolist(), fields["room"].tolist())))


def make_policy_networks(config: PolicyExploreConfig) -> tuple[Any, Any, Any]:
    """``(actor, critic, gru)`` of a run: the paper's goal-conditioned network
    (:func:`~torchrl_goexplore.modules.goal_policy.make_goal_conditioned_actor_critic`) for
    the game's actions and the cells' goal encoding."""
    game = PolicyExploreGymFactory(config.env_id, config.resolved_end_on_death())()
    num_actions = int(game.action_space.n)
    game.close()
    return make_goal_conditioned_actor_critic(
        num_actions,
        make_cells(config.cells, config.env_id).one_hot_size,
        widths=tuple(config.widths),
        hidden=config.hidden,
        frames=config.frame_stack,
        grey=config.grey,
    )
