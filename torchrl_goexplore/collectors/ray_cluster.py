"""Joining a Ray cluster, or starting a local one, for the Ray workers.

An address that cannot be reached is refused in seconds, naming it: ``ray.init`` itself
waits 30 s for a ``ray://`` client connection and retries a ``HOST:PORT`` cluster address
for minutes before it fails.
"""

from __future__ import annotations

import os
import socket
from typing import Any

__all__ = ["check_ray_address", "init_ray", "ray_module"]

# how long a TCP connection to the cluster's head may take before the address is refused
CONNECT_TIMEOUT_S = 5.0


def ray_module() -> Any:
    """``ray``, or an ImportError naming the extra that installs it."""
    try:
        import ray
    except ImportError as err:
        raise ImportError(
            "the Ray backend needs Ray: pip install 'torchrl-goexplore[ray]'"
        ) from err
    return ray


def _host_port(address: str) -> tuple[str, int] | None:
    """The head's host and port of an address (``None`` for ``auto``, found by Ray itself).

    Raises:
        ConnectionError: an address that is neither ``auto``, ``HOST:PORT`` nor
            ``ray://HOST:PORT``.
    """
    if address == "auto":
        return None
    rest = address.removeprefix("ray://")
    host, sep, port = rest.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise ConnectionError(
            f"--address {address}: not a Ray address (auto, HOST:PORT or ray://HOST:PORT)"
        )
    return host.strip("[]"), int(port)


def check_ray_address(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Refuses an address whose head does not accept a TCP connection within ``timeout``.

    Raises:
        ConnectionError: one line naming the address and why it cannot be reached.

    Examples:
        >>> check_ray_address("ray://127.0.0.1:9")
        Traceback (most recent call last):
        ...
        ConnectionError: --address ray://127.0.0.1:9: cannot reach 127.0.0.1:9 (...); ...
    """
    target = _host_port(address)
    if target is None:
        return
    try:
        socket.create_connection(target, timeout=timeout).close()  # reachable is all we ask
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise ConnectionError(
            f"--address {address}: cannot reach {target[0]}:{target[1]} ({reason}); start the "
            "cluster (`ray start --head`) or give another address"
        ) from None


def init_ray(address: str | None, num_workers: int) -> bool:
    """Connects to Ray (``address``) or starts a local instance; returns whether it started.

    A local instance gets at least ``num_workers`` CPUs so that every actor is scheduled,
    and its workers run at the driver's priority: Ray's default niceness of 15 for workers
    keeps a driver responsive, but here the actors do the work, and beside any busy
    process (the learner, another run) a niced actor starves (a Ray test that takes
    seconds on a quiet machine took minutes beside two busy processes on two cores).

    Raises:
        ConnectionError: ``address`` cannot be reached (see :func:`check_ray_address`), or
            Ray found no cluster there.
    """
    ray = ray_module()
    if address is not None:
        check_ray_address(address)
    if ray.is_initialized():
        return False
    if address is None:
        cpus = max(os.cpu_count() or 1, num_workers)
        ray.init(
            num_cpus=cpus,
            include_dashboard=False,
            log_to_driver=False,
            _system_config={"worker_niceness": 0},
        )
        return True
    try:
        ray.init(address=address, log_to_driver=False)
    except ConnectionError as err:
        raise ConnectionError(f"--address {address}: {err}") from None
    return True
