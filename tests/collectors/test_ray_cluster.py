"""Joining a Ray cluster: an address that cannot be reached is refused at once, by name."""

import socket
import time

import pytest

from torchrl_goexplore.collectors import WorkerError
from torchrl_goexplore.collectors.ray_cluster import check_ray_address
from torchrl_goexplore.collectors.workers import WorkerGroup


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("scheme", ["ray://", ""])
def test_an_unreachable_address_is_refused_in_seconds_naming_it(scheme):
    address = f"{scheme}127.0.0.1:{_closed_port()}"
    start = time.perf_counter()
    with pytest.raises(ConnectionError, match=f"--address {address}: cannot reach 127.0.0.1"):
        check_ray_address(address)
    assert time.perf_counter() - start < 10


@pytest.mark.parametrize("address", ["localhost", "ray://:10001", "host:port"])
def test_a_malformed_address_is_refused(address):
    with pytest.raises(ConnectionError, match="not a Ray address"):
        check_ray_address(address)


def test_a_reachable_address_and_auto_pass():
    check_ray_address("auto")
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        check_ray_address(f"127.0.0.1:{server.getsockname()[1]}")


def test_a_worker_group_on_an_unreachable_cluster_is_a_worker_error():
    pytest.importorskip("ray")
    with pytest.raises(WorkerError, match="--address ray://127.0.0.1"):
        WorkerGroup("ray", object, [{}], 60.0, ray_address=f"ray://127.0.0.1:{_closed_port()}")
