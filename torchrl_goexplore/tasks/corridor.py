"""The code corridor: a sparse-reward toy that all of exploration, demonstrations and
robustification run on in seconds (the CI's end-to-end checks).

:class:`~torchrl_goexplore.envs.toy.CodeCorridorEnv` rewards one exact action sequence;
exploration with restore finds it with the position as the cell
(:class:`~torchrl_goexplore.envs.toy.CorridorCells`), its best finished episode is the
demonstration, and robustification learns it with a small MLP policy.
"""

from __future__ import annotations

import functools
from typing import Any, ClassVar

import gymnasium as gym
from torch import nn
from torchrl.envs import Transform

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.data.extract import ArchiveTrajectory, extract_atari_demo
from torchrl_goexplore.envs.toy import CodeCorridorEnv, CorridorCells
from torchrl_goexplore.tasks.base import Task, TaskError

__all__ = ["CorridorTask"]


class CorridorTask(Task):
    """The code corridor (env id ``"corridor"``); its settings are the ``corridor`` entry
    of a run's configuration (``CodeCorridorEnv``'s arguments), which
    :class:`~torchrl_goexplore.robustify.RobustifyTask` keeps.

    Examples:
        >>> task = CorridorTask()
        >>> env = task.explore_env({"corridor": {"length": 3}})()
        >>> env.length, task.explore_cells({}).fields
        (3, ('position',))
    """

    name: ClassVar[str] = "corridor"
    description: ClassVar[str] = "the code corridor toy (CodeCorridorEnv, env id corridor)"
    systems: ClassVar[tuple[str, ...]] = ("explore", "robustify")
    cells_per_iteration: ClassVar[int] = 8
    steps: ClassVar[int] = 20
    demo_gamma: ClassVar[float] = 0.99
    snapshot_every: ClassVar[int] = 1

    def check_env(self, env_id: str) -> None:
        if env_id != "corridor":
            raise TaskError(f"task {self.name!r} needs env id 'corridor', got {env_id!r}")

    def explore_env(self, config: dict[str, Any]) -> functools.partial[CodeCorridorEnv]:
        return functools.partial(CodeCorridorEnv, **config.get("corridor", {}))

    def explore_cells(self, config: dict[str, Any]) -> CorridorCells:
        return CorridorCells()

    def extract_demos(self, archive: Archive, count: int, source: str) -> list[ArchiveTrajectory]:
        return [extract_atari_demo(archive, source=source)]

    def robustify_env(self, settings: Any, evaluation: bool = False) -> gym.Env:
        return CodeCorridorEnv(**settings.corridor)

    def obs_transforms(self, settings: Any) -> list[Transform]:
        return []

    def robustify_defaults(self) -> dict[str, Any]:
        return dict(
            gamma=0.99, lag_window=10, extra_coef=3.0, spread=3, sticky_prob=0.25,
            noise_std=0.0, noop_max=0, reward_c=None, success_score=1.0,
        )  # fmt: skip

    def robustify_networks(self, settings: Any) -> tuple[nn.Module, nn.Module, list[Transform]]:
        from torchrl_goexplore.modules.policies import make_mlp_actor_critic

        env = self.robustify_env(settings)
        try:
            actor, critic = make_mlp_actor_critic(
                env.observation_space.shape[0], int(env.action_space.n), settings.hidden or 64
            )
        finally:
            env.close()
        return actor, critic, []
