"""Where a collector's kernels run: in the collector's process, in processes, on Ray.

Every worker holds one kernel, built in the worker from ``kernel(**kwargs)``: the
exploration collector's :class:`~torchrl_goexplore.explore.kernel.ExplorationKernel`
answers ``start_cell()`` and ``iterate(...)``; the
:class:`~torchrl_goexplore.collectors.rollouts.RolloutCollector` hosts a
:class:`~torchrl_goexplore.collectors.rollouts.RolloutKernel`. This module knows no kernel:
the collector names its own. Calls are asynchronous: the
collector submits a call to every worker, then collects the results, so the workers run at
the same time. The archive stays with the collector; a worker receives only the start
snapshots of its rollouts and the archive changes since its last call.

* :class:`InProcessWorker`: the kernel in the collector's process (one worker, no copies).
* :class:`ProcessWorker`: a spawned process on this machine, talking through a pipe.
* :class:`RayWorker`: a Ray actor, on this machine or anywhere in a Ray cluster
  (``pip install torchrl-goexplore[ray]``).

A worker that fails raises :class:`WorkerError` in the collector's process with the
worker's own traceback; one that dies (killed, out of memory) or does not answer within
``timeout`` seconds raises it too, naming the worker.
"""

from __future__ import annotations

import abc
import multiprocessing as mp
import time
import traceback
from collections.abc import Callable
from typing import Any

import cloudpickle
import torch
from tensordict import TensorDict, TensorDictBase
from torch import nn

from torchrl_goexplore.collectors.ray_cluster import init_ray, ray_module
from torchrl_goexplore.seeds import worker_seed

__all__ = [
    "BACKENDS",
    "InProcessWorker",
    "ProcessWorker",
    "RayWorker",
    "Worker",
    "WorkerError",
    "WorkerGroup",
    "make_worker",
    "policy_weights",
]

BACKENDS = ("process", "ray")


Kernel = Callable[..., Any]


def policy_weights(*sources: TensorDictBase | nn.Module | dict | None) -> TensorDictBase:
    """The first of ``sources`` that is not ``None``, as the detached CPU ``TensorDict``
    a worker loads: a module's weights (``TensorDict.from_module``), a tensordict of that
    layout, or a dict of it (nested or with ``"."``-joined keys); the argument handling of
    the collectors' ``update_policy_weights_``.

    Examples:
        >>> weights = policy_weights(None, nn.Linear(2, 1))
        >>> sorted(weights.keys()), weights["weight"].requires_grad
        (['bias', 'weight'], False)
        >>> policy_weights({"0.bias": torch.zeros(1)})["0", "bias"]
        tensor([0.])
    """
    source = next((x for x in sources if x is not None), None)
    if source is None:
        raise ValueError("policy weights: every source is None")
    if isinstance(source, nn.Module):
        source = TensorDict.from_module(source)
    elif isinstance(source, dict):
        source = TensorDict(source).unflatten_keys(".")
    return source.detach().cpu()


class WorkerError(RuntimeError):
    """A collector's worker failed, died or did not answer in time."""


class Worker(abc.ABC):
    """One kernel somewhere, called asynchronously.

    Args:
        index: the worker's number (in error messages).
        kwargs: the kernel's arguments.
        timeout: seconds to wait for a result before :class:`WorkerError`.
        kernel: the kernel's class (or any callable that builds it from ``kwargs``).
    """

    def __init__(
        self,
        kernel: Kernel,
        index: int,
        kwargs: dict[str, Any],
        timeout: float,
    ) -> None:
        if timeout <= 0:
            raise ValueError(f"timeout must be > 0 seconds, got {timeout}")
        self.index = index
        self.timeout = timeout
        self.kernel_cls = kernel

    @abc.abstractmethod
    def submit(self, method: str, *args: Any) -> None:
        """Starts ``kernel.method(*args)``; :meth:`result` returns what it returns."""

    @abc.abstractmethod
    def result(self) -> Any:
        """The result of the last :meth:`submit` (raises :class:`WorkerError`)."""

    @abc.abstractmethod
    def close(self) -> None:
        """Stops the worker and frees its envs."""


class InProcessWorker(Worker):
    """The kernel in the caller's process: ``submit`` runs the call at once."""

    def __init__(
        self,
        kernel: Kernel,
        index: int,
        kwargs: dict[str, Any],
        timeout: float = 600.0,
    ) -> None:
        super().__init__(kernel, index, kwargs, timeout)
        self.kernel = kernel(**kwargs)
        self._result: Any = None

    def submit(self, method: str, *args: Any) -> None:
        self._result = getattr(self.kernel, method)(*args)

    def result(self) -> Any:
        return self._result

    def close(self) -> None:
        self.kernel.close()


