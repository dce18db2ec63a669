"""Atari games through ALE: the family every Atari task shares, and generic Atari games with
downscaled-frame cells (SI 3.2).

:class:`AtariTask` holds what does not depend on the game: ALE's deterministic env at frame
skip 4 for exploration and demonstrations, the best finished trajectory as the
demonstration, robustification's 4 stacked 105 x 80 frames and the paper's conv-GRU network,
the evaluation with ALE's sticky actions (0.25) and up to 30 no-ops, the presets, and the
goal env of policy-based Go-Explore (the screen for the policy, the RAM for the cells, the
paper's goal-conditioned conv-GRU network). :class:`RamCellsTask` is the family of games
with domain cells from the RAM, the tasks of policy-based Go-Explore.
:class:`DownscaledAtariTask` (``--cells downscaled``) explores any game with the dynamic
downscaled representation.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from torch import nn
from torchrl.envs import CatFrames, Transform

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.archive.stats import room_stats
from torchrl_goexplore.cells import CellRepresentation, DownscaleCells, DynamicRepresentationConfig
from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.cells.packed import PackedCells
from torchrl_goexplore.data.extract import ArchiveTrajectory, extract_atari_demo
from torchrl_goexplore.envs.atari import (
    AtariExploreEnvFactory,
    PolicyExploreGymFactory,
    check_atari_id,
    is_atari,
    make_atari,
)
from torchrl_goexplore.envs.frames import DownsampleFrames
from torchrl_goexplore.envs.snapshot_backends import ALEBackend
from torchrl_goexplore.options import count
from torchrl_goexplore.tasks.base import Task, TaskError
from torchrl_goexplore.tasks.registry import task_classes

__all__ = [
    "RECOMPUTE_EVERY_STEPS",
    "AtariTask",
    "DownscaledAtariTask",
    "RamCellsTask",
    "count_rooms",
    "domain_fields",
    "domain_task",
]

# The paper recomputes the downscaling every 10M steps of runs billions of frames long; in a
# 12M-frame run that schedule never refines the first, ~24-cell representation (measured:
# best score 0 on Montezuma's Revenge). Every 250k steps it reached 2,600 by 4.6M frames.
RECOMPUTE_EVERY_STEPS = 250_000


def count_rooms(cells: Any, keys: np.ndarray) -> int:
    """Distinct (level, room) pairs among cell keys (the end-of-episode cell left out).

    Examples:
        >>> from torchrl_goexplore.tasks.montezuma import MontezumaCells
        >>> cells = MontezumaCells()
        >>> keys = [cells.encode({"level": 0, "room": r, "keys": 0, "x": 1, "y": 1})
        ...         for r in (1, 1, 0)]
        >>> count_rooms(cells, np.array(keys + [-1]))
        2
    """
    keys = np.asarray(keys, dtype=np.int64)
    keys = keys[keys != DONE_CELL]
    if len(keys) == 0:
        return 0
    fields = cells.decode(keys)
    level = fields.get("level", np.zeros_like(keys))
    return len(set(zip(level.tolist(), fields["room"].tolist())))


class AtariTask(Task):
    """What every Atari task shares (a family: subclasses name the game and its cells)."""

    frames_per_step: ClassVar[int] = 4
    systems: ClassVar[tuple[str, ...]] = ("explore", "robustify")
    demo_gamma: ClassVar[float] = 0.999
    snapshot_every: ClassVar[int] = 100
    video_fps: ClassVar[float] = 15.0  # real time at frame skip 4
    #: the observation exploration reads (``"ram"`` for domain cells, frames otherwise)
    explore_obs_type: ClassVar[str] = "ram"

    def check_env(self, env_id: str) -> None:
        if not is_atari(env_id):
            raise TaskError(f"--cells {self.name} needs an ALE env (ALE/...-v5), got {env_id}")
        try:
            check_atari_id(env_id)
        except ValueError as err:
            raise TaskError(f"--env {env_id}: {err}") from None

    def explore_env(self, config: dict[str, Any]) -> Callable[[], gym.Env]:
        return self.replay_env(config, self.explore_obs_type)

    def replay_env(self, config: dict[str, Any], obs_type: str) -> Callable[[], gym.Env]:
        return AtariExploreEnvFactory(
            config["env"], obs_type=obs_type, end_on_life_loss=config["end_on_life_loss"]
        )

    def video_env(self, config: dict[str, Any], obs_type: str | None = None) -> gym.Env:
        return self.replay_env(config, obs_type or self.explore_obs_type)()

    def extract_demos(self, archive: Archive, count: int, source: str) -> list[ArchiveTrajectory]:
        return [extract_atari_demo(archive, source=source)]

    # -- robustification ---------------------------------------------------------------
    def robustify_env(self, settings: Any, evaluation: bool = False) -> gym.Env:
        return AtariExploreEnvFactory(
            settings.env_id,
            obs_type="rgb",
            end_on_life_loss=False,  # no game over on life loss during training
            repeat_action_probability=0.25 if evaluation else 0.0,
        )()

    def evaluation_sticky_in_env(self) -> bool:
        return True  # ALE's own sticky actions

    def obs_transforms(self, settings: Any) -> list[Transform]:
        return [
            DownsampleFrames("pixels", "pixels", grey=settings.grey),
            CatFrames(N=settings.frame_stack, dim=-3, in_keys=["pixels"]),
        ]

    def robustify_defaults(self) -> dict[str, Any]:
        return dict(
            gamma=0.999, lag_window=12, extra_coef=7.0, spread=40, sticky_prob=0.25,
            noise_std=0.0, noop_max=30, reward_c=10.0, success_score=None,
        )  # fmt: skip

    def robustify_preset(self, preset: str, report: dict[str, Any]) -> dict[str, Any]:
        """``"measured"``: Montezuma's Revenge, the first key (70 of 100 episodes from the
        true start in an hour), with the evaluation stopped at the demonstrations' best
        score and after twice the longest demonstration (rounded up to 100 steps), as the
        first-key run did. ``"paper"``: the published runs' network and 32 envs."""
        if preset == "paper":
            return {"hidden": 800, "widths": "64,128,128", "grey": False}
        settings: dict[str, Any] = {
            "hidden": 256,
            "widths": "32,64,64",
            "grey": True,
            "conv_dtype": "bfloat16",
            "lr": 2.5e-4,
            "threshold": 0.2,
            "eval_every": 100_000,
            "eval_episodes": 10,
        }
        demos = report.get("demos") or []
        if demos:
            longest = max(int(d["length"]) for d in demos)
            settings["eval_max_steps"] = 100 * math.ceil(2 * longest / 100)
            settings["eval_stop_score"] = max(float(d["score"]) for d in demos)
        return settings

    def robustify_networks(self, settings: Any) -> tuple[nn.Module, nn.Module, list[Transform]]:
        from torchrl_goexplore.modules.policies import CONV_DTYPES, make_atari_actor_critic

        env = self.robustify_env(settings)
        try:
            actions = int(env.action_space.n)
        finally:
            env.close()
        actor, critic, gru = make_atari_actor_critic(
            actions,
            channels=(1 if settings.grey else 3) * settings.frame_stack,
            hidden=settings.hidden or 800,
            widths=tuple(settings.widths),
            conv_dtype=CONV_DTYPES[settings.conv_dtype],
        )
        return actor, critic, [gru.make_tensordict_primer()]

    # -- policy-based Go-Explore -------------------------------------------------------
    def goal_env(self, config: Any) -> PolicyExploreGymFactory:
        return PolicyExploreGymFactory(
            config.env_id, config.resolved_end_on_death(), config.frameskip
        )

    def goal_obs_transforms(self, config: Any) -> list[Transform]:
        return [DownsampleFrames("pixels", "pixels", grey=config.grey)]

    def goal_stack_transforms(self, config: Any) -> list[Transform]:
        return [CatFrames(N=config.frame_stack, dim=-3, in_keys=["pixels"])]

    def goal_networks(self, config: Any) -> tuple[nn.Module, nn.Module, nn.Module]:
        """The published runs' goal-conditioned conv-GRU
        (:func:`~torchrl_goexplore.modules.goal_policy.make_goal_conditioned_actor_critic`)
        for the game's actions and the cells' goal encoding."""
        from torchrl_goexplore.modules.goal_policy import make_goal_conditioned_actor_critic

        game = PolicyExploreGymFactory(config.env_id, config.resolved_end_on_death())()
        try:
            num_actions = int(game.action_space.n)
        finally:
            game.close()
        return make_goal_conditioned_actor_critic(
            num_actions,
            self.goal_cells(config.env_id).one_hot_size,
            widths=tuple(config.widths),
            hidden=config.hidden,
            frames=config.frame_stack,
            grey=config.grey,
        )

    def goal_frames_per_step(self, config: Any) -> int:
        return int(config.frameskip)


