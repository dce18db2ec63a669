"""One env of a robustification run as a TransformedEnv: training, SIL actor or evaluation.

A training or SIL env (:func:`make_train_env`) is the task's gymnasium env with
:class:`~torchrl_goexplore.envs.StateRestoreTransform` (restores the demonstrations'
snapshots and replays below the other transforms),
:class:`~torchrl_goexplore.envs.actions.StochasticActions` (sticky actions / noise on
policy steps), :class:`~torchrl_goexplore.robustify.transforms.BackwardStartTransform`
(starts from the demonstrations, warm-up replay, budget, lag test),
:class:`~torchrl_goexplore.robustify.transforms.NoopStart`, and :func:`shared_transforms`
(the task's observation transforms, an episode score, the reward scaling of SI 15.2 and the
recurrent-state primers). :mod:`~torchrl_goexplore.robustify.envs` batches them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.envs import (
    Compose,
    GymWrapper,
    InitTracker,
    RewardScaling,
    RewardSum,
    Transform,
    TransformedEnv,
)

from torchrl_goexplore.envs.actions import StochasticActions
from torchrl_goexplore.envs.restore import StateRestoreTransform
from torchrl_goexplore.robustify.config import RobustifyConfig
from torchrl_goexplore.robustify.episodes import start_settings
from torchrl_goexplore.robustify.tasks import RobustifyTask
from torchrl_goexplore.robustify.transforms import BackwardStartTransform, NoopStart
from torchrl_goexplore.seeds import stream_seed


@dataclass(eq=False)  # hashed by identity: SerialEnv puts its factories in a set
class _EnvFactory:
    """Picklable builder of one training / SIL env (for ``ParallelEnv`` workers), without
    the shared pipeline (:func:`shared_transforms`) that runs once on the batched env.
    ``demos`` are the workers' copies (:func:`~torchrl_goexplore.robustify.transforms.
    worker_demos`): a worker receives only the entries it reads."""

    task: RobustifyTask
    demos: list[Any]
    start_points: torch.Tensor
    virtual_prob: torch.Tensor
    config: RobustifyConfig
    role: str
    seed: int

    def __call__(self) -> TransformedEnv:
        return make_train_env(
            self.task,
            self.demos,
            self.start_points,
            self.virtual_prob,
            self.config,
            role=self.role,
            seed=self.seed,
            pipeline=False,
        )


def shared_transforms(
    task: RobustifyTask, config: RobustifyConfig | None = None, training: bool = True
) -> list[Transform]:
    """The transforms that act on every env alike: observation pipeline, ``is_init``,
    the episode score, the training reward scale and the recurrent-state primers.

    They hold no per-env state beyond what partial resets handle, so the trainer and the
    evaluation run them once on the batched env rather than in each of its envs (fewer
    transform calls per step).
    """
    _, _, primers = task.make_networks()
    transforms: list[Transform] = [*task.obs_transforms(), InitTracker()]
    if training:
        transforms.append(RewardSum(in_keys=["reward"], out_keys=["episode_score"]))
        multiplier = config.reward_multiplier if config is not None else None
        if multiplier and multiplier != 1.0:
            transforms.append(RewardScaling(loc=0.0, scale=multiplier))
    return transforms + primers


def make_train_env(
    task: RobustifyTask,
    demos: list[TensorDictBase],
    start_points: torch.Tensor,
    virtual_prob: torch.Tensor,
    config: RobustifyConfig,
    *,
    role: str = "train",
    seed: int = 0,
    pipeline: bool = True,
) -> TransformedEnv:
    """One training (``role="train"``) or SIL (``role="sil"``) env of the trainer.

    ``pipeline=False`` leaves out :func:`shared_transforms` (for envs that a batched env
    wrapped in those transforms holds).
    """
    base = GymWrapper(task.gym_env(), categorical_action_encoding=True)
    transforms = [
        StateRestoreTransform(),
        StochasticActions(config.sticky_prob or 0.0, config.noise_std or 0.0, seed=seed),
        BackwardStartTransform(
            demos,
            start_points,
            virtual_prob,
            role=role,
            seed=stream_seed(seed, "choices"),
            **start_settings(config),
        ),
    ]
    if config.noop_max:
        transforms.append(NoopStart(config.noop_max, seed=stream_seed(seed, "noops")))
    if pipeline:
        transforms += shared_transforms(task, config)
    return TransformedEnv(base, Compose(*transforms))


def make_eval_env(
    task: RobustifyTask, config: RobustifyConfig, seed: int = 0, pipeline: bool = True
) -> TransformedEnv:
    """One evaluation env: true start, the task's stochasticity, raw (unscaled) rewards.

    ``pipeline=False`` leaves out :func:`shared_transforms` (see :func:`make_train_env`).
    """
    base = GymWrapper(task.gym_env(evaluation=True), categorical_action_encoding=True)
    transforms: list[Any] = [StateRestoreTransform()] if config.noop_max else []
    if not task.spec.evaluation_sticky_in_env():  # ALE applies its own sticky actions
        transforms.append(
            StochasticActions(config.sticky_prob or 0.0, config.noise_std or 0.0, seed=seed)
        )
    if config.noop_max:
        transforms.append(NoopStart(config.noop_max, seed=stream_seed(seed, "evaluation_noops")))
    if pipeline:
        transforms += shared_transforms(task, training=False)
    env = TransformedEnv(base, Compose(*transforms))
    env.set_seed(seed)
    return env


def num_sil_envs(config: RobustifyConfig) -> int:
    """The SIL actors a run has: none without the SIL loss or in the plain-PPO control."""
    return config.num_sil_envs if config.ppo.sil_coef > 0 and config.curriculum else 0


__all__ = ["make_eval_env", "make_train_env", "num_sil_envs", "shared_transforms"]