def _serve(conn: Any, payload: bytes) -> None:
    """The loop of a :class:`ProcessWorker`: one call in, one result (or error) out."""
    torch.set_num_threads(1)
    kernel = None
    try:
        kernel_cls, kwargs = cloudpickle.loads(payload)
        kernel = kernel_cls(**kwargs)
        while True:
            method, args = conn.recv()
            if method == "close":
                break
            try:
                conn.send(("ok", getattr(kernel, method)(*args)))
            except Exception:  # noqa: BLE001 - sent to the collector, which raises it
                conn.send(("error", traceback.format_exc()))
    except Exception:  # noqa: BLE001 - the kernel could not be built
        conn.send(("error", traceback.format_exc()))
    finally:
        if kernel is not None:
            kernel.close()
        conn.close()


class ProcessWorker(Worker):
    """The kernel in a spawned process of this machine."""

    def __init__(
        self,
        kernel: Kernel,
        index: int,
        kwargs: dict[str, Any],
        timeout: float = 600.0,
    ) -> None:
        super().__init__(kernel, index, kwargs, timeout)
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        # cloudpickle, as TorchRL sends env factories: lambdas and local classes travel too
        payload = cloudpickle.dumps((kernel, kwargs))
        self.proc = ctx.Process(target=_serve, args=(child, payload), daemon=True)
        self.proc.start()
        child.close()
        self._awaiting = False  # a call was sent whose result has not been read

    def submit(self, method: str, *args: Any) -> None:
        if self._awaiting:
            # the last call's result was never read (an interrupt in the caller's wait):
            # read it now, or this call would receive it as its own
            self.result()
        try:
            self.conn.send((method, args))
        except (BrokenPipeError, OSError) as err:
            raise self._died() from err
        self._awaiting = True

    def _died(self) -> WorkerError:
        self.proc.join(timeout=1)
        return WorkerError(
            f"worker {self.index} (pid {self.proc.pid}) died "
            f"(exit code {self.proc.exitcode}): killed, or out of memory?"
        )

    def result(self) -> Any:
        deadline = time.monotonic() + self.timeout
        while not self.conn.poll(0.2):
            if not self.proc.is_alive() and not self.conn.poll(0):
                raise self._died()
            if time.monotonic() > deadline:
                raise WorkerError(
                    f"worker {self.index} (pid {self.proc.pid}) did not answer "
                    f"within {self.timeout:g} s (raise worker_timeout for slow envs)"
                )
        try:
            status, value = self.conn.recv()
        except (EOFError, OSError) as err:
            raise self._died() from err
        self._awaiting = False
        if status == "error":
            raise WorkerError(f"worker {self.index} failed:\n{value}")
        return value

    def close(self) -> None:
        try:
            self.conn.send(("close", ()))
        except (BrokenPipeError, OSError):
            pass  # already gone: only reap it below
        self.proc.join(timeout=10)
        if self.proc.is_alive():
            self.proc.terminate()
        self.conn.close()


class _KernelActor:
    """The body of the Ray actor (decorated with ``ray.remote`` when first used)."""

    def __init__(self, payload: bytes) -> None:
        torch.set_num_threads(1)
        # one cloudpickle payload, as for a process: tensors shared between the kwargs
        # (an env factory's and the kernel's) stay one tensor in the actor
        kernel_cls, kwargs = cloudpickle.loads(payload)
        self.kernel = kernel_cls(**kwargs)

    def call(self, method: str, args: tuple[Any, ...]) -> Any:
        return getattr(self.kernel, method)(*args)

    def close(self) -> None:
        self.kernel.close()


class RayWorker(Worker):
    """The kernel in a Ray actor (one CPU); Ray must be initialised (see :func:`init_ray`)."""

    def __init__(
        self,
        kernel: Kernel,
        index: int,
        kwargs: dict[str, Any],
        timeout: float = 600.0,
        actor_options: dict[str, Any] | None = None,
    ) -> None:
        super().__init__(kernel, index, kwargs, timeout)
        ray = ray_module()
        actor = ray.remote(_KernelActor).options(**(actor_options or {"num_cpus": 1}))
        self.actor = actor.remote(cloudpickle.dumps((kernel, kwargs)))
        self._ref: Any = None

    def submit(self, method: str, *args: Any) -> None:
        self._ref = self.actor.call.remote(method, args)

    def result(self) -> Any:
        ray = ray_module()
        try:
            return ray.get(self._ref, timeout=self.timeout)
        except ray.exceptions.GetTimeoutError as err:
            raise WorkerError(
                f"worker {self.index} (Ray actor) did not answer within "
                f"{self.timeout:g} s (raise worker_timeout for slow envs)"
            ) from err
        except ray.exceptions.RayActorError as err:
            raise WorkerError(f"worker {self.index} (Ray actor) died: {err}") from err
        except ray.exceptions.RayTaskError as err:
            message = f"worker {self.index} (Ray actor) failed:\n{err}"
            raise WorkerError(message) from err

    def close(self) -> None:
        ray = ray_module()
        try:
            ray.get(self.actor.close.remote(), timeout=10)
        except (ray.exceptions.RayError, ray.exceptions.GetTimeoutError):
            pass  # dead or stuck: killed below
        ray.kill(self.actor)


