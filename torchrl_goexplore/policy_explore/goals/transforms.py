"""GoalRewardTransform: the returning episodes of policy-based Go-Explore (Algorithm 3).

Each env of the batch follows the stored trajectory of a final goal cell
(:class:`~torchrl_goexplore.policy_explore.goals.trajectory.CellTrajectory`), given with
:meth:`GoalRewardTransform.set_goal_trajectory`. From the cell of every state the transform
tracks the soft trajectory (GETNEXTGOAL) and writes, beside each state, what a
goal-conditioned policy reads there:

* the current sub-goal's cell key (``goal_cell``) and its one-hot encoding (``goal``);
* the entropy temperature (``entropy_temperature``, UPDATEENTROPY), which the policy divides
  its logits by;
* the mode (``exploring``): ``False`` while returning, ``True`` once the final goal is
  reached (for the rest of the episode).

It rewrites the reward as the game reward clipped to ``[-2, 2]`` plus the trajectory reward
``r^tau`` (also written alone, as ``goal_reward``): ``r^g = 1`` for a sub-goal, ``r^G = 3``
for the final goal. It ends the episode (``truncated``) when no progress is made (``T^``):
while returning, when the actions since the last sub-goal exceed the stored segment's length
plus ``return_patience`` (1,000); while exploring, after ``explore_patience`` (1,000) steps
without a new cell (one not in ``known_cells`` and not reached in this episode). Once an
episode has ended, the transform leaves it as it is until its reset (a step of an episode it
truncated stays truncated, and pays no trajectory reward).

What explores after the final goal (random actions or the policy with exploration goals,
:mod:`~torchrl_goexplore.policy_explore.goals.exploration`) is not this transform's business: while
exploring it keeps the final goal as ``goal_cell`` and pays no trajectory reward.
"""

from __future__ import annotations

from collections.abc import Container, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import Transform

from torchrl_goexplore.cells.base import CellRepresentation
from torchrl_goexplore.policy_explore.goals.encoding import GoalEncoder
from torchrl_goexplore.policy_explore.goals.entropy import EXPLORE_EXPECTED_STEPS, temperature
from torchrl_goexplore.policy_explore.goals.trajectory import (
    CellTrajectory,
    GoalEvent,
    SoftTrajectoryTracker,
)

__all__ = ["GoalRewardTransform"]


@dataclass
class _Episode:
    """The return of one env of the batch."""

    tracker: SoftTrajectoryTracker
    exploring: bool = False
    since_goal: int = 0  # actions since the last sub-goal (or the start)
    since_new: int = 0  # steps since the last new cell (exploring)
    ended: bool = False
    timed_out: bool = False  # ended by the no-progress rule: stays truncated until a reset
    reached: set[int] = field(default_factory=set)


