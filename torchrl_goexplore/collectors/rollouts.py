"""RolloutCollector: TorchRL collectors in worker processes or Ray actors, in lock step.

A learner that trains on every batch (PPO, robustification) wants each batch collected with
its latest weights, from envs that may read some of the learner's state at every reset (the
backward curriculum's start points). :class:`RolloutCollector` keeps one TorchRL
``Collector`` per worker, each over an env of its own, and for every batch sends each worker
the weights (when they changed) and the current values of the ``shared`` tensors, then
concatenates the workers' batches along the env dimension. The workers run on this
machine's processes or on Ray actors (``pip install torchrl-goexplore[ray]``), anywhere in a
Ray cluster: nothing travels through shared memory or files.

TorchRL's ``MultiSyncCollector`` does the same for processes on one machine when the envs
read no driver state, or read it through memory-mapped files.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Sequence
from typing import Any, Protocol, runtime_checkable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.collectors import BaseCollector, Collector
from torchrl.envs import EnvBase

from torchrl_goexplore.collectors.workers import (
    BACKENDS,
    WorkerGroup,
    policy_weights,
)
from torchrl_goexplore.seeds import worker_seed

__all__ = ["RolloutCollector", "RolloutKernel", "Shared"]


@runtime_checkable
class Stateful(Protocol):
    """An object whose state a worker's copy loads (a goal archive)."""

    def state_dict(self) -> Any: ...

    def load_state_dict(self, state: Any) -> None: ...


#: What the driver shares with the workers' envs: a tensor, or an object with a state.
Shared = torch.Tensor | Stateful


def _current(value: Shared) -> Any:
    """What travels to the workers: a copy of a tensor, or an object's state."""
    if isinstance(value, torch.Tensor):
        return value.detach().cpu().clone()
    return value.state_dict()


class RolloutKernel:
    """A TorchRL ``Collector`` over one env, in a worker (built there from its arguments).

    Args:
        env_fn: builds the worker's env.
        policy: the collection policy (the worker's copy).
        frames_per_batch: env steps per batch (the env's batch size times the rollout length).
        shared: tensors, or objects with ``state_dict()`` / ``load_state_dict()`` (an
            archive), that ``env_fn`` also holds: :meth:`next` loads the driver's current
            values into them before collecting.
        seed: seeds torch in the worker (the policy's sampling) and the env.

    Examples:
        >>> from torchrl.envs import GymEnv
        >>> from torchrl.envs.utils import RandomPolicy
        >>> env_fn = lambda: GymEnv("CartPole-v1")
        >>> kernel = RolloutKernel(env_fn, RandomPolicy(env_fn().action_spec), 16)
        >>> kernel.next(None, {}).batch_size
        torch.Size([16])
        >>> kernel.close()
    """

    def __init__(
        self,
        env_fn: Callable[[], EnvBase],
        policy: TensorDictModuleBase | Callable[[TensorDictBase], TensorDictBase],
        frames_per_batch: int,
        shared: dict[str, Shared] | None = None,
        seed: int = 0,
    ) -> None:
        self.policy = policy
        self.shared = dict(shared or {})
        self.env = env_fn()
        self.reseed(seed)
        self.collector = Collector(
            self.env, policy, frames_per_batch=frames_per_batch, total_frames=-1
        )
        self._iterator = iter(self.collector)

    def reseed(self, seed: int) -> None:
        """Seeds torch (the policy's sampling) and the env with ``seed``."""
        torch.manual_seed(seed)
        self.env.set_seed(seed)

    def next(self, weights: TensorDictBase | None, shared: dict[str, Any]) -> TensorDictBase:
        """Loads ``weights`` (if given) and the ``shared`` values, then collects a batch."""
        if weights is not None:
            weights.to_module(self.policy)
        for name, value in shared.items():
            target = self.shared[name]
            if isinstance(target, torch.Tensor):
                target.copy_(value)
            else:
                target.load_state_dict(value)
        return next(self._iterator)

    def close(self) -> None:
        self.collector.shutdown()