class RamCellsTask(AtariTask):
    """An Atari game with domain cells read from the console RAM (a family: Montezuma's
    Revenge and Pitfall subclass it), goal cells for policy-based Go-Explore and the
    picture of the rooms found.

    Attributes:
        cells_class: the game's :class:`~torchrl_goexplore.cells.packed.PackedCells`.
        pyramid: draw the rooms in Montezuma's pyramid (else on a grid).
    """

    systems: ClassVar[tuple[str, ...]] = ("explore", "robustify", "policy_explore")
    archive_picture: ClassVar[str] = "rooms.png"
    archive_title: ClassVar[str] = "Rooms found"
    cells_class: ClassVar[type[PackedCells]]
    pyramid: ClassVar[bool] = False

    @property
    def config_entry(self) -> str:
        """The entry of a run's configuration that holds the cells' settings."""
        return f"{self.name}_cells"

    def check_env(self, env_id: str) -> None:
        super().check_env(env_id)
        try:
            self.cells_class.check_env(env_id)
        except ValueError as err:
            raise TaskError(f"--cells {self.name}: {err}") from None

    def explore_cells(self, config: dict[str, Any]) -> PackedCells:
        """The cells of a run configuration (its ``<name>_cells`` entry).

        Raises:
            TaskError: no such entry (a configuration of another release).
        """
        if self.config_entry not in config:
            raise TaskError(
                f"the run's configuration has no {self.config_entry!r} entry (written by every "
                f"`goexplore explore --cells {self.name}` run): not a run of this release"
            )
        return self.cells_class(**config[self.config_entry])

    def draw_archive(self, archive: Archive, config: dict[str, Any], path: Any) -> bool:
        from torchrl_goexplore.plot import plot_rooms

        if len(archive) == 0:
            return False
        plot_rooms(archive, config["env"], path, montezuma=self.pyramid)
        return True

    def goal_cells(self, env_id: str) -> PackedCells:
        return self.cells_class(in_key="ram")

    def goal_progress(self, config: Any, cells: PackedCells, archive: Any) -> dict[str, Any]:
        return {"rooms": count_rooms(cells, archive.cells)}

    def draw_goal_cells(self, archive: Any, cells: PackedCells, config: Any, path: Any) -> bool:
        """The archive's cells on their position grids, one panel per room (and level and
        keys), the test's goal (``best_cell``) outlined."""
        keys = archive.cells
        if not (keys != DONE_CELL).any():
            return False  # best_cell needs a cell to return to
        from torchrl_goexplore.plot import plot_cell_grids

        fields = cells.decode(np.where(keys == DONE_CELL, 0, keys))
        goal = archive.best_cell()
        return plot_cell_grids(keys, fields, archive.action_count, path, goal=goal) > 0


