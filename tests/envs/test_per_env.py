"""per_env, per_env_seeds and reset_rows: the conventions of transforms with a state per env."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from torchrl_goexplore.envs.per_env import per_env, per_env_seeds, reset_rows


def test_one_value_is_repeated_and_a_sequence_is_taken_as_is():
    assert per_env(0.5, 3, "p") == [0.5, 0.5, 0.5]
    assert per_env((1, 2), 2, "p") == [1, 2]
    assert per_env("sil", 2, "role") == ["sil", "sil"]  # a string is one value
    assert per_env(None, 2, "draw") == [None, None]


def test_a_sequence_of_the_wrong_length_is_refused_by_name():
    with pytest.raises(ValueError, match="random_prob gives 2 values for 3 envs"):
        per_env([0.1, 0.2], 3, "random_prob")


def test_one_seed_counts_up_and_a_list_gives_one_per_env():
    assert per_env_seeds(7, 3) == [7, 8, 9]
    assert per_env_seeds([5, 1], 2) == [5, 1]
    with pytest.raises(ValueError, match="seed gives 1 values for 2 envs"):
        per_env_seeds([5], 2)


def test_reset_rows_read_the_reset_mask():
    assert reset_rows(None, 2).tolist() == [0, 1]
    assert reset_rows(TensorDict({}, [2]), 2).tolist() == [0, 1]
    mask = torch.tensor([[True], [False], [True]])
    assert reset_rows(TensorDict({"_reset": mask}, [3]), 3).tolist() == [0, 2]
