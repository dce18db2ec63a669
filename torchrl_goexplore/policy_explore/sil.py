"""SIL actors of policy-based Go-Explore: envs that replay archive trajectories (SI 3.8).

A SIL actor is a goal env whose episode replays, from the true start, the stored actions
of an archive cell's trajectory
(:meth:`~torchrl_goexplore.policy_explore.goals.archive.PolicyArchive.actions`; the actions
the emulator executed, so a replay in the deterministic emulator goes where the stored
episode went). Its goal transforms run as in any episode, so the
network sees the sub-goals it would see returning to that cell. :class:`TrajectoryReplay`
replaces the policy's actions with the stored ones and writes, beside each state of the
replay, what the SIL term of :class:`~torchrl_goexplore.objectives.PPOSILLoss` reads:

* ``sil_mask``: the state is one of the replay (an action of it is taken from there);
* ``demo_action``: the stored action from the state (an integer, or a vector of continuous
  action, as the action spec's);
* ``demo_return``: the discounted return of the sub-goal rewards (``r^g``, ``r^G``) from the
  state on, computed from the stored trajectory with the goal transform's own tracker
  (:func:`sil_returns`): the SIL actors learn the return, not the game.

The episode ends (``truncated``) once the stored actions are spent. The exploring envs
carry the same transform, inactive (``sil_mask`` False everywhere), so that the envs of one
batch have the same specs.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import Transform

from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.envs.per_env import per_env, reset_rows
from torchrl_goexplore.policy_explore.goals.archive import PolicyArchive
from torchrl_goexplore.policy_explore.goals.trajectory import (
    CellTrajectory,
    GoalEvent,
    SoftTrajectoryTracker,
)
from torchrl_goexplore.policy_explore.goals.transforms import GoalRewardTransform
from torchrl_goexplore.policy_explore.transforms import GoalSelector, goal_trajectory

__all__ = ["TrajectoryReplay", "draw_sil_goal", "sil_returns", "step_cells"]


def step_cells(trajectory: CellTrajectory) -> np.ndarray:
    """The cell of every state of a stored trajectory (``total_actions + 1`` states).

    Examples:
        >>> step_cells(CellTrajectory.from_step_cells([5, 5, 6, 9])).tolist()
        [5, 5, 6, 9]
    """
    runs = np.repeat(trajectory.cells, trajectory.actions)
    return np.append(runs, trajectory.final_cell).astype(np.int64)


def sil_returns(
    cells: np.ndarray,
    followed: CellTrajectory,
    *,
    window: int,
    sub_goal_reward: float,
    final_reward: float,
    gamma: float,
) -> np.ndarray:
    """The discounted goal-reward return from each state of a replay.

    Args:
        cells: the cell of each state replayed (:func:`step_cells`), ``[T + 1]``.
        followed: the trajectory the goal transform follows during the replay.
        window, sub_goal_reward, final_reward: the goal transform's settings.
        gamma: the discount.

    Returns:
        ``float32 [T]``: the return from state ``t`` (before its action) for ``t < T``.

    Examples:
        >>> traj = CellTrajectory.from_step_cells([0, 1, 1, 2])
        >>> sil_returns(step_cells(traj), traj, window=10, sub_goal_reward=1.0,
        ...             final_reward=3.0, gamma=0.5).tolist()
        [1.75, 1.5, 3.0]
    """
    tracker = SoftTrajectoryTracker(followed, window)
    tracker.reset(int(cells[0]))
    pay = {GoalEvent.SUB_GOAL: sub_goal_reward, GoalEvent.FINAL: final_reward}
    rewards = np.array([pay.get(tracker.step(int(c)), 0.0) for c in cells[1:]])
    returns = np.zeros(len(rewards), dtype=np.float64)
    running = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        running = rewards[t] + gamma * running
        returns[t] = running
    return returns.astype(np.float32)


def draw_sil_goal(archive: PolicyArchive, start: int, rng: np.random.Generator) -> int | None:
    """The goal of a SIL replay: a cell with at least one stored action, by selection
    weight (``None`` when there is none yet).

    Examples:
        >>> draw_sil_goal(PolicyArchive(action_key="a"), 0, np.random.default_rng(0)) is None
        True
    """
    cells = archive.cells
    ok = (archive.length > 0) & (cells != DONE_CELL)
    weights = archive.selection_weights() * ok
    if not weights.sum() > 0:
        return None
    return int(cells[rng.choice(len(cells), p=weights / weights.sum())])


class TrajectoryReplay(Transform):
    """Replays the stored actions of the selector's goal (a SIL actor), or, inactive,
    writes the SIL entries of an exploring env (``sil_mask`` False).

    Place it last in the env's ``Compose`` (its reset then follows the selector's, and its
    inverse replaces the action before any other inverse transform sees it). On an env of
    batch size ``[B]``, ``active`` says which envs are SIL actors.

    Args:
        selector: the env's goal selector (its :attr:`~GoalSelector.final_goals` are
            replayed).
        goals: the env's goal transform (its settings give the returns).
        archive: the archive whose stored actions are replayed (an ``action_key`` one).
        gamma: discount of ``demo_return``.
        active: replay (a SIL actor) or not (an exploring env): one for every env, or one
            per env.
        sil_key, action_key, return_key: the entries written (the loss's SIL keys).
    """

    def __init__(
        self,
        selector: GoalSelector,
        goals: GoalRewardTransform,
        archive: PolicyArchive,
        *,
        gamma: float = 0.99,
        active: bool | Sequence[bool] = True,
        sil_key: str = "sil_mask",
        action_key: str = "demo_action",
        return_key: str = "demo_return",
    ) -> None:
        super().__init__(in_keys=[], out_keys=[sil_key, action_key, return_key])
        if not 0.0 < gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {gamma}")
        flags = list(active) if isinstance(active, Sequence) else [active]
        if any(flags) and archive.action_key is None:
            raise ValueError("a SIL replay needs an archive that keeps actions (action_key=)")
        # plain references, not submodules: the transforms of one env chain share them
        vars(self).update(_selector=selector, _goals=goals, archive=archive)
        self.gamma, self.active = float(gamma), active
        self.sil_key, self.action_key, self.return_key = sil_key, action_key, return_key
        self._active: list[bool] = []
        self._actions: list[np.ndarray] = []
        self._returns: list[np.ndarray] = []
        self._empty = np.zeros(0, dtype=np.int64)  # no replay, in the action spec's layout
        self._t = np.zeros(0, dtype=np.int64)
        self._lengths = np.zeros(0, dtype=np.int64)

    @property
    def selector(self) -> GoalSelector:
        """The env's goal selector."""
        return self._selector

    @property
    def goals(self) -> GoalRewardTransform:
        """The env's goal transform."""
        return self._goals

    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        action = self.parent.full_action_spec["action"]
        observation_spec[self.sil_key] = Categorical(2, shape=shape, dtype=torch.bool)
        observation_spec[self.action_key] = action.clone()
        observation_spec[self.return_key] = Unbounded(shape=(*shape, 1), dtype=torch.float32)
        return observation_spec

    def _setup(self, n: int) -> None:
        if len(self._active) == n:
            return
        self._active = [bool(a) for a in per_env(self.active, n, "active")]
        spec = self.parent.full_action_spec["action"]
        event = spec.shape[len(self.parent.batch_size) :]
        self._empty = spec.zero().reshape(n, *event)[:0].cpu().numpy()
        self._actions = [self._empty] * n
        self._returns = [np.zeros(0, dtype=np.float32)] * n
        self._t = np.zeros(n, dtype=np.int64)
        self._lengths = np.zeros(n, dtype=np.int64)

    def _load(self, i: int) -> None:
        """The replay of env ``i``'s new episode (nothing where it is not a SIL actor)."""
        self._t[i] = 0
        goal = self.selector.final_goals[i]
        if not self._active[i] or goal not in self.archive:
            self._actions[i] = self._empty
            self._returns[i] = np.zeros(0, dtype=np.float32)
        else:
            self._actions[i] = self.archive.actions(goal)
            g = self.goals
            self._returns[i] = sil_returns(
                step_cells(self.archive.trajectory(goal)),
                goal_trajectory(self.archive, goal, self.selector.follow_trajectory),
                window=g.window,
                sub_goal_reward=g.sub_goal_reward,
                final_reward=g.final_reward,
                gamma=self.gamma,
            )
        self._lengths[i] = len(self._actions[i])

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        n = tensordict_reset.batch_size.numel()
        self._setup(n)
        for i in reset_rows(tensordict, n).tolist():
            self._load(i)
        return self._write(tensordict_reset)

    def _write(self, td: TensorDictBase) -> TensorDictBase:
        shape = td.batch_size
        replaying = self._t < self._lengths
        actions = np.zeros((len(replaying), *self._empty.shape[1:]), dtype=self._empty.dtype)
        values = np.zeros(len(replaying), dtype=np.float32)
        for i in np.flatnonzero(replaying).tolist():
            t = self._t[i]
            actions[i], values[i] = self._actions[i][t], self._returns[i][t]
        td.set(self.sil_key, torch.from_numpy(replaying).reshape(shape))
        td.set(self.action_key, torch.from_numpy(actions).reshape((*shape, *actions.shape[1:])))
        td.set(self.return_key, torch.from_numpy(values).reshape(*shape, 1))
        return td

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        rows = np.flatnonzero(self._t < self._lengths).tolist()
        if not rows:
            return tensordict
        action = tensordict.get("action").clone()
        flat = action.view(len(self._t), -1)
        for i in rows:
            # a copy: the archive's actions are read-only
            flat[i] = torch.tensor(self._actions[i][self._t[i]])
        tensordict.set("action", action)  # on the shallow copy TorchRL's inv makes
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        self._t += 1
        spent = np.asarray(self._active) & (self._t >= self._lengths)
        if spent.any():
            done = next_tensordict.get(self.goals.done_key)
            end = torch.from_numpy(spent).reshape(done.shape)
            truncated = next_tensordict.get(self.goals.truncated_key)
            next_tensordict.set(self.goals.truncated_key, truncated | end)
            next_tensordict.set(self.goals.done_key, done | end)
        return self._write(next_tensordict)

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict
