"""The task of a policy-based run, asked through its hooks: the tasks it runs on, their goal
cells, the actions the archive keeps.

Everything policy-based Go-Explore needs to know about a task (the gymnasium env, the
observation transforms, the networks, the goal cells, the frames a step counts, what
success means) is a hook of :class:`~torchrl_goexplore.tasks.Task` (its "policy-based
Go-Explore" section); this module asks them for a run's config and never branches on a
task's name.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from torchrl_goexplore.cells.packed import PackedCells
from torchrl_goexplore.policy_explore.checkpoint import ACTION_KEY
from torchrl_goexplore.tasks import Task, get_task, task_names

__all__ = ["action_dim", "archive_settings", "goal_task_names", "make_cells", "run_task"]


def goal_task_names() -> tuple[str, ...]:
    """The tasks policy-based Go-Explore runs on (their cells encode goals and know their
    grid neighbours).

    Examples:
        >>> {"maze", "montezuma", "pitfall"} <= set(goal_task_names())
        True
    """
    return tuple(n for n in task_names() if "policy_explore" in get_task(n).systems)


def run_task(config: Any) -> Task:
    """The task of a run's config (``config.cells``).

    Raises:
        ValueError: a task that policy-based Go-Explore does not run on.
    """
    if config.cells not in goal_task_names():
        raise ValueError(f"cells must be one of {goal_task_names()}, got {config.cells!r}")
    return get_task(config.cells)


def make_cells(kind: str, env_id: str | None = None) -> PackedCells:
    """The goal cells of task ``kind`` (one of :func:`goal_task_names`) on ``env_id`` (the
    task's default env when ``None``: a task whose cells depend on the env needs it).

    Raises:
        ValueError: an unknown ``kind``, or cells that do not know ``env_id``'s env.

    Examples:
        >>> make_cells("montezuma").one_hot_size
        81
        >>> make_cells("maze", "PointMaze_UMaze-v3").one_hot_sizes
        {'row': 5, 'col': 5}
    """
    if kind not in goal_task_names():
        raise ValueError(f"cells must be one of {goal_task_names()}, got {kind!r}")
    task = get_task(kind)
    if env_id is None:
        env_id = ""
    else:
        task.check_env(env_id)
    return task.goal_cells(env_id)


def action_dim(config: Any) -> int | None:
    """The length of the run's continuous actions, ``None`` for discrete ones (the layout of
    the actions the archive keeps).

    Raises:
        ValueError: an action space neither ``Discrete`` nor a one-dimensional ``Box``.
    """
    env = run_task(config).goal_env(config)()
    try:
        space = env.action_space
    finally:
        env.close()
    if isinstance(space, gym.spaces.Discrete):
        return None
    if isinstance(space, gym.spaces.Box) and len(space.shape) == 1:
        return int(space.shape[0])
    raise ValueError(
        f"env_id {config.env_id!r}: policy-based Go-Explore takes Discrete or 1-d Box actions, "
        f"got {space}"
    )


def archive_settings(config: Any) -> dict[str, Any]:
    """The :class:`~torchrl_goexplore.policy_explore.goals.PolicyArchive` settings of a run:
    the frames a step counts, the game score as the score, the executed actions kept in
    their layout (:func:`action_dim`)."""
    return {
        "frames_per_step": run_task(config).goal_frames_per_step(config),
        "score_key": ("next", "episode_score"),
        "action_key": ACTION_KEY,
        "action_dim": action_dim(config),
    }
