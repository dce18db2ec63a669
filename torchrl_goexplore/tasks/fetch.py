"""FetchPickAndPlace: its object-centred cells and the task."""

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
from torchrl_goexplore.envs.robotics import FetchExploreEnvFactory, is_robotics
from torchrl_goexplore.options import positive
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

__all__ = ["FETCH_INPUTS", "FetchCells", "FetchTask"]

#: The entries of a Fetch observation that the networks read, concatenated.
FETCH_INPUTS = ("observation", "desired_goal")


class FetchCells(PackedCells):
    """Fetch pick-and-place: an object-centred cell.

    Fields: the object position on a ``grid`` (metres) lattice, the object-to-goal distance
    bin, whether the object is near the gripper (touching / grasped), whether it is lifted
    off the table and whether it is at the target (``distance_threshold``).

    Args:
        grid: object position resolution in metres (0.08: with 0.04 the archive grew past
            20,000 cells and found no success in 200,000 steps on FetchPickAndPlace seed 0;
            with 0.08 seeds 0, 1 and 2 succeeded after 4.8k, 137k and 43k steps).
        goal_bins: upper edges of the distance-to-goal bins in metres.
        near: gripper-object distance below which the object counts as touched (metres).
        lift: height above the object's resting height that counts as lifted (metres).
        table_height: the object's resting height (0.42470 in FetchPickAndPlace).
        distance_threshold: the env's success distance (0.05).
        workspace: ``(low, high)`` corners (metres) of the box whose grid positions have a
            slot of their own in a goal's one-hot encoding (policy-based Go-Explore) and
            grid neighbours; positions outside share the slot at the box's edge. The
            default holds the object's starts and targets (within 0.15 m of the gripper's
            start, targets up to 0.45 m above the table) and the arm's reach around them;
            the table is the second height slot, the first holds an object fallen off it.
        clip_to_workspace: put an object outside the workspace in the cell at its edge, as
            its one-hot encoding does (the goal cells of policy-based Go-Explore, where two
            keys of one encoding would be two goals the policy cannot tell apart; an object
            knocked off the table is one cell, not a trail of cells down to the floor).

    Examples:
        >>> import torch
        >>> obs = torch.zeros(1, 25); obs[0, 3:6] = torch.tensor([1.3, 0.75, 0.4247])
        >>> goal = torch.tensor([[1.3, 0.75, 0.4247]])
        >>> c = FetchCells()
        >>> c.decode(c.cells_from(obs, goal).numpy())["at_target"].tolist()
        [1]
        >>> c.one_hot_size  # 10 + 9 + 9 grid slots, 5 distance bins, 3 flags, 2 "done"
        41
    """

    fields = ("ox", "oy", "oz", "goal_bin", "near", "lifted", "at_target")

    games = ("Fetch",)

    def __init__(
        self,
        grid: float = 0.08,
        goal_bins: tuple[float, ...] = (0.05, 0.1, 0.2, 0.3),
        near: float = 0.03,
        lift: float = 0.02,
        table_height: float = 0.42470,
        distance_threshold: float = 0.05,
        in_key: str = "observation",
        goal_key: str = "desired_goal",
        workspace: tuple[tuple[float, float, float], tuple[float, float, float]] = (
            (1.0, 0.4, 0.32),
            (1.7, 1.1, 0.96),
        ),
        clip_to_workspace: bool = False,
    ) -> None:
        if grid <= 0:
            raise ValueError(f"grid must be > 0 metres, got {grid}")
        low, high = (np.asarray(corner, dtype=np.float64) for corner in workspace)
        if low.shape != (3,) or high.shape != (3,) or not (low < high).all():
            raise ValueError(
                f"workspace must be ((x, y, z) low, (x, y, z) high) with low < high, "
                f"got {workspace}"
            )
        self.grid = grid
        self.goal_bins = np.asarray(goal_bins, dtype=np.float64)
        self.near = near
        self.lift = lift
        self.table_height = table_height
        self.distance_threshold = distance_threshold
        self.in_key = in_key
        self.goal_key = goal_key
        # the grid fields' values of the box's corners (a field is floor(x / grid) + 128)
        self._band = np.stack([np.floor(c / grid) + 128 for c in (low, high)]).astype(np.int64)
        self.clip_to_workspace = clip_to_workspace

    @property
    def one_hot_low(self) -> dict[str, int]:
        """The object grid's fields start at the workspace's low corner."""
        low = dict.fromkeys(self.fields, 0)
        low.update(zip(("ox", "oy", "oz"), self._band[0].tolist()))
        return low

    @property
    def one_hot_sizes(self) -> dict[str, int]:
        """A slot per grid position of the workspace, per distance bin and per flag."""
        grid = (self._band[1] - self._band[0] + 1).tolist()
        return {
            "ox": grid[0], "oy": grid[1], "oz": grid[2],
            "goal_bin": len(self.goal_bins) + 1, "near": 2, "lifted": 2, "at_target": 2,
        }  # fmt: skip

    def neighbours(self, keys: np.ndarray) -> np.ndarray:
        """The object one grid step away along x (back, forward) and y (right, left), its
        other fields as they are (the key does not say where the goal is, so the distance
        bin stays that of the cell); :data:`~torchrl_goexplore.cells.packed.NO_NEIGHBOUR`
        outside the workspace and for every side of ``DONE_CELL``.

        Examples:
            >>> c = FetchCells()
            >>> key = c.encode({"ox": 144, "oy": 137, "oz": 133, "goal_bin": 2,
            ...                 "near": 0, "lifted": 0, "at_target": 0})
            >>> [c.decode(k)["ox"].item() for k in c.neighbours(np.array([key]))[0, :2]]
            [143, 145]
        """
        keys = np.asarray(keys, dtype=np.int64).reshape(-1)
        fields = self.decode(keys)
        out = np.full((len(keys), 4), NO_NEIGHBOUR, dtype=np.int64)
        for side, (name, axis, step) in enumerate(
            [("ox", 0, -1), ("ox", 0, 1), ("oy", 1, -1), ("oy", 1, 1)]
        ):
            moved = dict(fields)
            moved[name] = fields[name] + step
            inside = (moved[name] >= self._band[0, axis]) & (moved[name] <= self._band[1, axis])
            inside &= keys != DONE_CELL
            if inside.any():
                out[inside, side] = self.encode({k: v[inside] for k, v in moved.items()})
        return out

    def cell_of_goal(self, goal: np.ndarray) -> int:
        """The cell of the object resting at ``goal`` (``[3]``, metres), held by the
        gripper where the goal is off the table: the cell a success stands for."""
        goal = torch.as_tensor(np.asarray(goal, dtype=np.float64))
        lifted = float(goal[2]) > self.table_height + self.lift
        obs = torch.zeros(1, 25, dtype=torch.float64)
        obs[0, 3:6] = goal
        obs[0, 6:9] = 0.0 if lifted else 2 * self.near  # object-to-gripper offset
        return int(self.cells_from(obs, goal[None])[0])

    def __call__(self, tensordict):
        prefix = ("next",) if ("next", self.in_key) in tensordict.keys(True) else ()
        return self.cells_from(
            tensordict.get((*prefix, self.in_key)), tensordict.get((*prefix, self.goal_key))
        )

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        raise TypeError("FetchCells needs the goal too: call cells_from(obs, goal)")

    def cells_from(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Cell keys from Fetch observations ``[B, 25]`` and goals ``[B, 3]``."""
        # numpy: a batch of cells is a few operations on small arrays, where each torch
        # call's overhead costs more than the arithmetic (every step of every batch)
        o = np.asarray(obs.detach().cpu().numpy(), dtype=np.float64)
        target = np.asarray(goal.detach().cpu().numpy(), dtype=np.float64)
        obj, rel = o[..., 3:6], o[..., 6:9]
        grid = np.floor(obj / self.grid) + 128
        if self.clip_to_workspace:
            grid = np.clip(grid, self._band[0], self._band[1])
        dist = np.linalg.norm(obj - target, axis=-1)
        goal_bin = np.searchsorted(self.goal_bins, dist, side="left")  # torch's bucketize
        near = np.linalg.norm(rel, axis=-1) < self.near
        lifted = obj[..., 2] > self.table_height + self.lift
        at_target = dist < self.distance_threshold
        fields = [grid[..., 0], grid[..., 1], grid[..., 2], goal_bin, near, lifted, at_target]
        return pack_ram(fields, obs)


class FetchTask(Task):
    """FetchPickAndPlace (gymnasium-robotics): object-centred cells, the successful
    episodes kept as demonstrations, robustification with the paper's separate MLP-GRU
    towers and a tanh-Gaussian policy, evaluation with actuator noise and sticky actions;
    policy-based Go-Explore with exploration's cells as goals and the maze's
    goal-conditioned MLP-GRU.

    Options of ``goexplore explore``: ``--fetch-grid`` (the object grid in metres, 0.08) and
    ``--max-episode-steps`` (the time limit, 300). Frames count env steps.
    """

    name: ClassVar[str] = "fetch"
    description: ClassVar[str] = "FetchPickAndPlace-v4, object-centred cells"
    systems: ClassVar[tuple[str, ...]] = ("explore", "robustify", "policy_explore")
    archive_title: ClassVar[str] = "Archive map"
    cells_per_iteration: ClassVar[int] = 16
    steps: ClassVar[int] = 30
    record_finished_min_score: ClassVar[float | None] = 1.0
    demo_gamma: ClassVar[float] = 0.99
    snapshot_every: ClassVar[int] = 10
    video_fps: ClassVar[float] = 25.0  # dt 0.04 s
    # gymnasium-robotics' Fetch viewer: looking at the table from the front left
    video_camera: ClassVar[dict[str, Any] | None] = {
        "distance": 1.9, "azimuth": 132.0, "elevation": -18.0, "lookat": (1.3, 0.75, 0.55),
    }  # fmt: skip

    def check_env(self, env_id: str) -> None:
        if not is_robotics(env_id):
            raise TaskError(
                f"--cells {self.name} needs a Fetch env (FetchPickAndPlace-v4), got {env_id}"
            )

    def add_explore_arguments(self, parser: argparse.ArgumentParser) -> None:
        self.add_time_limit_argument(parser)
        parser.add_argument(
            "--fetch-grid", type=positive, default=None, help="fetch: object grid in metres (0.08)"
        )

    def explore_flags(self) -> dict[str, str]:
        return {"max_episode_steps": "max_episode_steps", "fetch_grid": "fetch_grid"}

    def explore_options(self, args: argparse.Namespace) -> dict[str, Any]:
        steps = 300 if args.max_episode_steps is None else args.max_episode_steps
        grid = 0.08 if args.fetch_grid is None else args.fetch_grid
        if steps < 1:
            raise TaskError(f"--max-episode-steps must be >= 1, got {steps}")
        if not grid > 0:
            raise TaskError(f"--fetch-grid must be > 0 metres, got {grid}")
        return {"max_episode_steps": steps, "fetch_grid": grid}

    def explore_env(self, config: dict[str, Any]) -> FetchExploreEnvFactory:
        return FetchExploreEnvFactory(
            config["env"], seed=config["seed"], max_episode_steps=config["max_episode_steps"]
        )

    def replay_env(self, config: dict[str, Any], obs_type: str) -> FetchExploreEnvFactory:
        return self.explore_env(config)

    def explore_cells(self, config: dict[str, Any]) -> FetchCells:
        return FetchCells(grid=config.get("fetch_grid") or 0.08)

    def summary(
        self, archive: Archive, milestones: list[Any], config: dict[str, Any]
    ) -> dict[str, Any]:
        return success_summary(archive, milestones)

    def progress_postfix_success(self) -> bool:
        return True

    def draw_archive(self, archive: Archive, config: dict[str, Any], path: Any) -> bool:
        from torchrl_goexplore.plot import plot_fetch_cells

        return plot_fetch_cells(archive, config.get("fetch_grid") or 0.08, path)

    def extract_demos(self, archive: Archive, count: int, source: str) -> list[Any]:
        return extract_robotics_demos(archive, count, source=source)

    # -- robustification ---------------------------------------------------------------
    def robustify_env(self, settings: Any, evaluation: bool = False) -> gym.Env:
        return FetchExploreEnvFactory(
            settings.env_id, seed=settings.seed, max_episode_steps=settings.max_episode_steps
        )()

    def obs_transforms(self, settings: Any) -> list[Transform]:
        return goal_env_inputs(("observation", "desired_goal"), settings)

    def observation_norm_inputs(self, demos: list[TensorDictBase]) -> torch.Tensor:
        """The network inputs over the demonstrations' states (their statistics standardise
        the inputs: positions of about 1 m beside velocities and finger widths of 0.01)."""
        return goal_env_states(("observation", "desired_goal"), demos)

    def check_robustify_settings(self, settings: Any) -> None:
        """Fetch uses every setting (its inputs may be standardised, its spread set, its
        network feed-forward)."""

    def robustify_defaults(self) -> dict[str, Any]:
        return dict(
            gamma=0.99, lag_window=10, extra_coef=4.0, spread=40, sticky_prob=0.25,
            noise_std=0.05, noop_max=0, reward_c=None, success_score=1.0,
        )  # fmt: skip

    def robustify_preset(self, preset: str, report: dict[str, Any]) -> dict[str, Any]:
        """``"measured"``: ten demonstrations of exploration seed 0, 1M steps: 0.88, 0.98 and
        0.86 success from the true start over 100 episodes (seeds 0, 1, 2; sampled actions);
        without the last two entries seeds 0 and 2 had 0.01 and 0.38."""
        if preset == "paper":
            return {}
        return {
            "num_envs": 16,
            "sil_envs": 2,
            "minibatches": 4,
            "epochs": 4,
            "lr": 5e-4,
            "obs_norm": True,
            "bootstrap_truncated": True,
            "init_scale": 0.3,
            "eval_every": 100_000,
            "eval_episodes": 20,
        }

    def robustify_networks(self, settings: Any) -> tuple[nn.Module, nn.Module, list[Transform]]:
        env = self.robustify_env(settings)
        try:
            space = env.observation_space
            obs_dim = space["observation"].shape[0] + space["desired_goal"].shape[0]
            actions = int(env.action_space.shape[0])
        finally:
            env.close()
        return goal_env_networks(settings, obs_dim, actions)

    # -- policy-based Go-Explore ---------------------------------------------------------
    # The goal cells are exploration's (8 cm object grid, distance bin, touched, lifted, at
    # the target) clipped to the workspace, one-hot over it; the network reads the
    # observation and the target; a success ends the episode in the end-of-episode cell,
    # which stands for the cell of the object held at the target as a goal (evaluate
    # --goal best returns there).
    def goal_defaults(self) -> dict[str, Any]:
        """:data:`~torchrl_goexplore.tasks.goal_envs.VECTOR_GOAL_DEFAULTS`."""
        return dict(VECTOR_GOAL_DEFAULTS)

    def check_goal_settings(self, config: Any) -> None:
        check_vector_goal_settings(config, self.name)

    def goal_cells(self, env_id: str) -> FetchCells:
        return FetchCells(clip_to_workspace=True)

    def goal_env(self, config: Any) -> FetchExploreEnvFactory:
        """The run's Fetch env: its seed fixes the object's start and the target."""
        return FetchExploreEnvFactory(config.env_id, seed=config.seed)

    def goal_obs_transforms(self, config: Any) -> list[Transform]:
        return vector_goal_inputs(FETCH_INPUTS)

    def goal_networks(self, config: Any) -> tuple[nn.Module, nn.Module, nn.Module]:
        env = self.goal_env(config)()
        try:
            goal_size = self.goal_cells(config.env_id).one_hot_size
            return gaussian_goal_networks(
                env, FETCH_INPUTS, goal_size, config.hidden, config.env_id
            )
        finally:
            env.close()

    def goal_terminal_cell(self, config: Any) -> int:
        """The cell of the object at the run's target (the success ends the episode)."""
        env = self.goal_env(config)()
        try:
            obs, _ = env.reset()
        finally:
            env.close()
        return self.goal_cells(config.env_id).cell_of_goal(obs["desired_goal"])

    def goal_success_score(self) -> float:
        return 1.0  # the success reward, paid once, where the episode ends

    def goal_progress(self, config: Any, cells: PackedCells, archive: Any) -> dict[str, Any]:
        """``success``: an episode put the object at the target (the end-of-episode cell
        scores 1); ``success_found_at``: the frames when the first one was found."""
        return goal_success_progress(archive)

    def draw_goal_cells(self, archive: Any, cells: PackedCells, config: Any, path: Any) -> bool:
        from torchrl_goexplore.plot import plot_fetch_cells

        return plot_fetch_cells(archive, cells.grid, path, cells=cells)
