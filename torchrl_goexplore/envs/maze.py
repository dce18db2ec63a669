"""gymnasium-robotics mazes (PointMaze, AntMaze) with a fixed start and goal.

The mazes of gymnasium-robotics draw a start and a goal cell at every reset unless the
reset options name them, and add uniform noise (a quarter of a maze cell) to both. For
Go-Explore a run has one start and one goal: :class:`FixedRouteWrapper` resets every
episode with the run's seed and route, so every reset lands on the same start position
and the same goal, and the episode ends on success (the maze's own ``continuing_task=False``:
reward 1 and ``terminated`` within 0.45 of the goal, reward 0 elsewhere). On AntMaze it
also ends the episode where the ant leaves the height range of gymnasium's Ant
(``healthy_z_range``, 0.2-1.0 m for the torso), which AntMaze itself ignores: held, saturated
random torques throw the ant up to 2.7 m, over the 2 m walls, and exploration then maps the
floor around the maze. :class:`MazeEnvFactory` builds that env, picklable for exploration
workers.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

__all__ = ["MAZE_ROUTES", "FixedRouteWrapper", "MazeEnvFactory", "is_maze", "maze_family"]

#: The default route of each maze layout, ``(start, goal)`` as ``(row, column)`` of the
#: maze map (row 0 at the top): start bottom-left, goal in the farthest free corner.
MAZE_ROUTES: dict[str, tuple[tuple[int, int], tuple[int, int]]] = {
    "UMaze": ((3, 1), (1, 1)),
    "Medium": ((6, 1), (1, 6)),
    "Large": ((7, 1), (1, 10)),
}


def is_maze(env_id: str) -> bool:
    """Whether ``env_id`` names a gymnasium-robotics PointMaze or AntMaze task."""
    return env_id.startswith(("PointMaze_", "AntMaze_"))


def maze_family(env_id: str) -> str:
    """The layout of a maze id (``"Large"`` for ``PointMaze_Large-v3``).

    Raises:
        ValueError: not a maze id, or a layout without a default route.

    Examples:
        >>> maze_family("AntMaze_UMaze-v5")
        'UMaze'
    """
    if not is_maze(env_id):
        raise ValueError(f"env_id must name a PointMaze or AntMaze task, got {env_id!r}")
    layout = env_id.split("_", 1)[1].split("-", 1)[0]
    if layout not in MAZE_ROUTES:
        raise ValueError(
            f"{env_id}: the maze layouts with a route are {tuple(MAZE_ROUTES)}, got {layout!r}"
        )
    return layout


class FixedRouteWrapper(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Resets a maze to one start and one goal.

    Every reset uses ``seed`` and the route, so the maze's position noise is the same at
    every reset: one start position, one goal. With ``start_seed`` the start noise is drawn
    afresh at each reset (an evaluation from the true start with the start's spread),
    while the goal stays the run's.

    Args:
        env: a gymnasium-robotics maze env (``continuing_task=False``).
        start, goal: ``(row, column)`` cells of the maze map.
        seed: the reset seed that fixes the start and goal positions.
        start_seed: when given, the seed of a generator of per-episode start noise.
        end_when_unhealthy: AntMaze: ``terminated`` where the inner Ant is not
            ``is_healthy`` (its torso outside ``healthy_z_range``, or a state not finite).

    Raises:
        ValueError: a cell outside the maze or in a wall; ``end_when_unhealthy`` on a maze
            without an ant.
    """

    def __init__(
        self,
        env: gym.Env,
        start: tuple[int, int],
        goal: tuple[int, int],
        seed: int,
        start_seed: int | None = None,
        end_when_unhealthy: bool = False,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self,
            start=start,
            goal=goal,
            seed=seed,
            start_seed=start_seed,
            end_when_unhealthy=end_when_unhealthy,
        )
        gym.Wrapper.__init__(self, env)
        self._ant = getattr(env.unwrapped, "ant_env", None) if end_when_unhealthy else None
        if end_when_unhealthy and self._ant is None:
            raise ValueError(
                f"end_when_unhealthy needs an AntMaze env, got {type(env.unwrapped).__name__}"
            )
        maze = env.unwrapped.maze
        for name, cell in (("start", start), ("goal", goal)):
            row, col = cell
            if not (0 <= row < maze.map_length and 0 <= col < maze.map_width):
                size = f"{maze.map_length}x{maze.map_width}"
                raise ValueError(f"{name} {cell} is outside the {size} maze")
            if maze.maze_map[row][col] == 1:
                raise ValueError(f"{name} {cell} is a wall of the maze")
        self.options = {"reset_cell": np.array(start), "goal_cell": np.array(goal)}
        self.fixed_seed = seed
        self._starts = None if start_seed is None else np.random.default_rng(start_seed)
        self._goal: np.ndarray | None = None

    def reset(self, *, seed=None, options=None):
        if self._starts is None:
            return self.env.reset(seed=self.fixed_seed, options=self.options)
        if self._goal is None:
            self.env.reset(seed=self.fixed_seed, options=self.options)
            self._goal = self.env.unwrapped.goal.copy()
        obs, info = self.env.reset(seed=int(self._starts.integers(2**31)), options=self.options)
        u = self.env.unwrapped
        u.goal = self._goal.copy()
        u.update_target_site_pos()
        obs["desired_goal"] = u.goal.copy()
        info["success"] = bool(np.linalg.norm(obs["achieved_goal"] - u.goal) <= 0.45)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(
            np.asarray(action, dtype=np.float64)
        )
        if self._ant is not None and not self._ant.is_healthy:
            terminated = True
        return obs, reward, terminated, truncated, info


