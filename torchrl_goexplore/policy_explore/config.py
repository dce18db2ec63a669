"""PolicyExploreConfig: every setting of a policy-based Go-Explore run (Algorithm 3)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from torchrl_goexplore.collectors.workers import BACKENDS
from torchrl_goexplore.learning.config import PPOConfig, check_placement
from torchrl_goexplore.policy_explore.tasks import goal_task_names, run_task
from torchrl_goexplore.tasks import get_task

__all__ = ["PolicyExploreConfig", "PolicyExplorePPOConfig"]


@dataclass
class PolicyExplorePPOConfig(PPOConfig):
    """:class:`~torchrl_goexplore.learning.PPOConfig` with the published policy-based runs'
    values where they differ from robustification's (rate, discount, entropy)."""

    lr: float = 2.5e-4
    gamma: float | None = 0.99
    entropy_coeff: float = 1e-4
    sil_entropy_coef: float = 0.0


@dataclass
class PolicyExploreConfig:
    """Every setting of a run; the published runs' values where the 2-core budget allows.

    The paper's runs had 16 x 16 = 256 actors; the default here is 8 (``num_envs``), and
    one SIL actor (``num_sil_envs``; the paper: one per 16 envs). ``end_on_death`` ``None``
    is the game's rule (SI 19): Montezuma's Revenge ends at the first lost life, Pitfall
    does not. ``follow_trajectory=False`` returns to the final goal without sub-goals (SI
    3.9); ``ppo.sil_coef=0`` is the run without SIL (SI 3.8). ``ppo`` holds the PPO + SIL
    settings (:class:`PolicyExplorePPOConfig`: the published runs' values). ``workers`` > 0
    collects in that many workers (``backend``: local processes or Ray actors,
    ``ray_address`` the cluster to join), each stepping a share of the envs with a copy of
    the archive that loads the trainer's before every batch; ``0`` steps the envs in the
    trainer's process.
    ``device`` is where the learner (networks, loss, optimiser) lives; the envs stay on the
    CPU, and the collection policy runs on ``device`` in the trainer's process or on a CPU
    copy in the workers.

    ``plain_ppo`` is the control run: the same goal-conditioned network and PPO settings
    trained on the game reward alone. Each episode runs from the true start to the env's
    own end with one fixed goal input (the end-of-episode cell's encoding), which maps onto
    the parts as follows: :class:`~torchrl_goexplore.policy_explore.plain.FixedGoal`
    in place of the goal selection, the sub-goal rewards and the exploration phase (so
    ``follow_trajectory``, ``random_explore_prob``, ``final_reward``, ``sub_goal_reward``,
    both patiences and ``explore_horizon`` are not read), no SIL actors
    (``num_sil_envs`` must be 0; the SIL term then has no rows), no no-progress cut, and
    every step of the exploring envs trains PPO (none is exploring). The archive still
    grows from every step, so the run reports the cells it visits and its first success,
    and ``evaluate --goal best`` plays the policy from the true start with its goal.

    The defaults are the Atari runs'; :meth:`for_task` starts from the task's own
    (:meth:`Task.goal_defaults <torchrl_goexplore.tasks.Task.goal_defaults>`: a maze's
    narrower network and shorter patience). ``frame_stack``, ``grey``, ``frameskip`` and
    ``widths`` are the Atari network's and env's; a maze refuses them set away from their
    defaults (:meth:`Task.check_goal_settings
    <torchrl_goexplore.tasks.Task.check_goal_settings>`).

    Examples:
        >>> config = PolicyExploreConfig(cells="pitfall", env_id="ALE/Pitfall-v5")
        >>> config.validate()
        >>> config.resolved_end_on_death()
        False
        >>> maze = PolicyExploreConfig.for_task("maze", "PointMaze_UMaze-v3", num_envs=4)
        >>> maze.validate()
        >>> maze.hidden, maze.num_envs
        (256, 4)
        >>> plain = PolicyExploreConfig.for_task(
        ...     "maze", "PointMaze_UMaze-v3", plain_ppo=True, num_sil_envs=0)
        >>> plain.validate()
        >>> PolicyExploreConfig(num_envs=0).validate()
        Traceback (most recent call last):
        ...
        ValueError: num_envs must be >= 1, got 0
    """

    env_id: str = "ALE/MontezumaRevenge-v5"
    cells: str = "montezuma"
    num_envs: int = 8
    num_sil_envs: int = 1
    ppo: PPOConfig = field(default_factory=PolicyExplorePPOConfig)
    sticky_prob: float = 0.25
    end_on_death: bool | None = None
    window: int = 10
    sub_goal_reward: float = 1.0
    final_reward: float = 3.0
    return_patience: int = 1000
    explore_patience: int = 1000
    random_explore_prob: float = 0.5
    hold_mean: float = 20.0
    explore_horizon: int = 100
    follow_trajectory: bool = True
    hidden: int = 800
    widths: tuple[int, int, int] = (64, 128, 128)
    frame_stack: int = 4
    grey: bool = False
    frameskip: int = 4
    success_window: int = 1000
    checkpoint_every_s: float = 60.0
    collect_threads: int | None = 1
    workers: int = 0
    backend: str = "process"
    ray_address: str | None = None
    device: str = "cpu"
    plain_ppo: bool = False
    seed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def resolved_end_on_death(self) -> bool:
        """Whether episodes end at the first lost life (``end_on_death``, else the game's rule)."""
        if self.end_on_death is not None:
            return bool(self.end_on_death)
        return get_task(self.cells).end_on_death()

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def for_task(cls, cells: str, env_id: str, **values: Any) -> PolicyExploreConfig:
        """A config of task ``cells`` on ``env_id``: the task's defaults
        (:meth:`Task.goal_defaults <torchrl_goexplore.tasks.Task.goal_defaults>`), then
        ``values`` (a ``ppo`` entry is a whole :class:`PolicyExplorePPOConfig`).

        Raises:
            ValueError: ``cells`` is not a task of policy-based Go-Explore.
        """
        if cells not in goal_task_names():
            raise ValueError(f"cells must be one of {goal_task_names()}, got {cells!r}")
        return cls(cells=cells, env_id=env_id, **{**get_task(cells).goal_defaults(), **values})

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> PolicyExploreConfig:
        """A config from :meth:`to_dict` (tuples come back from lists)."""
        values = dict(values)
        values["widths"] = tuple(values.get("widths", cls.widths))
        ppo = values.pop("ppo", {})
        if not isinstance(ppo, PPOConfig):
            ppo = PolicyExplorePPOConfig.from_dict(ppo)
        return cls(ppo=ppo, **values)

    def validate(self) -> None:
        """Raises ``ValueError`` naming the first setting out of range and its allowed values."""
        task = run_task(self)
        try:
            task.check_env(self.env_id)
        except ValueError as err:
            raise ValueError(
                f"cells {self.cells!r} do not fit env_id {self.env_id!r}: {err}"
            ) from None
        task.check_goal_settings(self)
        self.ppo.validate()
        at_least = {
            "num_envs": 1,
            "num_sil_envs": 0,
            "window": 1,
            "return_patience": 0,
            "explore_patience": 0,
            "explore_horizon": 1,
            "hidden": 1,
            "frame_stack": 1,
            "frameskip": 1,
            "success_window": 1,
        }
        for name, low in at_least.items():
            if getattr(self, name) < low:
                raise ValueError(f"{name} must be >= {low}, got {getattr(self, name)}")
        if self.workers < 0:
            raise ValueError(
                f"workers must be >= 0 (0: in the trainer's process), got {self.workers}"
            )
        if self.plain_ppo and self.num_sil_envs:
            raise ValueError(
                f"num_sil_envs must be 0 with plain_ppo (plain PPO has no SIL actors), "
                f"got {self.num_sil_envs}"
            )
        envs = self.num_envs + (self.num_sil_envs if self.ppo.sil_coef > 0 else 0)
        if self.workers > envs:
            raise ValueError(
                f"workers must be <= {envs} (the envs and SIL actors), got {self.workers}"
            )
        check_placement(self.backend, BACKENDS, self.workers, self.ray_address, self.device)
        if self.ppo.minibatches > self.num_envs:
            raise ValueError(
                f"minibatches ({self.ppo.minibatches}) must be <= num_envs ({self.num_envs}): "
                "minibatches split the envs, keeping whole sequences"
            )
        for name in ("sticky_prob", "random_explore_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not self.hold_mean >= 1.0:
            raise ValueError(f"hold_mean must be >= 1 step, got {self.hold_mean}")
        if self.ppo.gamma is None:
            raise ValueError("gamma must be set (the published runs: 0.99), got None")
        if len(self.widths) != 3 or min(self.widths) < 1:
            raise ValueError(f"widths must be 3 filter counts >= 1, got {self.widths}")
        if self.checkpoint_every_s <= 0:
            raise ValueError(f"checkpoint_every_s must be > 0, got {self.checkpoint_every_s}")
