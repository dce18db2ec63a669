"""The transforms of a goal-conditioned episode beyond the trajectory rewards (Algorithm 3).

:class:`~torchrl_goexplore.goals.transforms.GoalRewardTransform` follows a stored trajectory
and pays its sub-goal rewards; these transforms give it the rest of an episode:

* :class:`GoalSelector` draws each episode's final goal from the archive at its reset
  (SELECTCELL) and hands the goal transform the goal's cell trajectory (or, without
  trajectories, the final goal alone: the ablation of SI 3.9);
* :class:`ExplorationMode` is RANDSELECT at the final goal: for the rest of the episode
  random actions (uniform, held ``Geom(1 / hold_mean)`` steps) with probability
  ``random_prob``, else policy exploration toward exploration goals
  (:class:`~torchrl_goexplore.goals.exploration.ExplorationGoal`), each reached one paying
  ``r^G``;
* :class:`ExecutedAction` records the action the emulator executed (after sticky actions
  and random exploration), which is what a stored trajectory replays.

Each works on one env (batch size ``[]``); a batch of them is a ``SerialEnv`` of
transformed envs (:func:`~torchrl_goexplore.policy_explore.envs.make_goal_env`). The archive
they read is the trainer's own object, so the envs must live in its process.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import Transform

from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.goals.archive import PolicyArchive
from torchrl_goexplore.goals.exploration import ExplorationGoal, Neighbours
from torchrl_goexplore.goals.trajectory import CellTrajectory
from torchrl_goexplore.goals.transforms import GoalRewardTransform

__all__ = ["ExecutedAction", "ExplorationMode", "GoalSelector", "best_cell", "goal_trajectory"]


def best_cell(archive: PolicyArchive) -> int:
    """The archive's highest-scoring cell that can be returned to (not the end-of-episode
    cell); among equal scores the one with the longest stored trajectory (the furthest
    from the start at that score: with every score 0, the start cell would make a trivial
    test), then the first found.

    Raises:
        ValueError: the archive holds no such cell.

    Examples:
        >>> from tensordict import TensorDict
        >>> archive = PolicyArchive()
        >>> flag = lambda x: torch.tensor([x]).unsqueeze(-1)
        >>> archive.update_from_batch(TensorDict({"cell": torch.tensor([[0, 1, 2]]),
        ...     "next": {"cell": torch.tensor([[1, 2, 3]]), "reward": flag([5.0, 0.0, 0.0]),
        ...              "done": flag([False] * 3), "terminated": flag([False] * 3)}},
        ...     [1, 3]))
        >>> best_cell(archive)  # 1, 2 and 3 all scored 5: 3 is the furthest
        3
    """
    cells = archive.cells
    rows = np.flatnonzero(cells != DONE_CELL)
    if len(rows) == 0:
        raise ValueError("the archive holds no cell to return to")
    # lexsort: the last key is the primary one; stable, so the first found wins what is left
    order = np.lexsort((-archive.length[rows], -archive.score[rows]))
    return int(cells[rows[order[0]]])


def goal_trajectory(archive: PolicyArchive, goal: int, follow: bool = True) -> CellTrajectory:
    """The trajectory an episode with final goal ``goal`` returns along: the archive's cell
    trajectory of ``goal`` or, with ``follow=False``, the final goal alone (no sub-goals).

    Raises:
        KeyError: ``goal`` is not in the archive.
    """
    trajectory = archive.trajectory(goal)
    if follow:
        return trajectory
    return CellTrajectory(np.array([goal]), np.array([0]))


class GoalSelector(Transform):
    """SELECTCELL at every reset: the final goal of the episode and its trajectory.

    Placed before ``goals`` in a ``Compose``, whose reset then reads the trajectory set
    here. The goal is drawn from ``archive`` by selection weight; an archive with nothing
    to select (empty, at the very start) gives the start cell itself, so the episode
    explores from the start. ``fixed_goal`` (an archive cell) replaces the draw: the test
    of a trained policy. Writes, beside each state, the final goal (``final_goal_key``) and
    whether the episode is a return (``attempt_key``: its final goal is not its start cell).

    Args:
        goals: the episode's goal transform.
        archive: the archive goals are drawn from.
        follow_trajectory: return along the goal's cell trajectory (``False``: the final
            goal only).
        fixed_goal: draw nothing, always return to this cell.
        draw: replaces the draw by selection weight: ``draw(archive, start, rng)`` gives
            the goal (or ``None``: explore from the start); the SIL actors' draw is
            :func:`~torchrl_goexplore.policy_explore.sil.draw_sil_goal`.
        seed: seed of the draws.

    Attributes:
        goal: the final goal of the current episode.

    Examples:
        >>> from torchrl.envs import Compose, GymWrapper, TransformedEnv
        >>> from torchrl_goexplore.envs.toy import CodeCorridorEnv, CorridorCells
        >>> from torchrl_goexplore.goals import FieldOneHot
        >>> cells, archive = CorridorCells(), PolicyArchive()
        >>> goals = GoalRewardTransform(cells, FieldOneHot(cells, {"position": 5}))
        >>> env = TransformedEnv(
        ...     GymWrapper(CodeCorridorEnv(length=4), categorical_action_encoding=True),
        ...     Compose(GoalSelector(goals, archive), goals))
        >>> td = env.reset()  # nothing in the archive: explore from the start
        >>> int(td["final_goal"]), bool(td["return_attempt"]), bool(td["exploring"])
        (0, False, True)
    """

    def __init__(
        self,
        goals: GoalRewardTransform,
        archive: PolicyArchive,
        *,
        follow_trajectory: bool = True,
        fixed_goal: int | None = None,
        draw: Callable[[PolicyArchive, int, np.random.Generator], int | None] | None = None,
        seed: int = 0,
        final_goal_key: str = "final_goal",
        attempt_key: str = "return_attempt",
    ) -> None:
        super().__init__(in_keys=[], out_keys=[final_goal_key, attempt_key])
        if not isinstance(goals, GoalRewardTransform):
            raise TypeError(f"goals must be a GoalRewardTransform, got {type(goals).__name__}")
        self.goals, self.archive = goals, archive
        self.follow_trajectory = bool(follow_trajectory)
        self.fixed_goal = None if fixed_goal is None else int(fixed_goal)
        self.draw = draw
        self.rng = np.random.default_rng(seed)
        self.final_goal_key, self.attempt_key = final_goal_key, attempt_key
        self.goal = 0
        self._attempt = False

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        observation_spec[self.final_goal_key] = Unbounded(shape=shape, dtype=torch.int64)
        observation_spec[self.attempt_key] = Categorical(2, shape=shape, dtype=torch.bool)
        return observation_spec

    def _draw(self, start: int) -> int:
        if self.fixed_goal is not None:
            return self.fixed_goal
        if self.draw is not None:
            goal = self.draw(self.archive, start, self.rng)
            return start if goal is None else int(goal)
        if len(self.archive) == 0 or not self.archive.selection_weights().sum() > 0:
            return start
        return int(self.archive.sample(1, self.rng)[0])

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        if tensordict_reset.batch_dims:
            raise ValueError(f"GoalSelector works on one env, got {tensordict_reset.batch_size}")
        start = int(self.goals.cells(tensordict_reset).reshape(-1)[0])
        goal = self._draw(start)
        if goal == start and goal not in self.archive:
            trajectory = CellTrajectory(np.array([start]), np.array([0]))
        else:
            trajectory = goal_trajectory(self.archive, goal, self.follow_trajectory)
        self.goals.set_goal_trajectory(0, trajectory)
        self.goal, self._attempt = goal, goal != start
        return self._write(tensordict_reset)

    def _write(self, td: TensorDictBase) -> TensorDictBase:
        td.set(self.final_goal_key, torch.tensor(self.goal, dtype=torch.int64))
        td.set(self.attempt_key, torch.tensor(self._attempt))
        return td

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self._write(next_tensordict)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict


class _ArchiveOrEpisode:
    """The archive exploration goals are drawn from, or, while it has no selectable cell
    (the first episodes of a run), the cells the episode reached, uniformly."""

    def __init__(self, archive: PolicyArchive, goals: GoalRewardTransform) -> None:
        self.archive, self.goals = archive, goals

    def _selectable(self) -> bool:
        return len(self.archive) > 0 and self.archive.selection_weights().sum() > 0

    @property
    def cells(self) -> np.ndarray:
        if self._selectable():
            return self.archive.cells
        return np.array(sorted(self.goals.reached(0)), dtype=np.int64)

    def selection_weights(self) -> np.ndarray:
        if self._selectable():
            return self.archive.selection_weights()
        return np.ones(len(self.goals.reached(0)))

    def __contains__(self, cell: int) -> bool:
        return cell in self.archive


class ExplorationMode(Transform):
    """RANDSELECT at the final goal, random actions, and the goals of policy exploration.

    When ``goals`` marks the episode exploring (its final goal reached, or the start is the
    final goal), the mode of the rest of the episode is drawn: random with probability
    ``random_prob``, else the policy. Random mode replaces every action, before sticky
    actions (place this transform after them in a ``Compose``: inverse transforms run
    last-to-first), with a uniform action held ``Geom(1 / hold_mean)`` steps. Policy mode
    draws exploration goals (GETEXPLORATIONGOAL) from the last cell reached, writes the
    current one as the goal (``goal_cell`` and its encoding, in place of the final goal)
    and pays ``goal_reward`` (``r^G``) into the reward and ``goal_reward`` entries when one
    is reached. Writes, beside each state, whether the action taken from it is random
    (``random_key``).

    Args:
        goals: the episode's goal transform (placed before this one).
        neighbours: the grid neighbours of cells (the domain cells' ``neighbours``).
        archive: the archive exploration goals are drawn from.
        random_prob: probability of random exploration.
        hold_mean: mean number of steps a random action is held.
        goal_reward: reward of a reached exploration goal (default: ``goals.final_reward``).
        horizon: steps without reaching an exploration goal before a new one is drawn.
        unknown_prob, neighbour_prob: see
            :func:`~torchrl_goexplore.goals.exploration.choose_exploration_goal`.
        seed: seed of the draws.
        random_key: the flag written.

    Examples:
        >>> from torchrl.envs import Compose, GymWrapper, TransformedEnv
        >>> from torchrl_goexplore.envs.toy import CodeCorridorEnv, CorridorCells
        >>> from torchrl_goexplore.goals import FieldOneHot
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
        random_prob: float = 0.5,
        hold_mean: float = 20.0,
        goal_reward: float | None = None,
        horizon: int = 100,
        unknown_prob: float = 0.1,
        neighbour_prob: float = 0.25,
        seed: int = 0,
        random_key: str = "random_explore",
        action_key: str = "action",
    ) -> None:
        super().__init__(in_keys=[], out_keys=[random_key])
        if not isinstance(goals, GoalRewardTransform):
            raise TypeError(f"goals must be a GoalRewardTransform, got {type(goals).__name__}")
        if not 0.0 <= random_prob <= 1.0:
            raise ValueError(f"random_prob must be in [0, 1], got {random_prob}")
        if not hold_mean >= 1.0:
            raise ValueError(f"hold_mean must be >= 1 step, got {hold_mean}")
        self.goals = goals
        self.random_prob, self.hold_mean = float(random_prob), float(hold_mean)
        self.goal_reward = goals.final_reward if goal_reward is None else float(goal_reward)
        self.rng = np.random.default_rng(seed)
        self.explore_goal = ExplorationGoal(
            neighbours,
            _ArchiveOrEpisode(archive, goals),
            self.rng,
            horizon=horizon,
            unknown_prob=unknown_prob,
            neighbour_prob=neighbour_prob,
        )
        self.random_key, self.action_key = random_key, action_key
        self.mode = -1  # -1 returning, 0 policy exploration, 1 random exploration
        self._held = 0
        self._left = 0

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
    def _cell(self) -> int:
        # the goal transform, placed before this one, computed the cell of the same state
        return int(self.goals.last_cells[0])

    def _switch(self, cell: int) -> None:
        self.mode = 1 if self.rng.random() < self.random_prob else 0
        self._left = 0
        if self.mode == 0:
            self.explore_goal.start(cell, self.goals.reached(0))

    def _write(self, td: TensorDictBase) -> TensorDictBase:
        if self.mode == 0:
            goal = self.explore_goal.goal
            td.set(self.goals.goal_key, torch.tensor(goal, dtype=torch.int64))
            td.set(self.goals.goal_encoding_key, self.goals.encode([goal])[0])
        td.set(self.random_key, torch.tensor(self.mode == 1))
        return td

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        if tensordict_reset.batch_dims:
            raise ValueError(f"ExplorationMode works on one env, got {tensordict_reset.batch_size}")
        self.mode = -1
        if bool(tensordict_reset.get(self.goals.exploring_key)):
            self._switch(self._cell())
        return self._write(tensordict_reset)

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        exploring = bool(next_tensordict.get(self.goals.exploring_key))
        if exploring:
            cell = self._cell()
            if self.mode == -1:
                self._switch(cell)
            elif self.mode == 0 and self.explore_goal.step(cell, self.goals.reached(0)):
                for key in (self.goals.reward_key, self.goals.goal_reward_key):
                    next_tensordict.set(key, next_tensordict.get(key) + self.goal_reward)
        return self._write(next_tensordict)

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        if self.mode != 1:
            return tensordict
        if self._left <= 0:
            n = int(self.parent.full_action_spec[self.action_key].space.n)
            self._held = int(self.rng.integers(n))
            self._left = int(self.rng.geometric(1.0 / self.hold_mean))
        self._left -= 1
        action = tensordict.get(self.action_key)
        tensordict = tensordict.clone(False)
        tensordict.set(self.action_key, torch.full_like(action, self._held))
        return tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict


