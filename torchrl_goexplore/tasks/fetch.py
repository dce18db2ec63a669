"""FetchPickAndPlace: its object-centred cells and the task."""

from __future__ import annotations

import argparse
from typing import Any, ClassVar

import gymnasium as gym
import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.envs import CatTensors, ClipTransform, DoubleToFloat, ObservationNorm, Transform

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.cells.packed import PackedCells
from torchrl_goexplore.data.extract import extract_robotics_demos
from torchrl_goexplore.envs.robotics import FetchExploreEnvFactory, is_robotics
from torchrl_goexplore.options import positive
from torchrl_goexplore.tasks.base import Task, TaskError

__all__ = [
    "FetchCells",
    "FetchTask",
    "goal_env_inputs",
    "goal_env_networks",
    "goal_env_states",
    "success_summary",
]


def goal_env_inputs(keys: tuple[str, ...], settings: Any) -> list[Transform]:
    """The network input of a goal env: the entries ``keys`` concatenated into
    ``"observation_vector"``, standardised and clipped when ``settings`` (a
    :class:`~torchrl_goexplore.robustify.RobustifyTask`) holds ``obs_loc`` / ``obs_scale``."""
    transforms: list[Transform] = [
        DoubleToFloat(),
        CatTensors(list(keys), "observation_vector", del_keys=False),
    ]
    if settings.obs_loc is not None:
        key = ["observation_vector"]
        transforms += [
            ObservationNorm(
                loc=torch.tensor(settings.obs_loc),
                scale=torch.tensor(settings.obs_scale),
                in_keys=key,
                standard_normal=True,
            ),
            ClipTransform(in_keys=key, low=-settings.obs_clip, high=settings.obs_clip),
        ]
    return transforms


def goal_env_networks(
    settings: Any, obs_dim: int, action_dim: int
) -> tuple[nn.Module, nn.Module, list[Transform]]:
    """``(actor, critic, primers)`` of a goal env's robustification, reading
    ``"observation_vector"``: the paper's MLP-GRU towers
    (:func:`~torchrl_goexplore.modules.make_fetch_actor_critic`), or with
    ``settings.network == "mlp"`` the feed-forward MLPs of ``settings.hidden`` units (64)
    of TorchRL's MuJoCo PPO (:func:`~torchrl_goexplore.modules.make_mlp_gaussian_actor_critic`),
    which need no recurrent state."""
    from torchrl_goexplore.modules.policies import (
        make_fetch_actor_critic,
        make_mlp_gaussian_actor_critic,
    )

    if settings.network == "mlp":
        hidden = settings.hidden or 64
        actor, critic = make_mlp_gaussian_actor_critic(
            obs_dim, action_dim, hidden, init_scale=settings.init_scale
        )
        return actor, critic, []
    actor, critic, grus = make_fetch_actor_critic(
        obs_dim, action_dim, init_scale=settings.init_scale
    )
    return actor, critic, [g.make_tensordict_primer() for g in grus]


def success_summary(archive: Archive, milestones: list[Any]) -> dict[str, Any]:
    """The summary entries of a task whose success is a score of 1 that ends the episode
    (Fetch, the mazes): whether an episode succeeded, how many did, the first one's length
    and the steps at which it was found."""
    done = archive.cells == DONE_CELL
    success = bool(done.any() and archive.score[done].max() >= 1)
    out: dict[str, Any] = {
        "success": success,
        "successful_trajectories": int(len(archive.finished["entry"])),
    }
    if success:
        out["success_length"] = int(archive.length[archive.row(DONE_CELL)])
        out["success_found_at_steps"] = next(frames for frames, score in milestones if score >= 1)
    return out


def goal_env_states(keys: tuple[str, ...], demos: list[TensorDictBase]) -> torch.Tensor:
    """The concatenated ``keys`` of every demonstration state, ``float64 [N, D]`` (the
    statistics that standardise :func:`goal_env_inputs`)."""
    return torch.cat([torch.cat([d[k] for k in keys], -1).double() for d in demos])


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

    Examples:
        >>> import torch
        >>> obs = torch.zeros(1, 25); obs[0, 3:6] = torch.tensor([1.3, 0.75, 0.4247])
        >>> goal = torch.tensor([[1.3, 0.75, 0.4247]])
        >>> c = FetchCells()
        >>> c.decode(c.cells_from(obs, goal).numpy())["at_target"].tolist()
        [1]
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
    ) -> None:
        if grid <= 0:
            raise ValueError(f"grid must be > 0 metres, got {grid}")
        self.grid = grid
        self.goal_bins = torch.tensor(goal_bins, dtype=torch.float64)
        self.near = near
        self.lift = lift
        self.table_height = table_height
        self.distance_threshold = distance_threshold
        self.in_key = in_key
        self.goal_key = goal_key

    def __call__(self, tensordict):
        prefix = ("next",) if ("next", self.in_key) in tensordict.keys(True) else ()
        return self.cells_from(
            tensordict.get((*prefix, self.in_key)), tensordict.get((*prefix, self.goal_key))
        )

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        raise TypeError("FetchCells needs the goal too: call cells_from(obs, goal)")

    def cells_from(self, obs: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
        """Cell keys from Fetch observations ``[B, 25]`` and goals ``[B, 3]``."""
        obs = obs.to(torch.float64)
        goal = goal.to(torch.float64)
        obj = obs[..., 3:6]
        rel = obs[..., 6:9]
        grid = torch.floor(obj / self.grid).to(torch.int64) + 128
        dist = (obj - goal).norm(dim=-1)
        goal_bin = torch.bucketize(dist, self.goal_bins)
        near = (rel.norm(dim=-1) < self.near).to(torch.int64)
        lifted = (obj[..., 2] > self.table_height + self.lift).to(torch.int64)
        at_target = (dist < self.distance_threshold).to(torch.int64)
        return self._pack(
            [grid[..., 0], grid[..., 1], grid[..., 2], goal_bin, near, lifted, at_target]
        )


class FetchTask(Task):
    """FetchPickAndPlace (gymnasium-robotics): object-centred cells, the successful
    episodes kept as demonstrations, robustification with the paper's separate MLP-GRU
    towers and a tanh-Gaussian policy, evaluation with actuator noise and sticky actions.

    Options of ``goexplore explore``: ``--fetch-grid`` (the object grid in metres, 0.08) and
    ``--max-episode-steps`` (the time limit, 300). Frames count env steps.
    """

    name: ClassVar[str] = "fetch"
    description: ClassVar[str] = "FetchPickAndPlace-v4, object-centred cells"
    systems: ClassVar[tuple[str, ...]] = ("explore", "robustify")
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
