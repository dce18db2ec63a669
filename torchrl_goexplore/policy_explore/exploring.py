"""RANDSELECT at the final goal (Algorithm 3): :class:`ExplorationMode`.

For the rest of an episode that reached its final goal: random actions (uniform: over the
discrete actions, or in the bounds of a continuous action; held ``Geom(1 / hold_mean)``
steps) with probability ``random_prob``, else policy exploration toward exploration goals
(:class:`~torchrl_goexplore.policy_explore.goals.exploration.ExplorationGoal`), each
reached one paying ``r^G``. Works on an env of batch size ``[]`` or ``[B]`` with a state,
settings and random generators per env (:mod:`~torchrl_goexplore.envs.per_env`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Categorical, Composite
from torchrl.envs import Transform

from torchrl_goexplore.envs.per_env import per_env, per_env_seeds, reset_rows
from torchrl_goexplore.policy_explore.goals.archive import PolicyArchive
from torchrl_goexplore.policy_explore.goals.exploration import ExplorationGoal, Neighbours
from torchrl_goexplore.policy_explore.goals.transforms import GoalRewardTransform

__all__ = ["ExplorationMode"]


class _ArchiveOrEpisode:
    """The archive exploration goals are drawn from, or, while it has no selectable cell
    (the first episodes of a run), the cells env ``index``'s episode reached, uniformly."""

    def __init__(self, archive: PolicyArchive, goals: GoalRewardTransform, index: int) -> None:
        self.archive, self.goals, self.index = archive, goals, index

    def _selectable(self) -> bool:
        return len(self.archive) > 0 and self.archive.selection_weights().sum() > 0

    @property
    def cells(self) -> np.ndarray:
        if self._selectable():
            return self.archive.cells
        return np.array(sorted(self.goals.reached(self.index)), dtype=np.int64)

    def selection_weights(self) -> np.ndarray:
        if self._selectable():
            return self.archive.selection_weights()
        return np.ones(len(self.goals.reached(self.index)))

    def __contains__(self, cell: int) -> bool:
        return cell in self.archive


