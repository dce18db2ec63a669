"""RobustifyConfig: every setting of a robustification run (Algorithm 2, SI 14-15)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from torchrl_goexplore.collectors.workers import BACKENDS
from torchrl_goexplore.learning.config import PPOConfig, check_placement
from torchrl_goexplore.robustify.tasks import RobustifyTask

__all__ = ["RobustifyConfig"]


@dataclass
class RobustifyConfig:
    """Every setting of a robustification run (the paper's values where it gives them).

    ``None`` entries take the task's defaults (:meth:`RobustifyTask.defaults`).
    ``curriculum=False`` is the plain-PPO control: every episode starts from the true start
    (the virtual demonstration) and there are no SIL actors. ``collect_threads`` is the
    torch thread count while collecting (``None``: whatever is set, which the optimisation
    uses): one thread is the fastest for the small per-step batches.
    ``workers`` > 0 collects in that many workers, each stepping a share of the
    envs (the learner stays in the driver; the workers get its weights after every
    update): with ``backend="process"`` TorchRL's ``MultiSyncCollector`` on this
    machine, with ``"ray"`` a :class:`~torchrl_goexplore.collectors.RolloutCollector` of
    Ray actors (``ray_address``: the cluster to join, ``None`` a local Ray), which receive
    the curriculum's start points with every batch request.
    ``device`` is where the learner (networks, loss, optimiser) lives; the envs stay on the
    CPU and the collector moves each step's data to the policy and back.
    ``ppo`` holds the PPO + SIL settings (:class:`~torchrl_goexplore.learning.PPOConfig`,
    the paper's robustification values by default; ``ppo.gamma=None`` takes the task's);
    its ``bootstrap_truncated=False`` (the published runs' choice) treats the curriculum's
    budget and lag cuts as terminal, ``True`` bootstraps them from their last state.

    Examples:
        >>> config = RobustifyConfig(num_envs=4, ppo=PPOConfig(lr=5e-4))
        >>> config.validate()
        >>> RobustifyConfig.from_dict(config.to_dict()).ppo.lr
        0.0005
    """

    num_envs: int = 8
    num_sil_envs: int = 1
    ppo: PPOConfig = field(default_factory=PPOConfig)
    sil_before: int = 10
    sil_after: int = 32
    warmup: int = 16
    lag_window: int | None = None
    extra_coef: float | None = None
    spread: int | None = None
    threshold: float = 0.1
    later_prob: float = 0.2
    check_every: int | None = None
    half_life: float | None = 20_000
    use_virtual: bool = True
    curriculum: bool = True
    sticky_prob: float | None = None
    noise_std: float | None = None
    noop_max: int | None = None
    reward_c: float | None = None
    reward_multiplier: float | None = None
    success_score: float | None = None
    env_workers: int = 0
    workers: int = 0
    backend: str = "process"
    ray_address: str | None = None
    collect_threads: int | None = 1
    device: str = "cpu"
    eval_every_frames: int | None = None
    eval_episodes: int = 10
    eval_max_steps: int | None = None
    eval_stop_score: float | None = None
    checkpoint_every_s: float = 60.0
    seed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def resolved(self, task: RobustifyTask) -> RobustifyConfig:
        """A copy with the task's defaults filled in (``ppo.gamma`` among them)."""
        values = self.to_dict()
        for key, value in task.defaults().items():
            for where in (values, values["ppo"]):
                if key in where and where[key] is None:
                    where[key] = value
        return RobustifyConfig.from_dict(values)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> RobustifyConfig:
        """The config of :meth:`to_dict` (``ppo`` a dict of :class:`PPOConfig` settings)."""
        values = dict(values)
        ppo = values.pop("ppo", {})
        return cls(ppo=ppo if isinstance(ppo, PPOConfig) else PPOConfig.from_dict(ppo), **values)

    def validate(self) -> None:
        if self.num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {self.num_envs}")
        self.ppo.validate()
        if self.num_sil_envs < 0:
            raise ValueError(f"num_sil_envs must be >= 0, got {self.num_sil_envs}")
        if self.ppo.minibatches > self.num_envs:
            raise ValueError(
                f"minibatches ({self.ppo.minibatches}) must be <= num_envs ({self.num_envs}): "
                "minibatches split the envs, keeping whole sequences"
            )
        if self.workers < 0:
            raise ValueError(f"workers must be >= 0, got {self.workers}")
        envs = self.num_envs + self.num_sil_envs
        if self.workers > envs:
            raise ValueError(
                f"workers must be <= {envs} (the training envs and SIL actors), got {self.workers}"
            )
        if self.workers and self.env_workers:
            raise ValueError(
                "workers and env_workers cannot both be set: collector workers step their own envs"
            )
        check_placement(self.backend, BACKENDS, self.workers, self.ray_address, self.device)