class RolloutCollector(BaseCollector):
    """One TorchRL ``Collector`` per worker (process or Ray actor), stepped in lock step.

    Every batch is ``cat`` of the workers' batches along dimension 0 (the envs of batched
    envs, whose batches are ``[envs, steps]``; the steps of unbatched ones), each
    collected with the weights of the last :meth:`update_policy_weights_` and the values
    that the driver's ``shared`` tensors hold when the batch is requested.

    Args:
        create_env_fns: one env factory per worker (picklable with ``cloudpickle``).
        policy: the collection policy; each worker gets a copy.
        frames_per_batch: each worker's env steps per batch (its env's batch size times the
            rollout length), one entry per factory.
        total_frames: stop after this many env steps (``-1``: never).
        shared: driver tensors, or objects with ``state_dict()`` / ``load_state_dict()``
            (an archive the envs draw goals from), that the factories also hold (the same
            objects): their current values (states) travel to every worker with every
            batch request.
        backend: ``"process"`` (spawned processes of this machine) or ``"ray"``.
        ray_address: with ``backend="ray"``, the cluster to join (``None``: a local Ray).
        worker_timeout: seconds to wait for a worker's batch before
            :class:`~torchrl_goexplore.collectors.workers.WorkerError`.
        seed: worker ``w`` seeds its torch generator and env with ``seed * 1000 + w``.

    Examples:
        >>> from torchrl.envs import GymEnv
        >>> from torchrl.envs.utils import RandomPolicy
        >>> env_fn = lambda: GymEnv("CartPole-v1")
        >>> collector = RolloutCollector(
        ...     [env_fn, env_fn], RandomPolicy(env_fn().action_spec), frames_per_batch=[8, 8],
        ...     total_frames=32)
        >>> [batch.shape for batch in collector]  # unbatched envs: [steps] from each worker
        [torch.Size([16]), torch.Size([16])]
        >>> collector.shutdown()
    """

    def __init__(
        self,
        create_env_fns: Sequence[Callable[[], EnvBase]],
        policy: TensorDictModuleBase | Callable[[TensorDictBase], TensorDictBase],
        *,
        frames_per_batch: Sequence[int],
        total_frames: int = -1,
        shared: dict[str, Shared] | None = None,
        backend: str = "process",
        ray_address: str | None = None,
        worker_timeout: float = 600.0,
        seed: int = 0,
    ) -> None:
        super().__init__()
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        if not create_env_fns:
            raise ValueError("create_env_fns must hold at least one env factory")
        if len(frames_per_batch) != len(create_env_fns):
            raise ValueError(
                f"frames_per_batch must have one entry per env factory "
                f"({len(create_env_fns)}), got {len(frames_per_batch)}"
            )
        for name, value in (shared or {}).items():
            if not isinstance(value, (torch.Tensor, Stateful)):
                raise TypeError(
                    f"shared[{name!r}] must be a tensor or have state_dict() and "
                    f"load_state_dict(), got {type(value).__name__}"
                )
        if any(n < 1 for n in frames_per_batch):
            raise ValueError(f"frames_per_batch entries must be >= 1, got {frames_per_batch}")
        self.policy = policy
        self.shared = dict(shared or {})
        self.total_frames = total_frames
        self.frames_per_batch = self.requested_frames_per_batch = sum(frames_per_batch)
        self.frames = 0
        self.backend = backend
        self._workers = WorkerGroup(
            backend,
            RolloutKernel,
            [
                dict(
                    env_fn=fn,
                    policy=policy,
                    frames_per_batch=n,
                    shared=self.shared,
                    seed=worker_seed(seed, w),
                )
                for w, (fn, n) in enumerate(zip(create_env_fns, frames_per_batch, strict=True))
            ],
            worker_timeout,
            ray_address=ray_address,
        )
        self._weights: TensorDictBase | None = None

    @property
    def num_workers(self) -> int:
        return len(self._workers)

    def iterator(self) -> Iterator[TensorDictBase]:
        """Yields one batch (every worker's, concatenated) until ``total_frames``."""
        while self.total_frames < 0 or self.frames < self.total_frames:
            yield self.next_batch()

    def next_batch(self) -> TensorDictBase:
        """Collects one batch from every worker, with the latest weights and shared values."""
        values = {name: _current(value) for name, value in self.shared.items()}
        weights, self._weights = self._weights, None
        batches = self._workers.call("next", [(weights, values)] * len(self._workers))
        batch = torch.cat(batches, 0)
        self.frames += batch.numel()
        return batch

    def update_policy_weights_(
        self,
        policy_or_weights: TensorDictBase | nn.Module | dict | None = None,
        *,
        weights: TensorDictBase | dict | None = None,
        policy: nn.Module | None = None,
        **kwargs: Any,
    ) -> None:
        """Sends these weights (a module's, a ``TensorDict.from_module`` layout or a dict of
        it; ``None``: the collector's own policy's) with the next batch request."""
        self._weights = policy_weights(policy_or_weights, weights, policy, self.policy).clone()

    def set_seed(self, seed: int, static_seed: bool = False) -> int:
        """Reseeds worker ``w`` with ``seed * 1000 + w`` (as at construction); returns
        ``seed``. The env's reset that follows comes with the next batch."""
        self._workers.reseed(seed)
        return seed

    def state_dict(self) -> dict[str, Any]:
        return {"frames": self.frames}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.frames = int(state_dict["frames"])

    def shutdown(
        self, timeout: float | None = None, close_env: bool = True, raise_on_error: bool = True
    ) -> None:
        """Stops the workers (and the local Ray this collector started)."""
        self._workers.close()

    def __del__(self) -> None:
        # at interpreter teardown the workers' pipes or Ray may already be gone
        with contextlib.suppress(Exception):
            self.shutdown()