class ExecutedAction(Transform):
    """Writes the action the env executed on the step that led to each state.

    Put it first in a ``Compose`` (its inverse then runs last, on the action the base env
    receives, after sticky actions and random exploration replaced the policy's). The entry
    of a reset state is 0 (no action led there); ``("next", out_key)`` of a collected step
    is the action executed from its root state, what a replay of the step repeats.

    Examples:
        >>> from torchrl.envs import GymWrapper, TransformedEnv
        >>> from torchrl_goexplore.envs.toy import CodeCorridorEnv
        >>> env = TransformedEnv(
        ...     GymWrapper(CodeCorridorEnv(length=3), categorical_action_encoding=True),
        ...     ExecutedAction())
        >>> td = env.reset()
        >>> td["action"] = torch.tensor(2)
        >>> int(env.step(td)["next", "executed_action"])
        2
    """

    def __init__(self, action_key: str = "action", out_key: str = "executed_action") -> None:
        super().__init__(in_keys=[], out_keys=[out_key])
        self.action_key, self.out_key = action_key, out_key
        self._executed: torch.Tensor | None = None

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        spec = self.parent.full_action_spec[self.action_key].clone()
        observation_spec[self.out_key] = spec
        return observation_spec

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        spec = self.parent.full_action_spec[self.action_key]
        tensordict_reset.set(self.out_key, spec.zero())
        return tensordict_reset

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        self._executed = tensordict.get(self.action_key).clone()
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        next_tensordict.set(self.out_key, self._executed)
        return next_tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict
