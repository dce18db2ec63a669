"""A collector restored from a checkpoint explores exactly as the unbroken collector would:
the selection's draws, each worker's policy and frame-pool draws continue where they stood."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from torchrl_goexplore.envs import AtariExploreEnvFactory
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.explore.checkpoint import restore_collector, save_collector
from torchrl_goexplore.runs import CheckpointError
from torchrl_goexplore.tasks.montezuma import MontezumaCells

MR = "ALE/MontezumaRevenge-v5"
COLUMNS = ("cells", "score", "length", "seen", "chosen", "chosen_since_new", "traj_entry")


def _collector(num_workers: int, seed: int = 2) -> GoExploreCollector:
    return GoExploreCollector(
        AtariExploreEnvFactory(MR),
        cell_repr=MontezumaCells(),
        frames_per_batch=160,
        steps=20,
        num_workers=num_workers,
        seed=seed,
    )


def _assert_same_archive(a, b) -> None:
    for col in COLUMNS:
        np.testing.assert_array_equal(getattr(a, col), getattr(b, col), err_msg=col)
    assert a.snapshots == b.snapshots
    np.testing.assert_array_equal(a.log.action.view(), b.log.action.view())


@pytest.mark.parametrize("num_workers", [1, 2])
def test_a_resumed_collector_explores_as_the_unbroken_one(num_workers, tmp_path):
    unbroken, first, resumed = _collector(num_workers), _collector(num_workers), None
    try:
        for _ in range(3):
            unbroken.step()
            first.step()
        save_collector(first, tmp_path)
        first.close()
        resumed = _collector(num_workers)
        restore_collector(resumed, tmp_path)
        for _ in range(4):
            a, b = unbroken.step(), resumed.step()
            assert torch.equal(a["action"], b["action"])
        _assert_same_archive(unbroken.archive, resumed.archive)
        assert unbroken.frames == resumed.frames
    finally:
        for c in (unbroken, first, resumed):
            if c is not None:
                c.close()


def test_another_number_of_workers_draws_fresh_streams(tmp_path):
    one = _collector(1)
    try:
        for _ in range(2):
            one.step()
        save_collector(one, tmp_path)
    finally:
        one.close()
    new, resumed = _collector(2), _collector(2)
    try:
        restore_collector(resumed, tmp_path)
        # not the streams of a new run (which would repeat its first draws) ...
        assert resumed._workers.random_states() != new._workers.random_states()
        resumed.step()
        assert resumed.iterations == 3
    finally:
        new.close()
        resumed.close()


def test_a_damaged_worker_state_is_refused_by_the_checkpoint(tmp_path):
    c = _collector(1)
    try:
        c.step()
        save_collector(c, tmp_path)
        state = json.loads((tmp_path / "collector.json").read_text())
        state["collector"]["worker_random_states"][0]["torch"] = "not base64!"
        (tmp_path / "collector.json").write_text(json.dumps(state))
        with pytest.raises(CheckpointError, match="collector.json"):
            restore_collector(c, tmp_path)
    finally:
        c.close()
