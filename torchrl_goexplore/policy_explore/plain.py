"""The plain-PPO control of policy-based Go-Explore: :class:`FixedGoal`.

It stands in for the goal selection, the sub-goal rewards and the exploration mode in the
control run (``goexplore policy-explore --plain-ppo``): one goal input for every episode,
the game reward alone, no exploration phase, with the same keys as the transforms it
replaces, so the network and the trainer are those of Go-Explore.
"""

from __future__ import annotations

import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import Transform

from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.policy_explore.goals.encoding import GoalEncoder

__all__ = ["FixedGoal"]


class FixedGoal(Transform):
    """The goal entries of plain PPO: one fixed goal, the game reward, never exploring.

    Replaces :class:`~torchrl_goexplore.policy_explore.transforms.GoalSelector`, the goal
    transform and :class:`~torchrl_goexplore.policy_explore.exploring.ExplorationMode` in the
    control run of policy-based Go-Explore (``PolicyExploreConfig.plain_ppo``): the same
    goal-conditioned network reads the same entries, but the goal input is the encoding of
    ``goal`` in every state of every episode, the reward is the game reward clipped to
    ``reward_clip`` (the goal transform's clip, without its sub-goal rewards), the episode
    runs to the env's own end (no no-progress cut), and no state is exploring, so every step
    trains PPO. It also writes what the trainer reads of a goal env: the final goal, no
    return attempt, no SIL replay.

    Args:
        encoder: encodes ``goal`` (``one_hot`` and ``one_hot_size``: domain cells).
        goal: the goal cell key (default: the end-of-episode cell, which every task's cells
            encode).
        reward_clip: bounds of the game reward.
        reward_key: the env's reward.
        goal_key, goal_encoding_key, entropy_key, exploring_key: entries written (the
            goal env's, as the goal transform names them).
        goal_reward_key, final_goal_key, attempt_key, sil_key: entries written (the goal
            env's: the goal reward, the selector's, the replay's).

    Examples:
        >>> from torchrl.envs import GymWrapper, TransformedEnv
        >>> from torchrl_goexplore.envs.toy import CodeCorridorEnv, CorridorCells
        >>> from torchrl_goexplore.policy_explore.goals import FieldOneHot
        >>> cells = CorridorCells()
        >>> env = TransformedEnv(
        ...     GymWrapper(CodeCorridorEnv(length=4), categorical_action_encoding=True),
        ...     FixedGoal(FieldOneHot(cells, {"position": 5})))
        >>> td = env.rand_step(env.reset())["next"]
        >>> int(td["goal_cell"]), td["goal"].tolist(), bool(td["exploring"])
        (-1, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0], False)
    """

    def __init__(
        self,
        encoder: GoalEncoder,
        goal: int = DONE_CELL,
        *,
        reward_clip: tuple[float, float] = (-2.0, 2.0),
        reward_key: str = "reward",
        goal_key: str = "goal_cell",
        goal_encoding_key: str = "goal",
        entropy_key: str = "entropy_temperature",
        exploring_key: str = "exploring",
        goal_reward_key: str = "goal_reward",
        final_goal_key: str = "final_goal",
        attempt_key: str = "return_attempt",
        sil_key: str = "sil_mask",
    ) -> None:
        out_keys = [
            goal_key, goal_encoding_key, entropy_key, exploring_key, goal_reward_key,
            final_goal_key, attempt_key, sil_key,
        ]  # fmt: skip
        super().__init__(in_keys=[], out_keys=out_keys)
        if not isinstance(encoder, GoalEncoder):
            raise TypeError(
                f"encoder must encode goals (one_hot / one_hot_size), got {type(encoder).__name__}"
            )
        low, high = reward_clip
        if not low <= high:
            raise ValueError(f"reward_clip must be (low, high) with low <= high, got {reward_clip}")
        self.goal, self.reward_clip = int(goal), (float(low), float(high))
        self.reward_key = reward_key
        self.goal_key, self.goal_encoding_key = goal_key, goal_encoding_key
        self.entropy_key, self.exploring_key = entropy_key, exploring_key
        self.goal_reward_key, self.final_goal_key = goal_reward_key, final_goal_key
        self.attempt_key, self.sil_key = attempt_key, sil_key
        self.encoding = encoder.one_hot(torch.tensor([self.goal])).to(torch.float32)[0]

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        flag = Categorical(2, shape=shape, dtype=torch.bool)
        observation_spec[self.goal_key] = Unbounded(shape=shape, dtype=torch.int64)
        observation_spec[self.goal_encoding_key] = Bounded(
            low=0.0, high=1.0, shape=(*shape, len(self.encoding)), dtype=torch.float32
        )
        observation_spec[self.entropy_key] = Unbounded(shape=(*shape, 1), dtype=torch.float32)
        observation_spec[self.goal_reward_key] = Unbounded(shape=(*shape, 1), dtype=torch.float32)
        observation_spec[self.final_goal_key] = Unbounded(shape=shape, dtype=torch.int64)
        for key in (self.exploring_key, self.attempt_key, self.sil_key):
            observation_spec[key] = flag.clone()
        return observation_spec

    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        old = reward_spec[self.reward_key]
        low, high = self.reward_clip
        reward_spec[self.reward_key] = Bounded(low=low, high=high, shape=old.shape, dtype=old.dtype)
        return reward_spec

    def _write(self, td: TensorDictBase) -> TensorDictBase:
        shape, device = td.batch_size, td.device
        goal = torch.full(shape, self.goal, dtype=torch.int64, device=device)
        false = torch.zeros(shape, dtype=torch.bool, device=device)
        td.set(self.goal_key, goal)
        td.set(self.final_goal_key, goal.clone())
        td.set(self.goal_encoding_key, self.encoding.to(device).expand(*shape, -1).clone())
        td.set(self.entropy_key, torch.ones(*shape, 1, device=device))
        td.set(self.goal_reward_key, torch.zeros(*shape, 1, device=device))
        for key in (self.exploring_key, self.attempt_key, self.sil_key):
            td.set(key, false.clone())
        return td

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        return self._write(tensordict_reset)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        low, high = self.reward_clip
        next_tensordict.set(self.reward_key, next_tensordict.get(self.reward_key).clamp(low, high))
        return self._write(next_tensordict)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict
