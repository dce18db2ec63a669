"""PPOConfig: the PPO + SIL settings both learning systems share (SI equation 1, 8-10).

Robustification (:class:`~torchrl_goexplore.robustify.RobustifyConfig`) and policy-based
Go-Explore (:class:`~torchrl_goexplore.policy_explore.PolicyExploreConfig`) nest one
``PPOConfig`` as their ``ppo`` entry; :func:`~torchrl_goexplore.learning.make_loss` and
:func:`~torchrl_goexplore.learning.ppo_sil_update` read it. A new coefficient of the loss is
a field here and its use in ``make_loss``; the command lines add an option for every field
(:func:`add_ppo_arguments`).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from typing import Any

import torch

from torchrl_goexplore.options import count, discount, non_negative, positive, unit_interval

__all__ = [
    "PPOConfig",
    "add_ppo_arguments",
    "check_placement",
    "merge_settings",
    "ppo_overrides",
]


@dataclass
class PPOConfig:
    """The PPO + SIL settings of a learner (the robustification runs' values by default).

    ``gamma=None`` takes the task's discount (robustification resolves it from the task:
    0.999 on Atari, 0.99 on Fetch). ``bootstrap_truncated`` is
    :class:`~torchrl_goexplore.objectives.PPOSILLoss`'s option: ``False`` (the published
    runs) treats truncated episodes as terminal. ``vectorized_gae`` computes GAE with
    TorchRL's vectorized recursion (as TorchRL's sota PPO scripts do: 1.2 ms instead of
    14.7 ms on one row of 2,048 steps here, 0.5 instead of 1.4 on 18 rows of 128), whose
    advantages differ from the step-by-step loop's in the last float digits (up to 1e-5);
    off by default, so that results stay bit-identical to the runs documented.

    Examples:
        >>> PPOConfig(lr=2.5e-4).validate()
        >>> PPOConfig(epochs=0).validate()
        Traceback (most recent call last):
        ...
        ValueError: epochs must be >= 1, got 0
        >>> PPOConfig.from_dict(PPOConfig(gamma=0.99).to_dict()).gamma
        0.99
    """

    rollout_len: int = 128
    epochs: int = 4
    minibatches: int = 1
    lr: float = 1e-4
    adam_eps: float = 1e-6
    gamma: float | None = None
    lmbda: float = 0.95
    bootstrap_truncated: bool = False
    vectorized_gae: bool = False
    clip_epsilon: float = 0.1
    clip_value: float = 0.1
    entropy_coeff: float = 1e-5
    critic_coeff: float = 0.5
    l2_coeff: float = 1e-7
    max_grad_norm: float | None = 0.5
    sil_coef: float = 0.1
    sil_value_coef: float = 0.01
    sil_entropy_coef: float = 1e-5

    def validate(self) -> None:
        """Raises ``ValueError`` naming the first setting out of range and what it allows."""
        for name in ("rollout_len", "epochs", "minibatches"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("lr", "adam_eps"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        if self.gamma is not None and not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma must be in (0, 1], got {self.gamma}")
        if not 0.0 <= self.lmbda <= 1.0:
            raise ValueError(f"lmbda must be in [0, 1], got {self.lmbda}")
        for name in (
            "clip_epsilon",
            "clip_value",
            "entropy_coeff",
            "critic_coeff",
            "l2_coeff",
            "sil_coef",
            "sil_value_coef",
            "sil_entropy_coef",
        ):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.max_grad_norm is not None and not self.max_grad_norm > 0:
            raise ValueError(f"max_grad_norm must be > 0 or None, got {self.max_grad_norm}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> PPOConfig:
        """The config of :meth:`to_dict`.

        Raises:
            ValueError: an entry that is not a setting (naming it and the known ones).
        """
        known = {f.name for f in fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise ValueError(
                f"unknown PPO settings {sorted(unknown)}; the settings are {sorted(known)}"
            )
        return cls(**values)


def check_placement(
    backend: str, backends: tuple[str, ...], workers: int, ray_address: str | None, device: str
) -> None:
    """Checks where a learning system runs: its workers' backend (one of ``backends``), the
    Ray address and the learner's device (both systems' configs call it).

    Raises:
        ValueError: an unknown backend, ``"ray"`` without workers, a Ray address without
            ``"ray"``, or a string that names no torch device.

    Examples:
        >>> check_placement("ray", ("process", "ray"), 0, None, "cpu")
        Traceback (most recent call last):
        ...
        ValueError: backend 'ray' needs workers >= 1 (the actors)
    """
    if backend not in backends:
        raise ValueError(f"backend must be one of {backends}, got {backend!r}")
    if backend == "ray" and workers < 1:
        raise ValueError("backend 'ray' needs workers >= 1 (the actors)")
    if ray_address is not None and backend != "ray":
        raise ValueError("ray_address needs backend 'ray'")
    try:
        torch.device(device)
    except (RuntimeError, TypeError):
        raise ValueError(
            f"device must name a torch device ('cpu', 'cuda', 'cuda:1', ...), got {device!r}"
        ) from None


def merge_settings(stored: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``stored`` with ``overrides`` on top; a nested dict (``"ppo"``) is merged entry by
    entry, so ``{"ppo": {"lr": 1e-3}}`` changes the rate and keeps the other settings.

    Examples:
        >>> merge_settings({"seed": 0, "ppo": {"lr": 1.0, "epochs": 4}}, {"ppo": {"lr": 2.0}})
        {'seed': 0, 'ppo': {'lr': 2.0, 'epochs': 4}}
    """
    merged = dict(stored)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


