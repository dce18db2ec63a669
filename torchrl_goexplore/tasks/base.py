"""Task: everything the three systems need to know about one task, in one object.

A task names the envs it fits and builds, for exploration with restore (Algorithm 1), the
env factory, the cell representation and the selection rule; for demonstrations, the
extraction rule and the replay env; for robustification (Algorithm 2), the training and
evaluation envs, the observation transforms, the networks, the per-domain settings and the
presets; for policy-based Go-Explore (Algorithm 3), the goal cells (their one-hot encoding
and grid neighbours), the deterministic env, the observation transforms, the
goal-conditioned networks, the frames a step counts, what the end-of-episode cell stands
for as a goal and what counts as a success. The systems, the command line, the videos and
the reports ask a task by name (:func:`~torchrl_goexplore.tasks.get_task`) and never branch
on one.

A new task is one module: a subclass with a ``name`` that fills in what it supports; it is
known as soon as the class is defined (the docs' "Adding a task" page).
A method a task does not support raises :class:`TaskError` naming the task and the system.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar

import gymnasium as gym

from torchrl_goexplore.options import count

if TYPE_CHECKING:
    from torch import nn
    from torchrl.envs import Transform

    from torchrl_goexplore.archive import Archive, SelectionWeights
    from torchrl_goexplore.cells import CellRepresentation
    from torchrl_goexplore.cells.downscale import DynamicRepresentationConfig
    from torchrl_goexplore.cells.packed import PackedCells
    from torchrl_goexplore.data.extract import ArchiveTrajectory

__all__ = ["Task", "TaskError"]


class TaskError(ValueError):
    """A task asked for something it does not have, or given an env it does not fit."""


class Task:
    """The description of one task; subclasses fill in the systems they support.

    Attributes:
        name: the registry name (the ``--cells`` value of ``goexplore explore``).
        description: one line for ``--help`` and the docs.
        systems: the systems the task supports, of ``"explore"`` (Algorithm 1),
            ``"robustify"`` (Algorithm 2) and ``"policy_explore"`` (Algorithm 3).
        archive_picture: the file :meth:`draw_archive` writes in an exploration run.
        archive_title: the heading of that picture in a run's report.
        frames_per_step: emulator frames an env step counts (4 on Atari: frame skip 4).
        cells_per_iteration, steps: exploration's K and L defaults (SI 3.1).
        record_finished_min_score: exploration keeps finished episodes scoring at least
            this (``None``: only the end-of-episode cell), which demonstrations read.
        demo_gamma, snapshot_every: the discount of the demonstrations' returns and the
            steps between their snapshots (``goexplore demos``).
        video_fps: frames a second of a real-time video.
        video_camera: the MuJoCo free camera of videos (``distance``, ``azimuth``,
            ``elevation``, ``lookat``; what it leaves out, MuJoCo's view of the whole model).
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    systems: ClassVar[tuple[str, ...]] = ()
    archive_picture: ClassVar[str] = "archive.png"
    archive_title: ClassVar[str] = "The archive"
    frames_per_step: ClassVar[int] = 1
    cells_per_iteration: ClassVar[int] = 100
    steps: ClassVar[int] = 100
    record_finished_min_score: ClassVar[float | None] = None
    demo_gamma: ClassVar[float] = 0.999
    snapshot_every: ClassVar[int] = 100
    video_fps: ClassVar[float] = 15.0
    video_camera: ClassVar[dict[str, Any] | None] = None

    def _unsupported(self, what: str) -> TaskError:
        return TaskError(f"task {self.name!r} does not support {what}")

    # -- envs -----------------------------------------------------------------------
    def check_env(self, env_id: str) -> None:
        """Raises :class:`TaskError` (naming what fits) when ``env_id`` is not this task's."""

    # -- exploration (Algorithm 1) ----------------------------------------------------
    def add_explore_arguments(self, parser: argparse.ArgumentParser) -> None:
        """Adds the task's own options of ``goexplore explore`` (default ``None``: not
        given); :meth:`explore_options` reads them. Options of another task are refused."""

    @staticmethod
    def add_time_limit_argument(parser: argparse.ArgumentParser) -> None:
        """Adds ``--max-episode-steps`` once, for the tasks whose exploration episodes have
        a time limit of their own (Fetch, the mazes)."""
        if "--max-episode-steps" not in parser._option_string_actions:
            parser.add_argument(
                "--max-episode-steps",
                type=count,
                default=None,
                help="robotics: the episode time limit (fetch 300, maze the env's)",
            )

    def explore_flags(self) -> dict[str, str]:
        """The task's own options: argparse ``dest`` -> the configuration entry it sets
        (``"a.b"``: entry ``b`` of the dict ``a``). A resume compares them with the run's."""
        return {}

    def explore_options(self, args: argparse.Namespace) -> dict[str, Any]:
        """The entries of a new run's configuration that the task's options set.

        Raises:
            TaskError: an option out of range (naming it).
        """
        config: dict[str, Any] = {}
        for dest, path in self.explore_flags().items():
            value = getattr(args, dest, None)
            if value is not None:
                *parents, leaf = path.split(".")
                where = config
                for part in parents:
                    where = where.setdefault(part, {})
                where[leaf] = value
        return config

    def end_on_life_loss(self) -> bool:
        """Whether exploration ends an episode on a lost life unless the command line says."""
        return True

    def explore_env(self, config: dict[str, Any]) -> Callable[[], gym.Env]:
        """A picklable factory of the deterministic gymnasium env exploration restores."""
        raise self._unsupported("exploration")

    def explore_cells(self, config: dict[str, Any]) -> CellRepresentation:
        """The cell representation of a run configuration."""
        raise self._unsupported("exploration")

    def selection(self, config: dict[str, Any]) -> SelectionWeights:
        """The selection rule of a run configuration (count weights, SI 3.6)."""
        from torchrl_goexplore.archive import SelectionWeights

        return SelectionWeights()

    def dynamic_representation(self, config: dict[str, Any]) -> DynamicRepresentationConfig | None:
        """The schedule of the representation search, for tasks whose cells are learned."""
        return None

    def summary(
        self, archive: Archive, milestones: list[Any], config: dict[str, Any]
    ) -> dict[str, Any]:
        """Task-specific entries of an exploration run's ``summary.json`` (``config``: the
        run's configuration)."""
        return {}

    def progress_postfix_success(self) -> bool:
        """Whether the progress bar shows a success flag instead of rooms."""
        return False

    def draw_archive(self, archive: Archive, config: dict[str, Any], path: str | Path) -> bool:
        """Draws the archive (rooms found, an archive map) to ``path``; ``False`` when the
        task has no picture of its archive."""
        return False

    # -- demonstrations ---------------------------------------------------------------
    def extract_demos(self, archive: Archive, count: int, source: str) -> list[ArchiveTrajectory]:
        """The trajectories of an exploration archive that become demonstrations (SI 15.1)."""
        raise self._unsupported("demonstrations")

    def replay_env(self, config: dict[str, Any], obs_type: str) -> Callable[[], gym.Env]:
        """The env factory demonstrations are replayed in (``obs_type`` for Atari)."""
        return self.explore_env(config)

    def video_env(self, config: dict[str, Any], obs_type: str | None = None) -> gym.Env:
        """An env whose ``render()`` shows an exploration run's frames."""
        return self.explore_env(config)()

    # -- robustification (Algorithm 2) -----------------------------------------------
    def robustify_env(self, settings: Any, evaluation: bool = False) -> gym.Env:
        """The gymnasium env of robustification: the demonstrations' deterministic env, or
        the evaluation's stochastic one. ``settings`` is the
        :class:`~torchrl_goexplore.robustify.RobustifyTask`."""
        raise self._unsupported("robustification")

    def evaluation_sticky_in_env(self) -> bool:
        """Whether the evaluation env applies its sticky actions itself (ALE does), so the
        evaluation stack adds none."""
        return False

    def obs_transforms(self, settings: Any) -> list[Transform]:
        """TorchRL transforms from the raw observations to the networks' inputs."""
        return []

    def robustify_defaults(self) -> dict[str, Any]:
        """The per-domain settings of robustification (SI 13-15): discount, lag window,
        extra steps, start spread, stochasticity, reward scaling, success score."""
        raise self._unsupported("robustification")

    def robustify_preset(self, preset: str, report: dict[str, Any]) -> dict[str, Any]:
        """The ``goexplore robustify`` settings that ``preset`` (``"measured"``: what met the
        task's targets; ``"paper"``: the published runs') gives this task, for demonstrations
        whose ``report.json`` is ``report``."""
        return {}

    def check_robustify_settings(self, settings: Any) -> None:
        """Refuses network or input settings the task does not use (``ValueError``): by
        default the Fetch ones (the policy's initial spread, standardised inputs, the
        feed-forward network)."""
        if settings.init_scale != 1.0:
            raise ValueError(f"init_scale applies to fetch tasks only, got {self.name!r}")
        if settings.obs_loc is not None or settings.obs_scale is not None:
            raise ValueError(f"obs_loc / obs_scale apply to fetch tasks only, got {self.name!r}")
        if settings.network != "paper":
            raise ValueError(
                f"network {settings.network!r} applies to fetch and maze tasks only, "
                f"got {self.name!r} (whose network is the paper's)"
            )

    def robustify_networks(self, settings: Any) -> tuple[nn.Module, nn.Module, list[Transform]]:
        """``(actor, critic, primers)`` of robustification; primers add the recurrent state."""
        raise self._unsupported("robustification")

    # -- policy-based Go-Explore (Algorithm 3) -----------------------------------------
    # ``config`` is the run's :class:`~torchrl_goexplore.policy_explore.PolicyExploreConfig`.
    def goal_cells(self, env_id: str) -> PackedCells:
        """The cells of policy-based Go-Explore on ``env_id``: one-hot goal encoding and
        grid neighbours (as
        :meth:`~torchrl_goexplore.tasks.montezuma.MontezumaCells.neighbours`)."""
        raise self._unsupported("policy-based Go-Explore")

    def end_on_death(self) -> bool:
        """Whether a policy-based episode ends at the first lost life (SI 19)."""
        return False

    def goal_defaults(self) -> dict[str, Any]:
        """The settings of a run on this task where they differ from the config's own
        defaults (the published Atari runs'): widths, patience, holds scaled to the task."""
        return {}

    def check_goal_settings(self, config: Any) -> None:
        """Refuses settings of ``config`` the task does not use (``ValueError`` naming the
        setting)."""

    def goal_env(self, config: Any) -> Callable[[], gym.Env]:
        """A picklable factory of the gymnasium env of a goal env: deterministic (the SIL
        actors replay the executed actions), with the observations the goal cells and the
        network read."""
        raise self._unsupported("policy-based Go-Explore")

    def goal_obs_transforms(self, config: Any) -> list[Transform]:
        """TorchRL transforms, per step, from the env's observations to the network's
        inputs; they come after the goal transforms, which read the cells' entry as the
        env wrote it."""
        return []

    def goal_stack_transforms(self, config: Any) -> list[Transform]:
        """TorchRL transforms over the steps of an episode (a frame stack), after
        :meth:`goal_obs_transforms`, on the batched goal env."""
        return []

    def goal_networks(self, config: Any) -> tuple[nn.Module, nn.Module, nn.Module]:
        """``(actor, critic, gru)``: the goal-conditioned actor (reading the goal encoding
        ``goal`` and the entropy temperature ``entropy_temperature``), its critic and the
        GRU whose ``make_tensordict_primer()`` adds the recurrent state to the env."""
        raise self._unsupported("policy-based Go-Explore")

    def goal_frames_per_step(self, config: Any) -> int:
        """The frames a step of a goal env counts (:attr:`frames_per_step`)."""
        return self.frames_per_step

    def goal_terminal_cell(self, config: Any) -> int | None:
        """The cell that the end-of-episode cell stands for as a goal, for a task whose
        episodes end in their success (the maze's goal cell) in the run of ``config``:
        ``evaluate --goal best`` then returns to the end-of-episode cell when it scores
        best. ``None``: the end-of-episode cell is no goal."""
        return None

    def goal_success_score(self) -> float | None:
        """The episode score that counts as a success (the evaluation's ``success_rate``);
        ``None``: the task has no success."""
        return None

    def goal_progress(self, config: Any, cells: PackedCells, archive: Any) -> dict[str, Any]:
        """Task-specific statistics of a policy archive (rooms, success): logged every
        iteration, shown by the progress bar and written to ``summary.json``."""
        return {}

    def draw_goal_cells(
        self, archive: Any, cells: PackedCells, config: Any, path: str | Path
    ) -> bool:
        """Draws a policy archive's cells to ``path``; ``False`` when nothing is drawn."""
        return False

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"
