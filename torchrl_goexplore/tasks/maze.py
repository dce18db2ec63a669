"""Robot mazes (gymnasium-robotics PointMaze and AntMaze): position cells and the task.

The agent starts in one corner of the maze and the goal lies in the farthest corner
(:data:`~torchrl_goexplore.envs.maze.MAZE_ROUTES`); the reward is the maze's sparse one
(1 within 0.45 of the goal, where the episode ends). A cell is the agent's ``(x, y)``
position on a grid of the maze's own cells, each split ``split x split`` times: the maze
map is the domain knowledge, and its free cells are the cells' grid neighbours.
"""

from __future__ import annotations

import argparse
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.envs import Transform

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.cells.packed import NO_NEIGHBOUR, PackedCells, pack_ram
from torchrl_goexplore.data.extract import extract_robotics_demos
from torchrl_goexplore.envs.maze import MazeEnvFactory, is_maze
from torchrl_goexplore.options import count
from torchrl_goexplore.tasks.base import Task, TaskError
from torchrl_goexplore.tasks.goal_envs import (
    VECTOR_GOAL_DEFAULTS,
    check_vector_goal_settings,
    gaussian_goal_networks,
    goal_env_inputs,
    goal_env_networks,
    goal_env_states,
    goal_success_progress,
    success_summary,
    vector_goal_inputs,
)

__all__ = ["DEFAULT_SPLIT", "MAZE_INPUTS", "MazeCells", "MazeTask", "default_split"]

#: The entries of a maze observation that the networks read, concatenated.
MAZE_INPUTS = ("observation", "achieved_goal", "desired_goal")


#: Cells along a maze cell's side by agent: PointMaze's maze cells are 1 m wide, which a
#: held random force crosses in a few steps; AntMaze's are 4 m, and an ant under random
#: actions moves about a metre in an exploration rollout, so whole maze cells leave it no
#: new cell to find (AntMaze_UMaze seed 0: 2 cells after 94k steps with 1, the goal after
#: 33k steps with 8, 0.5 m cells).
DEFAULT_SPLIT = {"PointMaze": 1, "AntMaze": 8}


def default_split(env_id: str) -> int:
    """The default ``split`` of a maze env (:data:`DEFAULT_SPLIT`, by agent).

    Examples:
        >>> default_split("AntMaze_UMaze-v5"), default_split("PointMaze_Large-v3")
        (8, 1)
    """
    return DEFAULT_SPLIT[env_id.split("_", 1)[0]]