class GoalRewardTransform(Transform):
    """Sub-goals, goal rewards, entropy temperature and the no-progress end of returns.

    The goal trajectory of env ``i`` is set with :meth:`set_goal_trajectory` and applies
    from the next reset of that env on, to every later episode until it is replaced; a
    reset of an env without one is an error. A trajectory is typically
    :meth:`CellTrajectory.from_step_cells
    <torchrl_goexplore.policy_explore.goals.trajectory.CellTrajectory.from_step_cells>`
    of the cells of the states met replaying the archive's actions to the goal cell. Works
    on envs of batch size ``[]`` or ``[B]``; the entries are per env, the state is held in
    the transform (one process: use a batched env such as
    :class:`~torchrl_goexplore.envs.batched.BatchedGymEnv` rather than a ``ParallelEnv`` of
    transformed envs, whose copies would not see :meth:`set_goal_trajectory`).

    Args:
        cells: the cell representation of the states.
        encoder: encodes goal cells for the policy (``one_hot`` and ``one_hot_size``);
            default ``cells`` itself (domain cells encode their own keys), else a
            :class:`~torchrl_goexplore.policy_explore.goals.encoding.FieldOneHot`.
        window: the soft trajectory's window (entries).
        sub_goal_reward: ``r^g``.
        final_reward: ``r^G``, paid instead of ``r^g`` at the final goal.
        reward_clip: bounds of the game reward.
        return_patience: returning: actions beyond the stored segment's length without a
            sub-goal before the episode ends.
        explore_patience: exploring: steps without a new cell before the episode ends.
        explore_expected: ``D`` of the exploring temperature.
        known_cells: the cells already known (an archive: anything with ``in``); ``None``:
            only the cells reached in the episode are known.
        reward_key, done_key, truncated_key: the env's keys.
        goal_key, goal_encoding_key, entropy_key, exploring_key, goal_reward_key: the keys
            written (observations: beside the state they qualify).

    Attributes:
        last_cells: the cell keys ``int64 [B]`` of the states of the last reset or step,
            for the transforms after this one (they need not compute them again).

    Examples:
        >>> from torchrl.envs import GymWrapper, TransformedEnv
        >>> from torchrl_goexplore.envs.toy import CodeCorridorEnv, CorridorCells
        >>> from torchrl_goexplore.policy_explore.goals import CellTrajectory, FieldOneHot
        >>> base = CodeCorridorEnv(length=4, num_actions=2, code_seed=0)
        >>> cells = CorridorCells()
        >>> t = GoalRewardTransform(cells, FieldOneHot(cells, {"position": 5}), window=2)
        >>> env = TransformedEnv(GymWrapper(base, categorical_action_encoding=True), t)
        >>> t.set_goal_trajectory(0, CellTrajectory.from_step_cells([0, 1, 2, 3]))
        >>> td = env.reset()
        >>> int(td["goal_cell"]), td["goal"].tolist()
        (1, [0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0])
        >>> rewards = []
        >>> for a in base.code[:3]:
        ...     td["action"] = torch.tensor(int(a))
        ...     td = env.step(td)["next"]
        ...     rewards.append(float(td["reward"]))
        >>> rewards, bool(td["exploring"]), int(td["goal_cell"])
        ([1.0, 1.0, 3.0], True, 3)
    """

    def __init__(
        self,
        cells: CellRepresentation,
        encoder: GoalEncoder | None = None,
        *,
        window: int = 10,
        sub_goal_reward: float = 1.0,
        final_reward: float = 3.0,
        reward_clip: tuple[float, float] = (-2.0, 2.0),
        return_patience: int = 1000,
        explore_patience: int = 1000,
        explore_expected: int = EXPLORE_EXPECTED_STEPS,
        known_cells: Container[int] | None = None,
        reward_key: str = "reward",
        done_key: str = "done",
        truncated_key: str = "truncated",
        goal_key: str = "goal_cell",
        goal_encoding_key: str = "goal",
        entropy_key: str = "entropy_temperature",
        exploring_key: str = "exploring",
        goal_reward_key: str = "goal_reward",
    ) -> None:
        out_keys = [goal_key, goal_encoding_key, entropy_key, exploring_key, goal_reward_key]
        super().__init__(in_keys=[], out_keys=out_keys)
        if not isinstance(cells, CellRepresentation):
            raise TypeError(f"cells must be a CellRepresentation, got {type(cells).__name__}")
        encoder = cells if encoder is None else encoder
        if not isinstance(encoder, GoalEncoder):
            raise TypeError(
                f"{type(encoder).__name__} does not encode goals (no one_hot / one_hot_size): "
                "pass encoder=FieldOneHot(cells, sizes)"
            )
        if window < 1:
            raise ValueError(f"window must be >= 1 entry, got {window}")
        low, high = reward_clip
        if not low <= high:
            raise ValueError(f"reward_clip must be (low, high) with low <= high, got {reward_clip}")
        for name, value in (
            ("return_patience", return_patience),
            ("explore_patience", explore_patience),
            ("explore_expected", explore_expected),
        ):
            if value < 0:
                raise ValueError(f"{name} must be >= 0 steps, got {value}")
        if len(set(out_keys)) != len(out_keys):
            raise ValueError(f"the written keys must be distinct, got {out_keys}")
        self.cells, self.encoder = cells, encoder
        self.window = int(window)
        self.sub_goal_reward, self.final_reward = float(sub_goal_reward), float(final_reward)
        self.reward_clip = (float(low), float(high))
        self.return_patience, self.explore_patience = int(return_patience), int(explore_patience)
        self.explore_expected = int(explore_expected)
        self.known_cells = known_cells
        self.reward_key, self.done_key, self.truncated_key = reward_key, done_key, truncated_key
        self.goal_key, self.goal_encoding_key = goal_key, goal_encoding_key
        self.entropy_key, self.exploring_key = entropy_key, exploring_key
        self.goal_reward_key = goal_reward_key
        self._trajectories: dict[int, CellTrajectory] = {}
        self._episodes: dict[int, _Episode] = {}
        self._encodings: dict[int, np.ndarray] = {}
        self._batch_envs: int | None = None  # the batch's env count, read at each reset
        self.last_cells = np.zeros(0, dtype=np.int64)

    # -- goal trajectories ---------------------------------------------------------
    def _num_envs(self) -> int:
        if self.parent is None:
            raise RuntimeError("GoalRewardTransform is not attached to an env")
        batch = self.parent.batch_size
        if len(batch) > 1:
            raise ValueError(f"envs of batch size [] or [B] only, got {list(batch)}")
        return int(batch.numel())

    def set_goal_trajectory(self, env_index: int, trajectory: CellTrajectory) -> None:
        """Sets the stored trajectory env ``env_index`` returns along from its next reset.

        Raises:
            TypeError: ``trajectory`` is not a :class:`CellTrajectory`.
            IndexError: ``env_index`` outside the batch (when attached to an env).
        """
        if not isinstance(trajectory, CellTrajectory):
            raise TypeError(f"trajectory must be a CellTrajectory, got {type(trajectory).__name__}")
        if self.parent is not None and not 0 <= env_index < self._num_envs():
            raise IndexError(f"env_index must be in 0..{self._num_envs() - 1}, got {env_index}")
        self._trajectories[int(env_index)] = trajectory

    def reached(self, env_index: int) -> set[int]:
        """The cells env ``env_index`` has reached in its current episode (read only).

        Raises:
            KeyError: the env has not been reset yet.
        """
        try:
            return self._episodes[int(env_index)].reached
        except KeyError:
            raise KeyError(f"env {env_index} has no episode: reset it first") from None

    # -- specs ---------------------------------------------------------------------
    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        size = int(self.encoder.one_hot_size)
        observation_spec[self.goal_key] = Unbounded(shape=shape, dtype=torch.int64)
        observation_spec[self.goal_encoding_key] = Bounded(
            low=0.0, high=1.0, shape=(*shape, size), dtype=torch.float32
        )
        observation_spec[self.entropy_key] = Unbounded(shape=(*shape, 1), dtype=torch.float32)
        observation_spec[self.exploring_key] = Categorical(2, shape=shape, dtype=torch.bool)
        observation_spec[self.goal_reward_key] = Unbounded(shape=(*shape, 1), dtype=torch.float32)
        return observation_spec

    def transform_reward_spec(self, reward_spec: Composite) -> Composite:
        old = reward_spec[self.reward_key]
        low, high = self.reward_clip
        bonus = max(0.0, self.sub_goal_reward, self.final_reward)
        malus = min(0.0, self.sub_goal_reward, self.final_reward)
        reward_spec[self.reward_key] = Bounded(
            low=low + malus, high=high + bonus, shape=old.shape, dtype=old.dtype
        )
        return reward_spec

    # -- episodes ------------------------------------------------------------------
    def _cell_keys(self, tensordict: TensorDictBase, n: int) -> np.ndarray:
        keys = self.cells(tensordict).reshape(-1).cpu().numpy()
        if len(keys) != n:
            raise ValueError(f"the cell representation gave {len(keys)} cells for {n} envs")
        self.last_cells = keys
        return keys

    def encode(self, goals: Sequence[int]) -> torch.Tensor:
        """The encodings ``float32 [len(goals), one_hot_size]`` of goal cell keys, each
        computed once by the encoder and then read from a cache (the goal of an episode
        changes a few times; it is written on every step)."""
        rows = []
        for goal in goals:
            row = self._encodings.get(goal)
            if row is None:
                row = self.encoder.one_hot(torch.tensor([goal])).to(torch.float32)[0].numpy()
                row.flags.writeable = False
                self._encodings[goal] = row
            rows.append(row)
        return torch.from_numpy(np.stack(rows))

    def _start(self, index: int, cell: int) -> _Episode:
        trajectory = self._trajectories.get(index)
        if trajectory is None:
            raise RuntimeError(
                f"env {index} has no goal trajectory: call set_goal_trajectory({index}, "
                "trajectory) before resetting it"
            )
        episode = _Episode(SoftTrajectoryTracker(trajectory, self.window), reached={cell})
        episode.exploring = episode.tracker.reset(cell) == GoalEvent.FINAL
        return episode

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        n = self._batch_envs = self._num_envs()
        mask = tensordict.get("_reset", None) if tensordict is not None else None
        if mask is None:
            mask = np.ones(n, dtype=bool)
        else:
            mask = mask.reshape(-1).cpu().numpy()
        never = [i for i in range(n) if not mask[i] and i not in self._episodes]
        if never:
            raise RuntimeError(f"envs {never} were never reset: reset them with the others")
        keys = self._cell_keys(tensordict_reset, n)
        for i in np.flatnonzero(mask):
            self._episodes[int(i)] = self._start(int(i), int(keys[i]))
        episodes = [self._episodes[i] for i in range(n)]
        entropy = [1.0 if mask[i] else self._entropy(e) for i, e in enumerate(episodes)]
        self._write(tensordict_reset, [0.0] * n, entropy, episodes)
        return tensordict_reset

    def _entropy(self, episode: _Episode) -> float:
        if episode.exploring:
            return temperature(episode.since_new, self.explore_expected)
        return temperature(episode.since_goal, episode.tracker.previous_segment_actions)

    def _advance(self, episode: _Episode, cell: int) -> tuple[float, bool]:
        """One step of one env: the trajectory reward and whether to end the episode."""
        new = cell not in episode.reached and (
            self.known_cells is None or cell not in self.known_cells
        )
        episode.reached.add(cell)
        if episode.exploring:
            episode.since_new = 0 if new else episode.since_new + 1
            return 0.0, episode.since_new >= self.explore_patience
        episode.since_goal += 1
        event = episode.tracker.step(cell)
        if event == GoalEvent.FINAL:
            episode.exploring, episode.since_goal, episode.since_new = True, 0, 0
            return self.final_reward, False
        if event == GoalEvent.SUB_GOAL:
            episode.since_goal = 0
            return self.sub_goal_reward, False
        limit = episode.tracker.segment_actions + self.return_patience
        return 0.0, episode.since_goal > limit

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        # the parent's batch size walks the transform chain: read it once per reset
        n = self._num_envs() if self._batch_envs is None else self._batch_envs
        keys = self._cell_keys(next_tensordict, n).tolist()
        # per env on Python lists: numpy's per-element access costs more than the work
        goal_reward, entropy, stop = [0.0] * n, [1.0] * n, [False] * n
        episodes = []
        for i in range(n):
            episode = self._episodes.get(i)
            if episode is None:
                raise RuntimeError(f"env {i} is stepped before its first reset")
            if not episode.ended:
                goal_reward[i], episode.timed_out = self._advance(episode, keys[i])
            stop[i] = episode.timed_out
            entropy[i] = self._entropy(episode)
            episodes.append(episode)
        done = next_tensordict.get(self.done_key)
        ended = done.reshape(n, -1).any(-1).tolist()
        for episode, end, timed_out in zip(episodes, ended, stop):
            if end or timed_out:
                episode.ended = True
        if any(stop):
            stop_t = torch.tensor(stop, device=done.device).reshape(done.shape)
            truncated = next_tensordict.get(self.truncated_key)
            next_tensordict.set(self.truncated_key, truncated | stop_t)
            next_tensordict.set(self.done_key, done | stop_t)
        reward = next_tensordict.get(self.reward_key)
        low, high = self.reward_clip
        bonus = torch.tensor(goal_reward, dtype=reward.dtype, device=reward.device)
        next_tensordict.set(self.reward_key, reward.clamp(low, high) + bonus.reshape(reward.shape))
        self._write(next_tensordict, goal_reward, entropy, episodes)
        return next_tensordict

    def _write(
        self,
        td: TensorDictBase,
        goal_reward: Sequence[float],
        entropy: Sequence[float],
        episodes: Sequence[_Episode],
    ) -> None:
        shape = td.batch_size
        goal_list = [e.tracker.goal for e in episodes]
        device = td.device
        entries = {
            self.goal_key: torch.tensor(goal_list, dtype=torch.int64).reshape(shape),
            self.goal_encoding_key: self.encode(goal_list).reshape(*shape, -1),
            self.entropy_key: torch.tensor(entropy, dtype=torch.float32).reshape(*shape, 1),
            self.exploring_key: torch.tensor([e.exploring for e in episodes]).reshape(shape),
            self.goal_reward_key: torch.tensor(goal_reward, dtype=torch.float32).reshape(*shape, 1),
        }
        for key, value in entries.items():
            td.set(key, value if device is None else value.to(device))

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict
