"""The envs of a robustification run in one batched env: training envs and SIL actors.

One batched env holds ``num_envs`` training envs and ``num_sil_envs`` SIL actors: a
:class:`~torchrl_goexplore.robustify.batched.RobustifyBatchedEnv` in the driver's process
(the fast path), or, in ``ParallelEnv`` workers or as the reference stack, a
``SerialEnv`` / ``ParallelEnv`` of the envs of
:func:`~torchrl_goexplore.robustify.single_env.make_train_env`, in
:func:`~torchrl_goexplore.robustify.single_env.shared_transforms`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import torch
from tensordict import TensorDictBase
from torchrl.envs import (
    Compose,
    ParallelEnv,
    SerialEnv,
    TransformedEnv,
)

from torchrl_goexplore.robustify.batched import RobustifyBatchedEnv
from torchrl_goexplore.robustify.config import RobustifyConfig
from torchrl_goexplore.robustify.single_env import (
    _EnvFactory,
    num_sil_envs,
    shared_transforms,
)
from torchrl_goexplore.robustify.tasks import RobustifyTask
from torchrl_goexplore.robustify.transforms import worker_demos
from torchrl_goexplore.seeds import worker_seed

__all__ = ["STACKS", "make_robustify_env", "worker_env_factories"]


@dataclass(eq=False)
class _BatchedEnvFactory:
    """Picklable builder of one collector worker's env: a
    :class:`~torchrl_goexplore.robustify.batched.RobustifyBatchedEnv` of some of the run's
    envs (``roles``, ``seeds``) in :func:`shared_transforms`."""

    task: RobustifyTask
    demos: list[Any]
    start_points: torch.Tensor
    virtual_prob: torch.Tensor
    config: RobustifyConfig
    roles: list[str]
    seeds: list[int]

    def __call__(self) -> TransformedEnv:
        env = RobustifyBatchedEnv(
            self.task,
            self.demos,
            self.start_points,
            self.virtual_prob,
            self.config,
            self.roles,
            self.seeds,
        )
        return TransformedEnv(env, Compose(*shared_transforms(self.task, self.config)))


#: The ways :func:`make_robustify_env` can hold the envs.
STACKS = ("batched", "serial", "parallel")


def _roles_and_seeds(config: RobustifyConfig) -> tuple[list[str], list[int]]:
    roles = ["train"] * config.num_envs + ["sil"] * num_sil_envs(config)
    return roles, [worker_seed(config.seed, i) for i in range(len(roles))]


def worker_env_factories(
    task: RobustifyTask,
    demos: list[TensorDictBase],
    start_points: torch.Tensor,
    virtual_prob: torch.Tensor,
    config: RobustifyConfig,
    workers: int,
) -> tuple[list[_BatchedEnvFactory], torch.Tensor]:
    """The envs of :func:`make_robustify_env` split over ``workers`` collector processes.

    Each worker gets a share of the training envs and of the SIL actors, with the seeds
    they have in the one-process stack. Returns the picklable factories (their
    ``roles`` give each worker's batch size) and the order that brings the rows of the
    workers' batches, concatenated, back to that stack's order (training envs, then SIL
    actors). Give the workers memory-mapped ``start_points`` / ``virtual_prob``.

    Examples:
        >>> from tensordict import TensorDict
        >>> task = RobustifyTask("corridor", "corridor")
        >>> config = RobustifyConfig(num_envs=3, num_sil_envs=1).resolved(task)
        >>> demo = TensorDict({"action": torch.zeros(4, dtype=torch.long),
        ...     "score": torch.zeros(4, 1), "returns": torch.zeros(4, 1)}, [4])
        >>> fns, order = worker_env_factories(
        ...     task, [demo], torch.tensor([3]), torch.tensor([0.0]), config, workers=2)
        >>> [f.roles for f in fns], order.tolist()
        ([['train', 'train', 'sil'], ['train']], [0, 3, 1, 2])
    """
    roles, seeds = _roles_and_seeds(config)
    if not 1 <= workers <= len(roles):
        raise ValueError(f"workers must be in 1..{len(roles)} (the envs), got {workers}")
    lean = worker_demos(demos)
    train = [i for i, r in enumerate(roles) if r == "train"]
    sil = [i for i, r in enumerate(roles) if r == "sil"]
    shares = [train[w::workers] + sil[w::workers] for w in range(workers)]
    fns = [
        _BatchedEnvFactory(
            task,
            lean,
            start_points,
            virtual_prob,
            config,
            [roles[i] for i in share],
            [seeds[i] for i in share],
        )
        for share in shares
        if share
    ]
    placed = torch.tensor([i for share in shares for i in share])
    return fns, torch.argsort(placed)


def make_robustify_env(
    task: RobustifyTask,
    demos: list[TensorDictBase],
    start_points: torch.Tensor,
    virtual_prob: torch.Tensor,
    config: RobustifyConfig,
    *,
    stack: str | None = None,
) -> TransformedEnv:
    """The batched env of a robustification run: ``config.num_envs`` training envs then
    :func:`num_sil_envs` SIL actors, wrapped in :func:`shared_transforms`.

    ``stack`` says how the envs are held: ``"batched"`` (one
    :class:`~torchrl_goexplore.robustify.batched.RobustifyBatchedEnv`, the default without
    ``config.env_workers``), ``"serial"`` (a ``SerialEnv`` of :func:`make_train_env` envs:
    the same outputs, more Python per step) or ``"parallel"`` (a ``ParallelEnv`` of those
    in ``config.env_workers`` processes, the default with ``config.env_workers``).

    The envs start episodes from ``start_points`` / ``virtual_prob`` (the curriculum's, read
    at every reset: give memory-mapped tensors to worker processes) and receive only the
    demonstration entries they read (:func:`~torchrl_goexplore.robustify.transforms.
    worker_demos`). ``config`` must hold the task's defaults (:meth:`RobustifyConfig.
    resolved`).

    Examples:
        >>> import numpy as np
        >>> from torchrl_goexplore.data import ArchiveTrajectory, replay_demonstration
        >>> task = RobustifyTask("corridor", "corridor", corridor={"length": 4})
        >>> code = task.gym_env().code.copy()
        >>> demo = replay_demonstration(
        ...     task.gym_env, ArchiveTrajectory(code, np.array([0, 0, 0, 1.0]), 1.0),
        ...     snapshot_every=1)
        >>> config = RobustifyConfig(num_envs=2, num_sil_envs=1).resolved(task)
        >>> env = make_robustify_env(task, [demo], torch.tensor([3]), torch.tensor([0.0]), config)
        >>> env.batch_size, env.reset()["sil_mask"].tolist()
        (torch.Size([3]), [False, False, True])
        >>> env.close()
    """
    if stack is None:
        stack = "parallel" if config.env_workers > 0 else "batched"
    if stack not in STACKS:
        raise ValueError(f"stack must be one of {STACKS}, got {stack!r}")
    roles, seeds = _roles_and_seeds(config)
    lean = worker_demos(demos)
    if stack == "batched":
        batched = RobustifyBatchedEnv(task, lean, start_points, virtual_prob, config, roles, seeds)
    else:
        fns = [
            _EnvFactory(task, lean, start_points, virtual_prob, config, role, seed)
            for role, seed in zip(roles, seeds, strict=True)
        ]
        if stack == "parallel":
            batched = ParallelEnv(len(fns), fns, num_threads=1)
        else:
            batched = SerialEnv(len(fns), fns)
    return TransformedEnv(batched, Compose(*shared_transforms(task, config)))