@dataclass
class MazeEnvFactory:
    """Picklable factory of maze envs with a fixed route.

    Attributes:
        env_id: ``PointMaze_{UMaze,Medium,Large}-v3`` or ``AntMaze_{UMaze,Medium,Large}-v5``.
        seed: the reset seed that fixes the start and goal positions.
        max_episode_steps: the time limit (``None``: the env's, 800 for PointMaze_Large).
        start, goal: ``(row, column)`` cells; ``None``: the layout's :data:`MAZE_ROUTES`.
        start_seed: draw the start's noise afresh at every reset from this seed.
        end_when_unhealthy: AntMaze only (ignored on PointMaze): end the episode where the
            ant's torso leaves 0.2-1.0 m (see :class:`FixedRouteWrapper`).

    Examples:
        >>> env = MazeEnvFactory("PointMaze_Large-v3", seed=0)()
        >>> obs, _ = env.reset()
        >>> maze = env.unwrapped.maze
        >>> [int(v) for v in maze.cell_xy_to_rowcol(obs["achieved_goal"])]
        [7, 1]
        >>> [int(v) for v in maze.cell_xy_to_rowcol(obs["desired_goal"])]
        [1, 10]
    """

    env_id: str = "PointMaze_Large-v3"
    seed: int = 0
    max_episode_steps: int | None = None
    start: tuple[int, int] | None = None
    goal: tuple[int, int] | None = None
    start_seed: int | None = None
    end_when_unhealthy: bool = True
    kwargs: dict[str, Any] = field(default_factory=dict)

    def route(self) -> tuple[tuple[int, int], tuple[int, int]]:
        """``(start, goal)`` cells of the env."""
        start, goal = MAZE_ROUTES[maze_family(self.env_id)]
        return tuple(self.start or start), tuple(self.goal or goal)

    def time_limit(self) -> int:
        """The episode's time limit: ``max_episode_steps``, else the env's registered one."""
        if self.max_episode_steps is not None:
            return self.max_episode_steps
        import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)
        return int(gym.spec(self.env_id).max_episode_steps)

    def __call__(self) -> gym.Env:
        import gymnasium_robotics

        gym.register_envs(gymnasium_robotics)
        start, goal = self.route()
        env = gym.make(
            self.env_id,
            continuing_task=False,
            max_episode_steps=self.time_limit(),
            disable_env_checker=True,
            **self.kwargs,
        )
        ant = self.env_id.startswith("AntMaze_")
        return FixedRouteWrapper(
            env, start, goal, self.seed, self.start_seed, self.end_when_unhealthy and ant
        )