def domain_task(env_id: str) -> RamCellsTask | None:
    """The task whose RAM cells know the game of ``env_id``; ``None`` for other games.

    Examples:
        >>> domain_task("ALE/MontezumaRevenge-v5").name, domain_task("ALE/Pong-v5")
        ('montezuma', None)
    """
    for cls in task_classes().values():
        if issubclass(cls, RamCellsTask) and any(g in env_id for g in cls.cells_class.games):
            return cls()
    return None


def domain_fields(archive: Archive, env_id: str, cells: PackedCells) -> dict[str, np.ndarray]:
    """The fields of the RAM cells ``cells`` in every archive row's stored state: each
    snapshot restored in a RAM env of the game and its RAM read by the cells (the
    end-of-episode row, which stores no state, reads zeros).

    A run on generic cells (downscaled frames) is so counted in the game's own terms, the
    rooms and levels its archive reached.

    Raises:
        SnapshotError: a snapshot not made in ``env_id``'s game.
    """
    env = make_atari(env_id, obs_type="ram", frameskip=1)
    env.reset(seed=0)
    backend = ALEBackend()
    rams = np.zeros((len(archive), 128), dtype=np.uint8)
    try:
        for row in np.flatnonzero(archive.cells != DONE_CELL):
            rams[row] = backend.load(env, archive.snapshots[row])
    finally:
        env.close()
    return cells.decode(cells.cells(torch.from_numpy(rams)).numpy())