class ExplorationMode(Transform):
    """RANDSELECT at the final goal, random actions, and the goals of policy exploration.

    When ``goals`` marks the episode exploring (its final goal reached, or the start is the
    final goal), the mode of the rest of the episode is drawn: random with probability
    ``random_prob``, else the policy. Random mode replaces every action, before sticky
    actions (place this transform after them in a ``Compose``: inverse transforms run
    last-to-first), with a uniform action held ``Geom(1 / hold_mean)`` steps: one of the
    actions of a discrete (``Categorical``) action spec, or a vector drawn uniformly in the
    bounds of a ``Bounded`` one. Policy mode draws exploration goals (GETEXPLORATIONGOAL)
    from the last cell reached, writes the current one as the goal (``goal_cell`` and its
    encoding, in place of the final goal) and pays ``goal_reward`` (``r^G``) into the
    reward and ``goal_reward`` entries when one is reached. Writes, beside each state,
    whether the action taken from it is random (``random_key``). On an env of batch size
    ``[B]`` each env has its own mode and generator.

    Args:
        goals: the episode's goal transform (placed before this one).
        neighbours: the grid neighbours of cells (the domain cells' ``neighbours``).
        archive: the archive exploration goals are drawn from.
        random_prob: probability of random exploration (one, or one per env).
        hold_mean: mean number of steps a random action is held.
        goal_reward: reward of a reached exploration goal (default: ``goals.final_reward``).
        horizon: steps without reaching an exploration goal before a new one is drawn.
        unknown_prob, neighbour_prob: see
            :func:`~torchrl_goexplore.policy_explore.goals.exploration.choose_exploration_goal`.
        seed: seed of the draws (one, ``seed + i`` for env ``i``, or one per env).
        random_key: the flag written.

    Attributes:
        modes: each env's mode: -1 returning, 0 policy exploration, 1 random exploration.
        explore_goals: each env's
            :class:`~torchrl_goexplore.policy_explore.goals.exploration.ExplorationGoal`.

    Examples:
        >>> from torchrl.envs import Compose, GymWrapper, TransformedEnv
        >>> from torchrl_goexplore.envs.toy import CodeCorridorEnv, CorridorCells
        >>> from torchrl_goexplore.policy_explore.goals import FieldOneHot
        >>> from torchrl_goexplore.policy_explore.transforms import GoalSelector
        >>> cells, archive = CorridorCells(), PolicyArchive()
        >>> goals = GoalRewardTransform(cells, FieldOneHot(cells, {"position": 5}))
        >>> line = lambda k: np.stack([k - 1, k + 1, k * 0 - 1, k * 0 - 1], 1)
        >>> mode = ExplorationMode(goals, line, archive, random_prob=1.0)
        >>> env = TransformedEnv(
        ...     GymWrapper(CodeCorridorEnv(length=4), categorical_action_encoding=True),
        ...     Compose(GoalSelector(goals, archive), goals, mode))
        >>> bool(env.reset()["random_explore"])  # exploring from the start, at random
        True
    """

    def __init__(
        self,
        goals: GoalRewardTransform,
        neighbours: Neighbours,
        archive: PolicyArchive,
        *,
        random_prob: float | Sequence[float] = 0.5,
        hold_mean: float = 20.0,
        goal_reward: float | None = None,
        horizon: int = 100,
        unknown_prob: float = 0.1,
        neighbour_prob: float = 0.25,
        seed: int | Sequence[int] = 0,
        random_key: str = "random_explore",
        action_key: str = "action",
    ) -> None:
        super().__init__(in_keys=[], out_keys=[random_key])
        if not isinstance(goals, GoalRewardTransform):
            raise TypeError(f"goals must be a GoalRewardTransform, got {type(goals).__name__}")
        probs = list(random_prob) if isinstance(random_prob, Sequence) else [random_prob]
        if not probs or not all(0.0 <= p <= 1.0 for p in probs):
            raise ValueError(f"random_prob must be in [0, 1] (one per env), got {random_prob}")
        if not hold_mean >= 1.0:
            raise ValueError(f"hold_mean must be >= 1 step, got {hold_mean}")
        if horizon < 1:
            raise ValueError(f"horizon must be >= 1 step, got {horizon}")
        vars(self).update(_goals=goals, archive=archive)
        self.neighbours = neighbours
        self.random_prob, self.hold_mean = random_prob, float(hold_mean)
        self.goal_reward = goals.final_reward if goal_reward is None else float(goal_reward)
        self.horizon, self.unknown_prob, self.neighbour_prob = horizon, unknown_prob, neighbour_prob
        self.seed = seed
        self.random_key, self.action_key = random_key, action_key
        self.modes: list[int] = []
        self.explore_goals: list[ExplorationGoal] = []
        self._probs: list[float] = []
        self._rngs: list[np.random.Generator] = []
        self._held: list[int | np.ndarray] = []
        self._left: list[int] = []
        self._actions = 0  # the discrete actions' count; 0 for continuous ones
        self._low = self._high = np.zeros(0)  # per env, the continuous actions' bounds

    @property
    def goals(self) -> GoalRewardTransform:
        """The episode's goal transform."""
        return self._goals

    # -- specs ---------------------------------------------------------------------
    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        observation_spec[self.random_key] = Categorical(2, shape=shape, dtype=torch.bool)
        return observation_spec

    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        key = self.goals.reward_key
        old = reward_spec[key]
        high = max(float(old.space.high.max()), self.goals.reward_clip[1] + self.goal_reward)
        low = min(float(old.space.low.min()), self.goals.reward_clip[0] + min(0, self.goal_reward))
        reward_spec[key] = Bounded(low=low, high=high, shape=old.shape, dtype=old.dtype)
        return reward_spec

    # -- episodes ------------------------------------------------------------------
    def _setup(self, n: int) -> None:
        if len(self._rngs) == n:
            return
        self._probs = [float(p) for p in per_env(self.random_prob, n, "random_prob")]
        self._rngs = [np.random.default_rng(s) for s in per_env_seeds(self.seed, n)]
        self.explore_goals = [
            ExplorationGoal(
                self.neighbours,
                _ArchiveOrEpisode(self.archive, self.goals, i),
                rng,
                horizon=self.horizon,
                unknown_prob=self.unknown_prob,
                neighbour_prob=self.neighbour_prob,
            )
            for i, rng in enumerate(self._rngs)
        ]
        self.modes, self._held, self._left = [-1] * n, [0] * n, [0] * n
        self._action_space(n)

    def _action_space(self, n: int) -> None:
        """What random actions are drawn from: the discrete actions' count, or each env's
        bounds of a continuous action."""
        spec = self.parent.full_action_spec[self.action_key]
        if isinstance(spec, Categorical):
            self._actions = int(spec.space.n)
        elif isinstance(spec, Bounded):
            event = spec.shape[len(self.parent.batch_size) :]

            def rows(bound: torch.Tensor) -> np.ndarray:
                return bound.expand(spec.shape).reshape(n, *event).cpu().double().numpy()

            self._low, self._high = rows(spec.space.low), rows(spec.space.high)
        else:
            raise TypeError(
                f"random exploration draws from a Categorical or Bounded action spec, got "
                f"{type(spec).__name__}"
            )

    def _random_action(self, i: int) -> int | np.ndarray:
        rng = self._rngs[i]
        if self._actions:
            return int(rng.integers(self._actions))
        return rng.uniform(self._low[i], self._high[i])

    def _switch(self, i: int) -> None:
        # the goal transform, placed before this one, computed the cell of the same state
        cell = int(self.goals.last_cells[i])
        self.modes[i] = 1 if self._rngs[i].random() < self._probs[i] else 0
        self._left[i] = 0
        if self.modes[i] == 0:
            self.explore_goals[i].start(cell, self.goals.reached(i))

    def _write(self, td: TensorDictBase) -> TensorDictBase:
        shape = td.batch_size
        policy = [i for i, mode in enumerate(self.modes) if mode == 0]
        if policy:
            goals = [self.explore_goals[i].goal for i in policy]
            n = len(self.modes)
            goal = td.get(self.goals.goal_key).clone()
            goal.view(n)[policy] = torch.tensor(goals)
            encoding = td.get(self.goals.goal_encoding_key).clone()
            encoding.view(n, -1)[policy] = self.goals.encode(goals)
            td.set(self.goals.goal_key, goal)
            td.set(self.goals.goal_encoding_key, encoding)
        td.set(self.random_key, torch.tensor([mode == 1 for mode in self.modes]).reshape(shape))
        return td

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        n = tensordict_reset.batch_size.numel()
        self._setup(n)
        exploring = tensordict_reset.get(self.goals.exploring_key).reshape(-1).tolist()
        for i in reset_rows(tensordict, n).tolist():
            self.modes[i] = -1
            if exploring[i]:
                self._switch(i)
        return self._write(tensordict_reset)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        exploring = next_tensordict.get(self.goals.exploring_key).reshape(-1).tolist()
        paid = []
        for i, mode in enumerate(self.modes):
            if not exploring[i]:
                continue
            if mode == -1:
                self._switch(i)
            elif mode == 0:
                cell = int(self.goals.last_cells[i])
                if self.explore_goals[i].step(cell, self.goals.reached(i)):
                    paid.append(i)
        if paid:
            n = len(self.modes)
            for key in (self.goals.reward_key, self.goals.goal_reward_key):
                value = next_tensordict.get(key).clone()
                value.view(n, -1)[paid] += self.goal_reward
                next_tensordict.set(key, value)
        return self._write(next_tensordict)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        rows = [i for i, mode in enumerate(self.modes) if mode == 1]
        if not rows:
            return tensordict
        action = tensordict.get(self.action_key).clone()
        flat = action.view(len(self.modes), -1)
        for i in rows:
            if self._left[i] <= 0:
                self._held[i] = self._random_action(i)
                self._left[i] = int(self._rngs[i].geometric(1.0 / self.hold_mean))
            self._left[i] -= 1
            flat[i] = torch.as_tensor(self._held[i])
        tensordict.set(self.action_key, action)  # on the shallow copy TorchRL's inv makes
        return tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict
