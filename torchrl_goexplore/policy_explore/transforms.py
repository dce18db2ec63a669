"""The transforms of a goal-conditioned episode beyond the trajectory rewards (Algorithm 3).

:class:`~torchrl_goexplore.policy_explore.goals.transforms.GoalRewardTransform` follows a stored
trajectory and pays its sub-goal rewards; these transforms give it the rest of an episode:

* :class:`GoalSelector` draws each episode's final goal from the archive at its reset
  (SELECTCELL) and hands the goal transform the goal's cell trajectory (or, without
  trajectories, the final goal alone: the ablation of SI 3.9);
* :class:`ExplorationMode` is RANDSELECT at the final goal: for the rest of the episode
  random actions (uniform: over the discrete actions, or in the bounds of a continuous
  action; held ``Geom(1 / hold_mean)`` steps) with probability ``random_prob``, else policy
  exploration toward exploration goals
  (:class:`~torchrl_goexplore.policy_explore.goals.exploration.ExplorationGoal`),
  each reached one paying ``r^G``;
* :class:`ExecutedAction` records the action the emulator executed (after sticky actions
  and random exploration), which is what a stored trajectory replays;
* :class:`FixedGoal` stands in for the three goal transforms in plain PPO, the control
  run: one goal for every episode, the game reward alone, no exploration phase.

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
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import Transform

from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.envs.per_env import per_env, per_env_seeds, reset_rows
from torchrl_goexplore.policy_explore.goals.archive import PolicyArchive
from torchrl_goexplore.policy_explore.goals.encoding import GoalEncoder
from torchrl_goexplore.policy_explore.goals.exploration import ExplorationGoal, Neighbours
from torchrl_goexplore.policy_explore.goals.trajectory import CellTrajectory
from torchrl_goexplore.policy_explore.goals.transforms import GoalRewardTransform

#: ``draw(archive, start, rng)``: an episode's final goal, or ``None`` (explore from the start).
GoalDraw = Callable[[PolicyArchive, int, np.random.Generator], int | None]

__all__ = ["ExplorationMode", "FixedGoal", "GoalSelector", "goal_trajectory"]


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
        tensordict = tensordict.clone(False)
        tensordict.set(self.action_key, action)
        return tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict


class FixedGoal(Transform):
    """The goal entries of plain PPO: one fixed goal, the game reward, never exploring.

    Replaces :class:`GoalSelector`, the goal transform and :class:`ExplorationMode` in the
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