class DownscaledAtariTask(AtariTask):
    """Any Atari game, cells from downscaled grey frames searched during the run (SI 3.2).

    On a game that has domain cells (Montezuma's Revenge, Pitfall) the run's summary counts
    the rooms (and levels) its archive's states are in, and its picture is the rooms found,
    both read through those cells (:func:`domain_fields`).
    """

    name: ClassVar[str] = "downscaled"
    description: ClassVar[str] = "any ALE game, dynamic downscaled-frame cells (SI 3.2)"
    explore_obs_type: ClassVar[str] = "grayscale"
    archive_picture: ClassVar[str] = "rooms.png"
    archive_title: ClassVar[str] = "Rooms found"

    def add_explore_arguments(self, parser: argparse.ArgumentParser) -> None:
        parser.add_argument(
            "--recompute-first",
            type=count,
            default=None,
            help="downscaled: steps before 1st search",
        )
        parser.add_argument(
            "--recompute-every",
            type=count,
            default=None,
            help=f"downscaled: steps between searches ({RECOMPUTE_EVERY_STEPS}; the paper: 10M)",
        )
        parser.add_argument(
            "--recompute-cells",
            type=count,
            default=None,
            help="downscaled: search when cells exceed",
        )

    def explore_flags(self) -> dict[str, str]:
        return {k: k for k in ("recompute_first", "recompute_every", "recompute_cells")}

    def explore_cells(self, config: dict[str, Any]) -> CellRepresentation:
        return DownscaleCells(1, 1, 2)

    def dynamic_representation(self, config: dict[str, Any]) -> DynamicRepresentationConfig:
        defaults = DynamicRepresentationConfig()
        return DynamicRepresentationConfig(
            first_recompute_steps=config.get("recompute_first") or defaults.first_recompute_steps,
            recompute_interval_steps=config.get("recompute_every") or RECOMPUTE_EVERY_STEPS,
            max_cells=config.get("recompute_cells") or defaults.max_cells,
        )

    def summary(
        self, archive: Archive, milestones: list[Any], config: dict[str, Any]
    ) -> dict[str, Any]:
        domain = domain_task(config["env"])
        valid = archive.cells != DONE_CELL
        if domain is None or not valid.any():
            return {}
        fields = domain_fields(archive, config["env"], domain.cells_class())
        return {"rooms_by": domain.name, **room_stats(fields, valid)}

    def draw_archive(self, archive: Archive, config: dict[str, Any], path: Any) -> bool:
        domain = domain_task(config["env"])
        if domain is None or not (archive.cells != DONE_CELL).any():
            return False
        from torchrl_goexplore.plot import plot_rooms

        fields = domain_fields(archive, config["env"], domain.cells_class())
        plot_rooms(archive, config["env"], path, montezuma=domain.pyramid, fields=fields)
        return True