# The options of the command lines: (field, flag, type, help). Fields left out here are set
# by each command from its own flags (``--entropy``, ``--no-sil``) or stay at the default.
_OPTIONS: tuple[tuple[str, str, Callable[[str], Any], str], ...] = (
    ("rollout_len", "--rollout-len", count, "T of PPO"),
    ("epochs", "--epochs", count, "PPO epochs per batch"),
    (
        "minibatches",
        "--minibatches",
        count,
        "PPO minibatches per epoch (split over the training envs, <= --num-envs)",
    ),
    ("lr", "--lr", positive, "learning rate (on --resume: a new rate)"),
    ("adam_eps", "--adam-eps", positive, "Adam's epsilon"),
    ("gamma", "--gamma", discount, "discount"),
    ("lmbda", "--lmbda", unit_interval, "GAE lambda"),
    ("clip_epsilon", "--clip-epsilon", non_negative, "PPO's ratio clip"),
    ("clip_value", "--clip-value", non_negative, "PPO's value clip"),
    ("entropy_coeff", "--entropy", non_negative, "entropy coefficient"),
    ("critic_coeff", "--critic-coeff", non_negative, "value loss coefficient"),
    ("l2_coeff", "--l2-coeff", non_negative, "L2 weight penalty"),
    ("max_grad_norm", "--max-grad-norm", positive, "gradient norm clip"),
    ("sil_coef", "--sil-coef", non_negative, "SIL loss weight (0: no SIL)"),
    ("sil_value_coef", "--sil-value-coef", non_negative, "SIL value loss weight"),
    ("sil_entropy_coef", "--sil-entropy-coef", non_negative, "SIL entropy coefficient"),
)


def add_ppo_arguments(parser: argparse.ArgumentParser, defaults: PPOConfig) -> None:
    """Adds an option for every PPO setting (default ``None``: the command's preset, else
    ``defaults``), ``--bootstrap-truncated`` / ``--no-bootstrap-truncated`` and
    ``--vectorized-gae`` / ``--no-vectorized-gae``.

    Examples:
        >>> parser = argparse.ArgumentParser()
        >>> add_ppo_arguments(parser, PPOConfig())
        >>> ppo_overrides(parser.parse_args(["--lr", "3e-4", "--epochs", "2"]))
        {'epochs': 2, 'lr': 0.0003}
    """
    group = parser.add_argument_group("PPO + SIL")
    for name, flag, kind, text in _OPTIONS:
        default = getattr(defaults, name)
        shown = "the task's" if default is None else default
        group.add_argument(flag, dest=name, type=kind, default=None, help=f"{text} ({shown})")
    group.add_argument(
        "--bootstrap-truncated",
        dest="bootstrap_truncated",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="bootstrap the value of truncated episodes' last states (off in the published "
        f"runs; default {defaults.bootstrap_truncated})",
    )
    group.add_argument(
        "--vectorized-gae",
        dest="vectorized_gae",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="GAE by TorchRL's vectorized recursion (faster on long rollouts; floats differ "
        f"in the last digits; default {defaults.vectorized_gae})",
    )


def ppo_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The PPO settings given on the command line (those not given are left out)."""
    names = [name for name, *_ in _OPTIONS] + ["bootstrap_truncated", "vectorized_gae"]
    return {n: getattr(args, n) for n in names if getattr(args, n, None) is not None}
