"""Closing TorchRL batched envs without changing torch's thread count.

When a TorchRL ``SerialEnv`` or ``ParallelEnv`` is closed it raises torch's intra-op thread
count by its number of sub-envs, up to the count torch had when TorchRL was imported: it
gives back the threads a ``ParallelEnv`` takes from the main process when it starts its
workers, and a ``SerialEnv``, which took none, does the same. A run that limits torch to
one thread (two runs side by side on a 2-core machine, or one thread for collection and the
update) and evaluates in a ``SerialEnv`` then updates its networks with every core, its
OpenMP threads spinning against the other run's. :func:`close_batched_env` closes such an
env and keeps the thread count the caller had.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

import torch
from torchrl.envs import EnvBase

__all__ = ["close_batched_env", "keep_torch_threads"]


@contextlib.contextmanager
def keep_torch_threads() -> Iterator[None]:
    """Restores torch's intra-op thread count on exit.

    Examples:
        >>> import torch
        >>> before = torch.get_num_threads()
        >>> with keep_torch_threads():
        ...     torch.set_num_threads(before + 1)
        >>> torch.get_num_threads() == before
        True
    """
    threads = torch.get_num_threads()
    try:
        yield
    finally:
        if torch.get_num_threads() != threads:
            torch.set_num_threads(threads)


def close_batched_env(env: EnvBase, raise_if_closed: bool = False) -> None:
    """Closes ``env`` (a batched env, or a ``TransformedEnv`` of one), keeping torch's
    thread count; an env already closed is left alone unless ``raise_if_closed``.

    Examples:
        >>> import torch
        >>> from torchrl.envs import GymEnv, SerialEnv
        >>> torch.set_num_threads(1)
        >>> env = SerialEnv(2, lambda: GymEnv("CartPole-v1"))
        >>> _ = env.reset()
        >>> close_batched_env(env)
        >>> torch.get_num_threads(), env.is_closed
        (1, True)
    """
    with keep_torch_threads():
        env.close(raise_if_closed=raise_if_closed)