class MazeCells(PackedCells):
    """The agent's position on a grid of the maze's cells.

    A key packs ``row`` and ``col`` of a grid ``split`` times finer than the maze map
    (row 0 at the top, as in the map); ``split=1`` makes one cell per maze cell.

    Args:
        maze_map: the maze's map (``1`` a wall; rows top to bottom).
        scaling: the size of a maze cell (1 in PointMaze, 4 in AntMaze).
        split: cells along each side of a maze cell.
        in_key: the position entry (the goal env's ``achieved_goal``).

    Examples:
        >>> import torch
        >>> cells = MazeCells([[1, 1, 1], [1, 0, 1], [1, 0, 1], [1, 1, 1]], split=2)
        >>> key = cells.cells(torch.tensor([[0.2, -0.3]]))  # right half of cell (2, 1)
        >>> {k: int(v) for k, v in cells.decode(key.numpy()[0]).items()}
        {'row': 4, 'col': 3}
        >>> cells.maze_cell(key.numpy()).tolist()
        [[2, 1]]
    """

    fields = ("row", "col")
    reads = "the agent's (x, y) position (a gymnasium-robotics maze's achieved_goal)"

    def __init__(
        self,
        maze_map: list[list[Any]],
        scaling: float = 1.0,
        split: int = 1,
        in_key: str = "achieved_goal",
    ) -> None:
        if split < 1:
            raise ValueError(f"split must be >= 1, got {split}")
        if scaling <= 0:
            raise ValueError(f"scaling must be > 0, got {scaling}")
        self.walls = np.array([[cell == 1 for cell in row] for row in maze_map], dtype=bool)
        rows, cols = self.walls.shape
        if rows * split > 256 or cols * split > 256:
            raise ValueError(f"a {rows}x{cols} maze split {split} times exceeds 256 cells a side")
        self.scaling = float(scaling)
        self.split = split
        self.in_key = in_key
        self.x_center = cols / 2 * self.scaling
        self.y_center = rows / 2 * self.scaling

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        # numpy: a batch of positions is a few operations on small arrays, where each
        # torch call's overhead would cost more than the arithmetic (every step of a batch)
        xy = np.asarray(obs.detach().cpu().numpy(), dtype=np.float64)
        per = self.scaling / self.split
        col = np.floor((xy[..., 0] + self.x_center) / per)
        row = np.floor((self.y_center - xy[..., 1]) / per)
        return pack_ram([row, col], obs)

    def maze_cell(self, keys: np.ndarray) -> np.ndarray:
        """``(row, column)`` of the maze map of each key, ``int64 [..., 2]``."""
        fields = self.decode(keys)
        return np.stack([fields["row"] // self.split, fields["col"] // self.split], -1)

    def centre(self, keys: np.ndarray) -> np.ndarray:
        """The ``(x, y)`` centre of each key's cell."""
        fields = self.decode(keys)
        per = self.scaling / self.split
        x = (fields["col"] + 0.5) * per - self.x_center
        y = self.y_center - (fields["row"] + 0.5) * per
        return np.stack([x, y], -1)

    @property
    def one_hot_sizes(self) -> dict[str, int]:
        """One slot per grid row and column of the maze."""
        rows, cols = self.walls.shape
        return {"row": rows * self.split, "col": cols * self.split}

    def neighbours(self, keys: np.ndarray) -> np.ndarray:
        """The 4 grid neighbours of each cell: left, right, below and above.

        :data:`~torchrl_goexplore.cells.packed.NO_NEIGHBOUR` where the neighbour lies in
        a wall of the maze or outside it, and for every side of ``DONE_CELL``.

        Examples:
            >>> cells = MazeCells([[1, 1, 1, 1], [1, 0, 0, 1], [1, 1, 1, 1]])
            >>> key = cells.encode({"row": 1, "col": 1})
            >>> [int(k) for k in cells.neighbours(np.array([key]))[0]] == [
            ...     -2, int(cells.encode({"row": 1, "col": 2})), -2, -2]
            True
        """
        keys = np.asarray(keys, dtype=np.int64).reshape(-1)
        fields = self.decode(keys)
        row, col = fields["row"], fields["col"]
        out = np.full((len(keys), 4), NO_NEIGHBOUR, dtype=np.int64)
        rows, cols = self.walls.shape
        for side, (dr, dc) in enumerate(((0, -1), (0, 1), (1, 0), (-1, 0))):
            r, c = row + dr, col + dc
            inside = (r >= 0) & (c >= 0) & (r < rows * self.split) & (c < cols * self.split)
            free = inside.copy()
            free[inside] = ~self.walls[r[inside] // self.split, c[inside] // self.split]
            free &= keys != DONE_CELL
            out[free, side] = r[free] * 256 + c[free]
        return out


class MazeTask(Task):
    """PointMaze and AntMaze (gymnasium-robotics): position cells on the maze's grid, the
    successful episodes kept as demonstrations, robustification with the Fetch networks
    (separate MLP-GRU towers, a tanh-Gaussian policy) on the observation and the goal, and
    evaluation from the true start with actuator noise.

    Options of ``goexplore explore``: ``--maze-split`` (cells along a side of a maze cell,
    :data:`DEFAULT_SPLIT`: 1 PointMaze, 8 AntMaze) and ``--max-episode-steps`` (the
    maze's time limit by default). Frames count env steps.
    """

    name: ClassVar[str] = "maze"
    description: ClassVar[str] = "PointMaze / AntMaze (gymnasium-robotics), position cells"
    systems: ClassVar[tuple[str, ...]] = ("explore", "robustify", "policy_explore")
    archive_title: ClassVar[str] = "Archive map"
    cells_per_iteration: ClassVar[int] = 16
    steps: ClassVar[int] = 50
    record_finished_min_score: ClassVar[float | None] = 1.0
    # a demonstration of PointMaze_Large is 300-450 steps to the one reward: 0.99 leaves
    # 0.99 ** 400 = 0.018 of it at the start, 0.999 leaves 0.67
    demo_gamma: ClassVar[float] = 0.999
    snapshot_every: ClassVar[int] = 10
    video_fps: ClassVar[float] = 10.0  # PointMaze and AntMaze step 0.1 s and 0.05 s
    # from above, the maze's rows as on its map (row 0 at the top)
    video_camera: ClassVar[dict[str, Any] | None] = {"elevation": -90.0, "azimuth": 90.0}

    def check_env(self, env_id: str) -> None:
        if not is_maze(env_id):
            raise TaskError(
                f"--cells {self.name} needs a maze env (PointMaze_Large-v3, AntMaze_UMaze-v5), "
                f"got {env_id}"
            )
        try:
            MazeEnvFactory(env_id).route()
        except ValueError as err:
            raise TaskError(str(err)) from None

    def add_explore_arguments(self, parser: argparse.ArgumentParser) -> None:
        self.add_time_limit_argument(parser)
        parser.add_argument(
            "--maze-split",
            type=count,
            default=None,
            help="maze: cells along a maze cell's side (1 PointMaze, 8 AntMaze)",
        )

    def explore_flags(self) -> dict[str, str]:
        return {"max_episode_steps": "max_episode_steps", "maze_split": "maze_split"}

    def explore_options(self, args: argparse.Namespace) -> dict[str, Any]:
        split = default_split(args.env) if args.maze_split is None else args.maze_split
        if split < 1:
            raise TaskError(f"--maze-split must be >= 1, got {split}")
        steps = args.max_episode_steps
        if steps is not None and steps < 1:
            raise TaskError(f"--max-episode-steps must be >= 1, got {steps}")
        if steps is None:  # stored, so that demonstrations and robustification keep it
            steps = MazeEnvFactory(args.env).time_limit()
        return {"max_episode_steps": steps, "maze_split": split}

    def explore_env(self, config: dict[str, Any]) -> MazeEnvFactory:
        return MazeEnvFactory(
            config["env"], seed=config["seed"], max_episode_steps=config.get("max_episode_steps")
        )

    def explore_cells(self, config: dict[str, Any]) -> MazeCells:
        env = self.explore_env(config)()
        try:
            maze = env.unwrapped.maze
            split = config.get("maze_split") or default_split(config["env"])
            return MazeCells(maze.maze_map, maze.maze_size_scaling, split)
        finally:
            env.close()

    def end_on_life_loss(self) -> bool:
        return False

    def summary(
        self, archive: Archive, milestones: list[Any], config: dict[str, Any]
    ) -> dict[str, Any]:
        return success_summary(archive, milestones)

    def progress_postfix_success(self) -> bool:
        return True

    def draw_archive(self, archive: Archive, config: dict[str, Any], path: Any) -> bool:
        from torchrl_goexplore.plot import plot_maze_cells

        route = self.explore_env(config).route()
        return plot_maze_cells(archive, self.explore_cells(config), path, route)

    def extract_demos(self, archive: Archive, count: int, source: str) -> list[Any]:
        return extract_robotics_demos(archive, count, source=source)

    # -- robustification ---------------------------------------------------------------
    def robustify_env(self, settings: Any, evaluation: bool = False) -> gym.Env:
        return MazeEnvFactory(
            settings.env_id,
            seed=settings.seed,
            max_episode_steps=settings.max_episode_steps,
            start_seed=settings.seed + 1 if evaluation else None,
        )()

    def obs_transforms(self, settings: Any) -> list[Transform]:
        return goal_env_inputs(MAZE_INPUTS, settings)

    def observation_norm_inputs(self, demos: list[TensorDictBase]) -> torch.Tensor:
        """The network inputs over the demonstrations' states (positions span the maze,
        several metres, beside velocities of a few metres a second)."""
        return goal_env_states(MAZE_INPUTS, demos)

    def check_robustify_settings(self, settings: Any) -> None:
        """The mazes use every setting (standardised inputs, the policy's spread, a
        feed-forward network)."""

    def robustify_defaults(self) -> dict[str, Any]:
        """Fetch's, with the discount of the demonstrations (:attr:`demo_gamma`): with 0.99
        the curriculum of PointMaze_Large stalled 19-67 steps after the demonstrations'
        beginnings on training seed 1 (0.00 from the true start at 1M steps); with 0.999 it
        reached the start on 8 of 10 demonstrations by 500k steps (docs, robot mazes)."""
        return dict(
            gamma=self.demo_gamma, lag_window=10, extra_coef=4.0, spread=40, sticky_prob=0.25,
            noise_std=0.1, noop_max=0, reward_c=None, success_score=1.0,
        )  # fmt: skip

    def robustify_preset(self, preset: str, report: dict[str, Any]) -> dict[str, Any]:
        """``"measured"``: Fetch's measured preset (16 envs, 2 SIL actors, 4 minibatches,
        standardised inputs) with the entropy bonus 1e-3 and the rate 2.5e-4: with Fetch's
        1e-5 and 5e-4 the tanh-Gaussian policy of PointMaze_Large collapsed onto the action
        bounds (entropy -5, KL 0.5 an update) and no evaluation succeeded in 417k steps;
        with these and the discount 0.999, 1.00, 0.92 and 0.82 from the true start after
        1M steps on training seeds 0, 1 and 2 (docs, robot mazes).
        ``"paper"``: the shared published settings."""
        if preset == "paper":
            return {}
        return {
            "num_envs": 16,
            "sil_envs": 2,
            "minibatches": 4,
            "epochs": 4,
            "lr": 2.5e-4,
            "entropy_coeff": 1e-3,
            "obs_norm": True,
            "bootstrap_truncated": True,
            "init_scale": 0.3,
            "eval_every": 100_000,
            "eval_episodes": 20,
        }

    def robustify_networks(self, settings: Any) -> tuple[nn.Module, nn.Module, list[Transform]]:
        env = self.robustify_env(settings)
        try:
            obs_dim = sum(env.observation_space[k].shape[0] for k in MAZE_INPUTS)
            actions = int(env.action_space.shape[0])
        finally:
            env.close()
        return goal_env_networks(settings, obs_dim, actions)

    # -- policy-based Go-Explore ---------------------------------------------------------
    # The goal cells are exploration's (default_split: PointMaze one per maze cell, AntMaze
    # 8 x 8 a maze cell; the one-hot goal is the row and the column); the network reads the
    # observation, the position and the goal position concatenated; a success ends the
    # episode in the end-of-episode cell, which stands for the cell of the goal position as
    # a goal (evaluate --goal best returns there).
    def goal_defaults(self) -> dict[str, Any]:
        """:data:`~torchrl_goexplore.tasks.goal_envs.VECTOR_GOAL_DEFAULTS`."""
        return dict(VECTOR_GOAL_DEFAULTS)

    def check_goal_settings(self, config: Any) -> None:
        check_vector_goal_settings(config, self.name)

    def goal_cells(self, env_id: str) -> MazeCells:
        env = MazeEnvFactory(env_id)()
        try:
            return _goal_cells_of(env, env_id)
        finally:
            env.close()

    def goal_env(self, config: Any) -> MazeEnvFactory:
        """The run's maze: its seed fixes the start and goal positions."""
        return MazeEnvFactory(config.env_id, seed=config.seed)

    def goal_obs_transforms(self, config: Any) -> list[Transform]:
        return vector_goal_inputs(MAZE_INPUTS)

    def goal_networks(self, config: Any) -> tuple[nn.Module, nn.Module, nn.Module]:
        env = self.goal_env(config)()
        try:
            goal_size = _goal_cells_of(env, config.env_id).one_hot_size
            return gaussian_goal_networks(env, MAZE_INPUTS, goal_size, config.hidden, config.env_id)
        finally:
            env.close()

    def goal_terminal_cell(self, config: Any) -> int:
        """The cell of the run's goal position (the success ends the episode there)."""
        return _goal_key(self.goal_cells(config.env_id), config)

    def goal_success_score(self) -> float:
        return 1.0  # the maze's sparse reward, paid once, at the goal

    def goal_progress(self, config: Any, cells: PackedCells, archive: Any) -> dict[str, Any]:
        """``success``: an episode reached the env's goal (reward 1, the end-of-episode
        cell scores 1); ``goal_cell_found``: the archive holds a cell of the goal's maze
        cell; ``success_found_at``: the frames when the first success was found (``None``
        before)."""
        progress = goal_success_progress(archive)
        done = archive.cells == DONE_CELL
        goal = np.array(MazeEnvFactory(config.env_id).route()[1])
        in_goal = (cells.maze_cell(archive.cells[~done]) == goal).all(-1)
        return {
            "success": progress["success"],
            "goal_cell_found": bool(in_goal.any()),
            "success_found_at": progress["success_found_at"],
        }

    def draw_goal_cells(self, archive: Any, cells: PackedCells, config: Any, path: Any) -> bool:
        from torchrl_goexplore.plot import plot_maze_cells

        return plot_maze_cells(archive, cells, path, MazeEnvFactory(config.env_id).route())


def _goal_cells_of(env: gym.Env, env_id: str) -> MazeCells:
    """The goal cells of a maze env: exploration's grid (:func:`default_split`)."""
    maze = env.unwrapped.maze
    return MazeCells(maze.maze_map, maze.maze_size_scaling, default_split(env_id))


def _goal_key(cells: MazeCells, config: Any) -> int:
    """The key of the cell of the goal position of ``config``'s run (its seed places the
    goal within the goal's maze cell)."""
    env = MazeEnvFactory(config.env_id, seed=config.seed)()
    try:
        obs, _ = env.reset()
    finally:
        env.close()
    return int(cells.cells(torch.as_tensor(obs["desired_goal"])[None])[0])