def make_worker(
    backend: str,
    kernel: Kernel,
    index: int,
    kwargs: dict[str, Any],
    timeout: float,
    in_process: bool = False,
) -> Worker:
    """A worker of ``backend`` (``"process"`` or ``"ray"``), or in this process, holding
    ``kernel(**kwargs)``.

    Raises:
        ValueError: an unknown backend.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if in_process:
        return InProcessWorker(kernel, index, kwargs, timeout)
    if backend == "ray":
        return RayWorker(kernel, index, kwargs, timeout)
    return ProcessWorker(kernel, index, kwargs, timeout)


class WorkerGroup:
    """A collector's workers, one kernel each, and the local Ray instance they started.

    Args:
        backend: ``"process"`` or ``"ray"``.
        kernel: the kernel class every worker builds.
        kwargs: one dict of ``kernel`` arguments per worker.
        timeout: seconds to wait for a worker's answer.
        in_process: one worker, in the caller's process.
        ray_address: the Ray cluster to join (``None``: a local instance, unless Ray is
            initialised already).

    Examples:
        >>> class Echo:
        ...     def __init__(self, name):
        ...         self.name = name
        ...     def hello(self, greeting):
        ...         return f"{greeting}, {self.name}"
        ...     def close(self):
        ...         pass
        >>> group = WorkerGroup("process", Echo, [{"name": "w0"}], 60.0, in_process=True)
        >>> group.call("hello", [("hi",)])
        ['hi, w0']
        >>> group.close()
    """

    def __init__(
        self,
        backend: str,
        kernel: Kernel,
        kwargs: list[dict[str, Any]],
        timeout: float,
        *,
        in_process: bool = False,
        ray_address: str | None = None,
    ) -> None:
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        self._closed = False
        try:
            self._started_ray = backend == "ray" and init_ray(ray_address, len(kwargs))
        except ConnectionError as err:
            raise WorkerError(str(err)) from None
        self.workers: list[Worker] = [
            make_worker(backend, kernel, w, kw, timeout, in_process=in_process)
            for w, kw in enumerate(kwargs)
        ]

    def __len__(self) -> int:
        return len(self.workers)

    def call(
        self,
        method: str,
        args: list[tuple[Any, ...]] | None = None,
        worker_ids: list[int] | None = None,
    ) -> list[Any]:
        """Calls ``method`` on the workers (all, or ``worker_ids``) at once, with one tuple
        of arguments each (none by default); their results in worker order."""
        ids = list(range(len(self.workers))) if worker_ids is None else worker_ids
        args = [()] * len(ids) if args is None else args
        for i, a in zip(ids, args, strict=True):
            self.workers[i].submit(method, *a)
        return [self.workers[i].result() for i in ids]

    def reseed(self, seed: int) -> None:
        """Reseeds worker ``w``'s kernel with :func:`~torchrl_goexplore.seeds.worker_seed`
        ``(seed, w)``, as the collectors seed them at construction."""
        self.call("reseed", [(worker_seed(seed, w),) for w in range(len(self.workers))])

    def random_states(self) -> list[Any]:
        """Where each worker's draws stand (its kernel's ``random_state()``), in order."""
        return self.call("random_state")

    def load_random_states(self, states: list[Any] | None, fallback_seed: int) -> None:
        """Continues each worker's draws from ``states`` (:meth:`random_states` of as many
        workers), so that a resumed run draws what the unbroken one would; without them
        (``None``, or another number of workers), :meth:`reseed` with ``fallback_seed``."""
        if states is not None and len(states) == len(self.workers):
            self.call("load_random_state", [(s,) for s in states])
        else:
            self.reseed(fallback_seed)

    def close(self) -> None:
        """Stops the workers, then the Ray instance this group started (once)."""
        if self._closed:
            return
        self._closed = True
        for worker in self.workers:
            worker.close()
        if self._started_ray:
            ray_module().shutdown()
            self._started_ray = False
