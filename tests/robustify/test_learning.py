"""robustify.learning.next_batch: the thread limit holds during collection only."""

import pytest
import torch
from tensordict import TensorDict

from torchrl_goexplore.robustify.learning import next_batch


def test_next_batch_limits_threads_while_collecting_and_restores_them():
    before = torch.get_num_threads()
    seen = []

    def batches():
        seen.append(torch.get_num_threads())
        yield TensorDict({"x": torch.zeros(2)}, [2])

    batch = next_batch(batches(), threads=1)
    assert seen == [1]
    assert batch["x"].shape == (2,)
    assert torch.get_num_threads() == before


def test_next_batch_restores_threads_when_collection_raises():
    before = torch.get_num_threads()

    def failing():
        raise RuntimeError("worker died")
        yield  # a generator

    with pytest.raises(RuntimeError, match="worker died"):
        next_batch(failing(), threads=1)
    assert torch.get_num_threads() == before


def test_next_batch_without_a_limit_keeps_the_threads():
    before = torch.get_num_threads()
    seen = []

    def batches():
        seen.append(torch.get_num_threads())
        yield TensorDict({}, [])

    next_batch(batches(), threads=None)
    assert seen == [before]
