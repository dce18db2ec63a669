"""RobustifyConfig: every setting of a robustification run (Algorithm 2, SI 14-15)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import torch

from torchrl_goexplore.collectors.workers import BACKENDS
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
    ``collect_workers`` > 0 collects in that many workers, each stepping a share of the
    envs (the learner stays in the driver; the workers get its weights after every
    update): with ``collect_backend="process"`` TorchRL's ``MultiSyncCollector`` on this
    machine, with ``"ray"`` a :class:`~torchrl_goexplore.collectors.RolloutCollector` of
    Ray actors (``ray_address``: the cluster to join, ``None`` a local Ray), which receive
    the curriculum's start points with every batch request.
    ``device`` is where the learner (networks, loss, optimiser) lives; the envs stay on the
    CPU and the collector moves each step's data to the policy and back.
    ``bootstrap_truncated`` is :class:`~torchrl_goexplore.objectives.PPOSILLoss`'s option:
    ``False`` (the published runs' choice) treats the curriculum's budget and lag cuts as
    terminal, ``True`` bootstraps them from their last state.
    """

    num_envs: int = 8
    num_sil_envs: int = 1
    rollout_len: int = 128
    epochs: int = 4
    minibatches: int = 1
    gamma: float | None = None
    lmbda: float = 0.95
    bootstrap_truncated: bool = False
    clip_epsilon: float = 0.1
    clip_value: float = 0.1
    lr: float = 1e-4
    adam_eps: float = 1e-6
    entropy_coeff: float = 1e-5
    critic_coeff: float = 0.5
    l2_coeff: float = 1e-7
    max_grad_norm: float | None = 0.5
    sil_coef: float = 0.1
    sil_value_coef: float = 0.01
    sil_entropy_coef: float = 1e-5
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
    collect_workers: int = 0
    collect_backend: str = "process"
    ray_address: str | None = None
    collect_threads: int | None = 1
    device: str = "cpu"
    eval_every_frames: int | None = None
    eval_episodes: int = 10
    eval_max_steps: int | None = None
    eval_stop_score: float | None = None
    checkpoint_every_s: float = 300.0
    seed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def resolved(self, task: RobustifyTask) -> RobustifyConfig:
        """A copy with the task's defaults filled in."""
        values = asdict(self)
        for key, value in task.defaults().items():
            if key in values and values[key] is None:
                values[key] = value
        return RobustifyConfig(**values)

    def validate(self) -> None:
        for name in ("num_envs", "rollout_len", "epochs", "minibatches"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if self.num_sil_envs < 0:
            raise ValueError(f"num_sil_envs must be >= 0, got {self.num_sil_envs}")
        if self.minibatches > self.num_envs:
            raise ValueError(
                f"minibatches ({self.minibatches}) must be <= num_envs ({self.num_envs}): "
                "minibatches split the envs, keeping whole sequences"
            )
        if self.collect_workers < 0:
            raise ValueError(f"collect_workers must be >= 0, got {self.collect_workers}")
        if self.collect_backend not in BACKENDS:
            raise ValueError(
                f"collect_backend must be one of {BACKENDS}, got {self.collect_backend!r}"
            )
        if self.collect_backend == "ray" and self.collect_workers < 1:
            raise ValueError("collect_backend='ray' needs collect_workers >= 1 (the actors)")
        if self.ray_address is not None and self.collect_backend != "ray":
            raise ValueError("ray_address needs collect_backend='ray'")
        if self.collect_workers and self.env_workers:
            raise ValueError(
                "collect_workers and env_workers cannot both be set: collector workers "
                "step their own envs"
            )
        if self.lr <= 0:
            raise ValueError(f"lr must be > 0, got {self.lr}")
        try:
            torch.device(self.device)
        except (RuntimeError, TypeError):
            raise ValueError(
                f"device must name a torch device ('cpu', 'cuda', 'cuda:1', ...), got "
                f"{self.device!r}"
            ) from None
