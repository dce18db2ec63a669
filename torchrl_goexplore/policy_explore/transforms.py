"""The transforms of a goal-conditioned episode beyond the trajectory rewards (Algorithm 3).

:class:`~torchrl_goexplore.policy_explore.goals.transforms.GoalRewardTransform` follows a stored
trajectory and pays its sub-goal rewards; these transforms give it the rest of an episode:

* :class:`GoalSelector` draws each episode's final goal from the archive at its reset
  (SELECTCELL) and hands the goal transform the goal's cell trajectory (or, without
  trajectories, the final goal alone: the ablation of SI 3.9);
* :class:`~torchrl_goexplore.policy_explore.exploring.ExplorationMode` is RANDSELECT at
  the final goal (random actions, or the policy toward exploration goals);
* :class:`ExecutedAction` records the action the emulator executed (after sticky actions
  and random exploration), which is what a stored trajectory replays;
* :class:`~torchrl_goexplore.policy_explore.plain.FixedGoal` stands in for the three goal
  transforms in plain PPO, the control run.

Each works on an env of batch size ``[]`` or ``[B]``, with a state, settings and random
generators per env (:mod:`~torchrl_goexplore.envs.per_env`): env ``i`` of a batch draws
what a lone env with its seeds draws, so one batched env
(:func:`~torchrl_goexplore.policy_explore.envs.make_goal_env`) gives the outputs of a
``SerialEnv`` of lone ones at a fraction of the TorchRL work per step. The archive they
read is the trainer's own object, so the envs must live in its process.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import Transform

from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.envs.per_env import per_env, per_env_seeds, reset_rows
from torchrl_goexplore.policy_explore.goals.archive import PolicyArchive
from torchrl_goexplore.policy_explore.goals.trajectory import CellTrajectory
from torchrl_goexplore.policy_explore.goals.transforms import GoalRewardTransform

#: ``draw(archive, start, rng)``: an episode's final goal, or ``None`` (explore from the start).
GoalDraw = Callable[[PolicyArchive, int, np.random.Generator], int | None]

__all__ = ["GoalSelector", "goal_trajectory"]


def goal_trajectory(
    archive: PolicyArchive, goal: int, follow: bool = True, terminal_goal: int | None = None
) -> CellTrajectory:
    """The trajectory an episode with final goal ``goal`` returns along: the archive's cell
    trajectory of ``goal`` or, with ``follow=False``, the final goal alone (no sub-goals).

    The end-of-episode cell :data:`~torchrl_goexplore.cells.DONE_CELL` stands for the
    terminal states: no state has it as its cell, so as a goal it needs ``terminal_goal``, the
    cell of the terminal state to reach (a task whose episodes end in their success, like
    the code corridor's far end or a maze's goal cell), which ends its trajectory instead
    (the entry before, when the success came from within that cell already).

    Raises:
        KeyError: ``goal`` is not in the archive.
        ValueError: ``goal`` is the end-of-episode cell and ``terminal_goal`` is ``None``.
    """
    if goal == DONE_CELL and terminal_goal is None:
        raise ValueError("the end-of-episode cell is a goal only with a terminal_goal cell")
    trajectory = archive.trajectory(goal)
    if goal == DONE_CELL:
        cells, actions = trajectory.cells.copy(), trajectory.actions
        if len(cells) > 1 and cells[-2] == terminal_goal:
            cells, actions = cells[:-1], actions[:-1]
        else:
            cells[-1] = terminal_goal
        trajectory = CellTrajectory(cells, actions)
        goal = int(terminal_goal)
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
    On an env of batch size ``[B]`` each env draws its own goals, from its own generator.

    Args:
        goals: the episode's goal transform.
        archive: the archive goals are drawn from.
        follow_trajectory: return along the goal's cell trajectory (``False``: the final
            goal only).
        fixed_goal: draw nothing, always return to this cell.
        draw: replaces the draw by selection weight: ``draw(archive, start, rng)`` gives
            the goal (or ``None``: explore from the start); the SIL actors' draw is
            :func:`~torchrl_goexplore.policy_explore.sil.draw_sil_goal`. One for every env
            or one per env (``None`` where an env draws by selection weight).
        seed: seed of the draws (one, ``seed + i`` for env ``i``, or one per env).
        terminal_goal: the cell of the terminal state that the end-of-episode cell stands
            for as a goal (see :func:`goal_trajectory`); ``None``: that cell is no goal.

    Attributes:
        final_goals: the final goal of each env's current episode.

    Examples:
        >>> from torchrl.envs import Compose, GymWrapper, TransformedEnv
        >>> from torchrl_goexplore.envs.toy import CodeCorridorEnv, CorridorCells
        >>> from torchrl_goexplore.policy_explore.goals import FieldOneHot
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
        draw: GoalDraw | None | Sequence[GoalDraw | None] = None,
        seed: int | Sequence[int] = 0,
        terminal_goal: int | None = None,
        final_goal_key: str = "final_goal",
        attempt_key: str = "return_attempt",
    ) -> None:
        super().__init__(in_keys=[], out_keys=[final_goal_key, attempt_key])
        if not isinstance(goals, GoalRewardTransform):
            raise TypeError(f"goals must be a GoalRewardTransform, got {type(goals).__name__}")
        # plain references, not submodules: the transforms of one env chain share them
        vars(self).update(_goals=goals, archive=archive)
        self.follow_trajectory = bool(follow_trajectory)
        self.fixed_goal = None if fixed_goal is None else int(fixed_goal)
        self.draw, self.seed = draw, seed
        self.terminal_goal = None if terminal_goal is None else int(terminal_goal)
        self.final_goal_key, self.attempt_key = final_goal_key, attempt_key
        self.final_goals: list[int] = []
        self._attempts: list[bool] = []
        self._draws: list[GoalDraw | None] = []
        self._rngs: list[np.random.Generator] = []

    @property
    def goals(self) -> GoalRewardTransform:
        """The episode's goal transform."""
        return self._goals

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        observation_spec[self.final_goal_key] = Unbounded(shape=shape, dtype=torch.int64)
        observation_spec[self.attempt_key] = Categorical(2, shape=shape, dtype=torch.bool)
        return observation_spec

    def _setup(self, n: int) -> None:
        if len(self._rngs) == n:
            return
        self._draws = per_env(self.draw, n, "draw")
        self._rngs = [np.random.default_rng(s) for s in per_env_seeds(self.seed, n)]
        self.final_goals, self._attempts = [0] * n, [False] * n

    def _draw(self, i: int, start: int) -> int:
        if self.fixed_goal is not None:
            return self.fixed_goal
        draw, rng = self._draws[i], self._rngs[i]
        if draw is not None:
            goal = draw(self.archive, start, rng)
            return start if goal is None else int(goal)
        if len(self.archive) == 0 or not self.archive.selection_weights().sum() > 0:
            return start
        return int(self.archive.sample(1, rng)[0])

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        n = tensordict_reset.batch_size.numel()
        self._setup(n)
        starts = self.goals.cells(tensordict_reset).reshape(-1).cpu().numpy()
        for i in reset_rows(tensordict, n).tolist():
            start = int(starts[i])
            goal = self._draw(i, start)
            if goal == start and goal not in self.archive:
                trajectory = CellTrajectory(np.array([start]), np.array([0]))
            else:
                trajectory = goal_trajectory(
                    self.archive, goal, self.follow_trajectory, self.terminal_goal
                )
            self.goals.set_goal_trajectory(i, trajectory)
            self.final_goals[i], self._attempts[i] = goal, goal != start
        return self._write(tensordict_reset)

    def _write(self, td: TensorDictBase) -> TensorDictBase:
        shape = td.batch_size
        td.set(self.final_goal_key, torch.tensor(self.final_goals).reshape(shape))
        td.set(self.attempt_key, torch.tensor(self._attempts).reshape(shape))
        return td

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        return self._write(next_tensordict)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict
