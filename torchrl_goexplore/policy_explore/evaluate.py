"""The test of a policy-explore run: return to the archive's best cell from the true start.

The paper tests its policy-based runs by having the trained policy return, from the true
start and with sticky actions, to the archive's highest-scoring cell. :func:`evaluate_return`
plays ``episodes`` such episodes in goal envs whose final goal is that cell
(:class:`~torchrl_goexplore.policy_explore.transforms.GoalSelector` with ``fixed_goal``,
sub-goals and entropy temperature as in training, sticky actions 0.25). An episode ends when
it reaches the goal, dies (Montezuma's Revenge), runs out of progress (``T^``) or reaches
``max_steps``; its score is the game score at that end.

A task whose episodes end in their success (a maze: :meth:`Task.goal_terminal_cell
<torchrl_goexplore.tasks.Task.goal_terminal_cell>`) returns to the end-of-episode cell once
an episode succeeded (it then scores best): along the successful trajectory to the goal's
cell, where the episode goes on until it ends (the success, the no-progress end or
``max_steps``), and ``success_rate`` is the share of episodes that scored a success
(:meth:`Task.goal_success_score <torchrl_goexplore.tasks.Task.goal_success_score>`). Such
a return reached its goal when it entered the goal's cell or scored the success
(:func:`reached_terminal_goal`).

A plain-PPO run (the control, ``PolicyExploreConfig.plain_ppo``) is one policy with one
goal: its test plays it from the true start to the env's end, and reaching the goal is the
success. :func:`evaluate_actor` tests an actor in memory (an example's, before any
checkpoint).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torchrl.data import Bounded
from torchrl.envs import ExplorationType, set_exploration_type

from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.envs.threads import close_batched_env
from torchrl_goexplore.learning.checkpoint import checkpoint_file
from torchrl_goexplore.learning.evaluation import (
    bootstrap_ci,
    reset_envs,
    seeded_torch,
    summarise_scores,
)
from torchrl_goexplore.policy_explore.checkpoint import ARCHIVE_FILE, load_policy_checkpoint
from torchrl_goexplore.policy_explore.config import PolicyExploreConfig
from torchrl_goexplore.policy_explore.envs import make_goal_env
from torchrl_goexplore.policy_explore.goals.archive import PolicyArchive
from torchrl_goexplore.policy_explore.learning import make_policy_networks
from torchrl_goexplore.policy_explore.tasks import archive_settings, make_cells, run_task

__all__ = ["GOALS", "evaluate_actor", "evaluate_return", "reached_terminal_goal"]

#: The goals ``evaluate --goal`` knows.
GOALS = ("best",)


def evaluate_return(
    checkpoint: str | Path,
    goal: str = "best",
    episodes: int = 100,
    *,
    num_envs: int = 10,
    max_steps: int | None = None,
    sticky_prob: float = 0.25,
    seed: int = 12345,
    progress: bool = False,
) -> dict[str, Any]:
    """Plays ``episodes`` returns to ``goal`` with the actor of a run folder
    (:func:`evaluate_actor` on its config, archive and actor).

    Returns:
        :func:`evaluate_actor`'s summary with ``goal``, ``checkpoint`` and
        ``frames_trained``.

    Raises:
        ValueError: an unknown ``goal``, ``episodes < 1`` or ``num_envs < 1``.
        CheckpointError, ArchiveError: the run folder cannot be read (named).
    """
    if goal not in GOALS:
        raise ValueError(f"goal must be one of {GOALS}, got {goal!r}")
    file = checkpoint_file(checkpoint)
    state = load_policy_checkpoint(file)
    config = PolicyExploreConfig.from_dict(state["config"])
    archive = PolicyArchive.load(file.parent / ARCHIVE_FILE, **archive_settings(config))
    with seeded_torch(seed):  # initial weights, replaced by the stored ones
        actor, _, gru = make_policy_networks(config)
    actor.load_state_dict(state["actor"])
    summary = evaluate_actor(
        config,
        archive,
        actor,
        [gru.make_tensordict_primer()],
        episodes,
        num_envs=num_envs,
        max_steps=max_steps,
        sticky_prob=sticky_prob,
        seed=seed,
        progress=progress,
    )
    return {
        "goal": goal,
        **summary,
        "checkpoint": str(file),
        "frames_trained": state["counters"].get("frames"),
    }


def evaluate_actor(
    config: PolicyExploreConfig,
    archive: PolicyArchive,
    actor: Any,
    primers: list[Any],
    episodes: int = 100,
    *,
    num_envs: int = 10,
    max_steps: int | None = None,
    sticky_prob: float = 0.25,
    seed: int = 12345,
    progress: bool = False,
) -> dict[str, Any]:
    """Plays ``episodes`` returns from the true start to ``archive``'s best cell with
    ``actor`` in ``num_envs`` goal envs of ``config`` (``primers``: the network's recurrent
    state, ``gru.make_tensordict_primer()``). A plain-PPO run (``config.plain_ppo``) plays
    its one policy with its fixed goal, to the env's end: an episode reaches its goal when
    it scores a success. ``seed`` seeds the envs' draws and the actor's samples: the same
    seed plays the same episodes.

    Returns:
        ``mean_score``, ``ci95``, ``scores`` (game score of each episode),
        ``reached_rate`` (share of episodes that reached the goal; for the end-of-episode
        cell, :func:`reached_terminal_goal`, with ``goal_cell_entered_rate`` the share that
        entered the goal's cell) and its ``reached_ci95``,
        ``goal_cell`` (its key and decoded fields; the end-of-episode cell: ``terminal``
        and the fields of the cell it stands for) and ``goal_score`` (the archive's score
        there; ``None`` where plain PPO's goal is not in it), ``mean_length``, the settings;
        for continuous actions, ``saturated_actions`` (the share of the policy's own action
        components within 1% of the range from a bound); for a task with a success,
        ``success_rate`` and its ``success_ci95``.

    Raises:
        ValueError: ``episodes < 1`` or ``num_envs < 1``.
    """
    if episodes < 1 or num_envs < 1:
        raise ValueError(f"episodes and num_envs must be >= 1, got {episodes}, {num_envs}")
    task = run_task(config)
    terminal = task.goal_terminal_cell(config)
    success = task.goal_success_score()
    if config.plain_ppo:
        target, fixed_goal = DONE_CELL, None  # FixedGoal's goal
    else:
        target = fixed_goal = archive.best_cell(include_done=terminal is not None)
    n = min(num_envs, episodes)
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=episodes, unit="episode", desc="evaluate")
    with seeded_torch(seed):  # the envs' construction draws from it too
        env = make_goal_env(
            config, archive, primers, num_envs=n, seed=seed, fixed_goal=fixed_goal,
            sticky_prob=sticky_prob,
        )  # fmt: skip
        try:
            # a terminal goal, and plain PPO's, play on to the episode's end (its success)
            cut_at_goal = target != DONE_CELL
            scores, reached, lengths, saturated = _play(
                env, actor, episodes, max_steps, bar, cut_at_goal
            )
        finally:
            close_batched_env(env)
            if bar is not None:
                bar.close()
    entered = reached
    if config.plain_ppo:  # never exploring: its goal is reached by the success
        reached = [success is not None and s >= success for s in scores]
    elif target == DONE_CELL and success is not None:
        reached = reached_terminal_goal(reached, scores, success)
    cells = make_cells(config.cells, config.env_id)
    summary = summarise_scores(scores, lengths=lengths)
    if target == DONE_CELL:
        fields = {"terminal": True, **(_fields(cells, terminal) if terminal is not None else {})}
    else:
        fields = _fields(cells, target)
    summary.update(
        goal_cell={"key": target, **fields},
        goal_score=float(archive.score[archive.row(target)]) if target in archive else None,
        reached_rate=float(np.mean(reached)),
        reached_ci95=list(bootstrap_ci(np.asarray(reached, dtype=np.float64))),
        reached=[bool(r) for r in reached],
        plain_ppo=config.plain_ppo,
        sticky_prob=sticky_prob,
        max_steps=max_steps,
        seed=seed,
    )
    if target == DONE_CELL and not config.plain_ppo:
        summary["goal_cell_entered_rate"] = float(np.mean(entered))
    if saturated is not None:
        summary["saturated_actions"] = saturated
    if success is not None:
        won = np.asarray(scores) >= success
        summary.update(
            success_rate=float(won.mean()),
            success_ci95=list(bootstrap_ci(won.astype(np.float64))),
            success_score=success,
        )
    return summary


def reached_terminal_goal(
    entered: Sequence[bool], scores: Sequence[float], success: float
) -> list[bool]:
    """Which returns to the end-of-episode cell reached it: those that entered the goal's
    cell (the last of the trajectory) or scored the success, the terminal state that cell
    stands for. The two differ where the success comes from a neighbouring cell: a maze's
    success radius (0.45) reaches across the goal cell's border when the goal point lies
    off its centre, and the episode then ends before the ball enters the goal's cell.

    Examples:
        >>> reached_terminal_goal([True, False, False], [0.0, 1.0, 0.0], success=1.0)
        [True, True, False]
    """
    return [bool(e) or s >= success for e, s in zip(entered, scores, strict=True)]


def _fields(cells: Any, key: int) -> dict[str, int]:
    return {k: int(v) for k, v in cells.decode(key).items()}


class _Saturation:
    """The share of a continuous policy's own action components (random exploration's
    left out) within 1% of the action range from a bound: a tanh-Gaussian whose location
    drifted far past the bounds plays bang-bang."""

    def __init__(self, env) -> None:
        spec = env.full_action_spec["action"]
        self.bounded = isinstance(spec, Bounded)
        if self.bounded:
            self.low, self.high = spec.space.low, spec.space.high
            self.tol = 0.01 * (self.high - self.low)
        self.near = self.total = 0

    def add(self, td, playing: np.ndarray) -> None:
        if not self.bounded:
            return
        own = torch.as_tensor(playing)
        if "random_explore" in td.keys():  # plain PPO never explores at random
            own = own & ~td.get("random_explore").reshape(-1)
        action = td.get("action")[own]
        near = ((action - self.low[own]) < self.tol[own]) | (
            (self.high[own] - action) < self.tol[own]
        )
        self.near += int(near.sum())
        self.total += near.numel()

    @property
    def share(self) -> float | None:
        return self.near / self.total if self.bounded and self.total else None


def _play(
    env, actor, episodes, max_steps, bar, cut_at_goal=True
) -> tuple[list[float], list[bool], list[int], float | None]:
    """Each env plays its share of the episodes; an episode ends at the goal too
    (``cut_at_goal``). Returns the scores, reached flags and lengths of the episodes and
    the policy's share of saturated actions (``None`` for discrete actions)."""
    batch = env.batch_size[0]
    saturation = _Saturation(env)
    quota = np.full(batch, episodes // batch)
    quota[: episodes % batch] += 1
    length = np.zeros(batch, dtype=np.int64)
    scores: list[float] = []
    reached: list[bool] = []
    lengths: list[int] = []
    td = env.reset()
    with torch.no_grad(), set_exploration_type(ExplorationType.RANDOM):
        while (quota > 0).any():
            td = actor(td)
            saturation.add(td, quota > 0)
            out, td = env.step_and_maybe_reset(td)
            nxt = out.get("next")
            done = nxt.get("done").reshape(batch).numpy()
            at_goal = nxt.get("exploring").reshape(batch).numpy()
            score = nxt.get("episode_score").reshape(batch).numpy()
            length += 1
            cut = (at_goal & cut_at_goal) | (
                length >= max_steps if max_steps else np.zeros(batch, bool)
            )
            for b in np.flatnonzero(done | cut):
                if quota[b] > 0:
                    scores.append(float(score[b]))
                    reached.append(bool(at_goal[b]))
                    lengths.append(int(length[b]))
                    quota[b] -= 1
                    if bar is not None:
                        bar.update(1)
                length[b] = 0
            forced = cut & ~done
            if forced.any():
                td = reset_envs(env, td, forced)
    return scores, reached, lengths, saturation.share
