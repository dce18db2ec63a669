"""PolicyExploreConfig: every setting of a policy-based Go-Explore run (Algorithm 3)."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import torch

from torchrl_goexplore.collectors.workers import BACKENDS
from torchrl_goexplore.envs.atari import is_atari
from torchrl_goexplore.policy_explore.atari import CELL_KINDS, make_cells

__all__ = ["PolicyExploreConfig"]


@dataclass
class PolicyExploreConfig:
    """Every setting of a run; the published runs' values where the 2-core budget allows.

    The paper's runs had 16 x 16 = 256 actors; the default here is 8 (``num_envs``), and
    one SIL actor (``num_sil_envs``; the paper: one per 16 envs). ``end_on_death`` ``None``
    is the game's rule (SI 19): Montezuma's Revenge ends at the first lost life, Pitfall
    does not. ``follow_trajectory=False`` returns to the final goal without sub-goals (SI
    3.9); ``sil_coef=0`` is the run without SIL (SI 3.8). ``workers`` > 0 collects in that
    many workers (``backend``: local processes or Ray actors, ``ray_address`` the cluster
    to join), each stepping a share of the envs with a copy of the archive that loads the
    trainer's before every batch; ``0`` steps the envs in the trainer's process.
    ``device`` is where the learner (networks, loss, optimiser) lives; the envs stay on the
    CPU, and the collection policy runs on ``device`` in the trainer's process or on a CPU
    copy in the workers.

    Examples:
        >>> config = PolicyExploreConfig(cells="pitfall", env_id="ALE/Pitfall-v5")
        >>> config.validate()
        >>> config.resolved_end_on_death()
        False
        >>> PolicyExploreConfig(num_envs=0).validate()
        Traceback (most recent call last):
        ...
        ValueError: num_envs must be >= 1, got 0
    """

    env_id: str = "ALE/MontezumaRevenge-v5"
    cells: str = "montezuma"
    num_envs: int = 8
    num_sil_envs: int = 1
    rollout_len: int = 128
    epochs: int = 4
    minibatches: int = 1
    lr: float = 2.5e-4
    adam_eps: float = 1e-6
    gamma: float = 0.99
    lmbda: float = 0.95
    bootstrap_truncated: bool = False
    clip_epsilon: float = 0.1
    clip_value: float = 0.1
    entropy_coeff: float = 1e-4
    critic_coeff: float = 0.5
    l2_coeff: float = 1e-7
    max_grad_norm: float | None = 0.5
    sil_coef: float = 0.1
    sil_value_coef: float = 0.01
    sil_entropy_coef: float = 0.0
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
    checkpoint_every_s: float = 300.0
    collect_threads: int | None = 1
    workers: int = 0
    backend: str = "process"
    ray_address: str | None = None
    device: str = "cpu"
    seed: int = 0
    extra: dict[str, Any] = field(default_factory=dict)

    def resolved_end_on_death(self) -> bool:
        """Whether episodes end at the first lost life (``end_on_death``, else the game's rule)."""
        if self.end_on_death is not None:
            return bool(self.end_on_death)
        return self.cells == "montezuma"

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> PolicyExploreConfig:
        """A config from :meth:`to_dict` (tuples come back from lists)."""
        values = dict(values)
        values["widths"] = tuple(values.get("widths", cls.widths))
        return cls(**values)

    def validate(self) -> None:
        """Raises ``ValueError`` naming the first setting out of range and its allowed values."""
        if not is_atari(self.env_id):
            raise ValueError(f"env_id must be an ALE game (ALE/...-v5), got {self.env_id!r}")
        if self.cells not in CELL_KINDS:
            raise ValueError(f"cells must be one of {CELL_KINDS}, got {self.cells!r}")
        try:
            make_cells(self.cells, self.env_id)
        except ValueError as err:
            raise ValueError(
                f"cells {self.cells!r} do not fit env_id {self.env_id!r}: {err}"
            ) from None
        at_least = {
            "num_envs": 1,
            "rollout_len": 1,
            "epochs": 1,
            "minibatches": 1,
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
        envs = self.num_envs + (self.num_sil_envs if self.sil_coef > 0 else 0)
        if self.workers > envs:
            raise ValueError(
                f"workers must be <= {envs} (the envs and SIL actors), got {self.workers}"
            )
        if self.backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {self.backend!r}")
        if self.backend == "ray" and self.workers < 1:
            raise ValueError("backend 'ray' needs workers >= 1 (the actors)")
        if self.ray_address is not None and self.backend != "ray":
            raise ValueError("ray_address needs backend 'ray'")
        try:
            torch.device(self.device)
        except (RuntimeError, TypeError):
            raise ValueError(
                f"device must name a torch device ('cpu', 'cuda', 'cuda:1', ...), got "
                f"{self.device!r}"
            ) from None
        if self.minibatches > self.num_envs:
            raise ValueError(
                f"minibatches ({self.minibatches}) must be <= num_envs ({self.num_envs}): "
                "minibatches split the envs, keeping whole sequences"
            )
        for name in ("sticky_prob", "random_explore_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        if not self.hold_mean >= 1.0:
            raise ValueError(f"hold_mean must be >= 1 step, got {self.hold_mean}")
        for name in ("lr", "gamma"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if not 0.0 <= self.lmbda <= 1.0 or not self.gamma <= 1.0:
            raise ValueError(f"gamma and lmbda must be in (0, 1], got {self.gamma}, {self.lmbda}")
        if self.sil_coef < 0:
            raise ValueError(f"sil_coef must be >= 0, got {self.sil_coef}")
        if len(self.widths) != 3 or min(self.widths) < 1:
            raise ValueError(f"widths must be 3 filter counts >= 1, got {self.widths}")
        if self.checkpoint_every_s <= 0:
            raise ValueError(f"checkpoint_every_s must be > 0, got {self.checkpoint_every_s}")
