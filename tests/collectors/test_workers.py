"""Exploration workers: in-process, local processes and Ray actors; failures reach the driver."""

from __future__ import annotations

import os
import signal

import numpy as np
import pytest

from torchrl_goexplore.collectors import WorkerError
from torchrl_goexplore.collectors.ray_cluster import init_ray
from torchrl_goexplore.collectors.workers import InProcessWorker, ProcessWorker, make_worker
from torchrl_goexplore.envs import AtariExploreEnvFactory
from torchrl_goexplore.explore import ExplorationKernel, GoExploreCollector
from torchrl_goexplore.tasks.montezuma import MontezumaCells

MR = "ALE/MontezumaRevenge-v5"


def _kwargs(env_id=MR):
    return dict(
        env_fn=AtariExploreEnvFactory(env_id), cell_repr=MontezumaCells(), num_envs=2, seed=0
    )


def _archive_of(collector):
    a = collector.archive
    return a.cells.copy(), a.score.copy(), a.length.copy(), list(a.snapshots)


def _run(backend, iterations=3, workers=2):
    c = GoExploreCollector(
        AtariExploreEnvFactory(MR),
        cell_repr=MontezumaCells(),
        frames_per_batch=90,
        steps=15,
        num_workers=workers,
        backend=backend,
        seed=1,
    )
    try:
        for _ in range(iterations):
            c.step()
        return _archive_of(c), c.frames
    finally:
        c.close()


# -- local processes -----------------------------------------------------------------------
def test_in_process_and_process_workers_give_the_same_results():
    local, remote = (
        InProcessWorker(ExplorationKernel, 0, _kwargs()),
        ProcessWorker(ExplorationKernel, 0, _kwargs(), timeout=120),
    )
    try:
        for w in (local, remote):
            w.submit("start_cell")
        assert local.result() == remote.result()
    finally:
        local.close()
        remote.close()


def test_a_worker_that_fails_raises_with_its_traceback():
    worker = ProcessWorker(ExplorationKernel, 3, _kwargs("ALE/NoSuchGame-v5"), timeout=120)
    try:
        worker.submit("start_cell")
        with pytest.raises(WorkerError, match="worker 3 failed") as err:
            worker.result()
        assert "Traceback" in str(err.value) and "NoSuchGame" in str(err.value)
    finally:
        worker.close()


def test_a_killed_worker_is_reported_not_waited_for():
    worker = ProcessWorker(ExplorationKernel, 1, _kwargs(), timeout=120)
    try:
        worker.submit("start_cell")
        worker.result()
        os.kill(worker.proc.pid, signal.SIGKILL)
        worker.proc.join(timeout=10)
        with pytest.raises(WorkerError, match=r"worker 1 \(pid \d+\) died"):
            worker.submit("start_cell")
            worker.result()
    finally:
        worker.close()


def test_a_worker_that_does_not_answer_times_out():
    worker = ProcessWorker(ExplorationKernel, 2, _kwargs(), timeout=0.5)
    try:
        worker.proc.join(timeout=0)  # still starting: no answer within 0.5 s
        os.kill(worker.proc.pid, signal.SIGSTOP)
        worker.submit("start_cell")
        with pytest.raises(WorkerError, match="did not answer within 0.5 s"):
            worker.result()
    finally:
        os.kill(worker.proc.pid, signal.SIGCONT)
        worker.close()


def test_bad_backend_and_timeout():
    with pytest.raises(ValueError, match="backend must be one of"):
        make_worker("mpi", ExplorationKernel, 0, _kwargs(), 10.0)
    with pytest.raises(ValueError, match="timeout must be > 0"):
        ProcessWorker(ExplorationKernel, 0, _kwargs(), timeout=0)


# -- Ray -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray", reason="the Ray backend needs the 'ray' extra")
    assert init_ray(None, 2)
    yield ray
    ray.shutdown()


def test_ray_workers_explore_like_local_processes(local_ray):
    (cells_p, score_p, length_p, snaps_p), frames_p = _run("process")
    (cells_r, score_r, length_r, snaps_r), frames_r = _run("ray")
    assert frames_p == frames_r > 0
    np.testing.assert_array_equal(cells_p, cells_r)
    np.testing.assert_array_equal(score_p, score_r)
    np.testing.assert_array_equal(length_p, length_r)
    assert snaps_p == snaps_r
    assert local_ray.is_initialized()  # the collector leaves a Ray it did not start


def test_a_local_ray_runs_its_workers_at_the_drivers_priority(local_ray):
    @local_ray.remote
    def niceness():
        return os.nice(0)

    assert local_ray.get(niceness.remote()) == os.nice(0)


def test_a_failing_ray_worker_raises_with_its_traceback(local_ray):
    worker = make_worker("ray", ExplorationKernel, 4, _kwargs("ALE/NoSuchGame-v5"), 300.0)
    try:
        worker.submit("start_cell")
        with pytest.raises(WorkerError, match="worker 4") as err:
            worker.result()
        assert "NoSuchGame" in str(err.value)
    finally:
        worker.close()


def test_a_killed_ray_worker_is_reported(local_ray):
    worker = make_worker(
        "ray", ExplorationKernel, 5, _kwargs(), 300.0
    )  # an actor starts slowly on a busy machine
    try:
        worker.submit("start_cell")
        worker.result()
        local_ray.kill(worker.actor)
        worker.submit("start_cell")
        with pytest.raises(WorkerError, match="worker 5 .*died"):
            worker.result()
    finally:
        worker.close()


def test_a_result_left_unread_is_not_taken_for_the_next_calls():
    """An interrupt while the driver waits (Ctrl-C in a collector's iteration) leaves a
    worker's answer in its pipe; the next call must get its own answer, not that one."""
    worker = ProcessWorker(ExplorationKernel, 0, _kwargs(), timeout=120)
    try:
        worker.submit("random_state")  # its answer is never read
        worker.submit("start_cell")
        cell, snapshot, *_ = worker.result()
        assert isinstance(snapshot, bytes) and isinstance(cell, int)
    finally:
        worker.close()
