"""merge_results and exploration_batch: the workers' results as one TorchRL batch."""

import numpy as np
import torch

from torchrl_goexplore.explore.batches import exploration_batch, merge_results


def _result(b, steps, cand_env, first_reward=0.0):
    rewards = np.zeros((b, steps), np.float32)
    rewards[:, 0] = first_reward
    return {
        "actions": np.zeros((b, steps), np.int64),
        "rewards": rewards,
        "cells": np.arange(b * steps).reshape(b, steps),
        "valid": np.ones((b, steps), bool),
        "done": np.zeros((b, steps), bool),
        "terminated": np.zeros((b, steps), bool),
        "cand_env": np.array(cand_env, np.int64),
        "cand_step": np.zeros(len(cand_env), np.int64),
        "cand_cell": np.zeros(len(cand_env), np.int64),
        "cand_score": np.zeros(len(cand_env)),
        "cand_length": np.zeros(len(cand_env), np.int64),
        "cand_snapshots": [b"s"] * len(cand_env),
        "pool": None,
        "observations": None,
        "policy_outputs": {"logits": np.ones((b, steps, 2), np.float32)},
    }


def test_candidates_point_into_the_merged_rollouts():
    merged = merge_results([_result(2, 3, [1]), _result(3, 3, [0, 2])])
    assert merged["rewards"].shape == (5, 3)
    assert merged["cand_env"].tolist() == [1, 2, 4]  # the second worker's rows follow
    assert len(merged["cand_snapshots"]) == 3 and merged["pool"] is None


def test_batch_layout_ends_and_scores():
    batch = merge_results([_result(2, 3, [], first_reward=1.0)])
    batch["valid"][1, 2] = False  # rollout 1 ended after 2 steps, its episode terminated
    batch["done"][1, 1] = batch["terminated"][1, 1] = True
    batch["start_scores"] = np.array([5.0, 0.0])
    td = exploration_batch(batch, start_cells=np.array([7, 8]), first_traj_id=10)
    assert td.batch_size == torch.Size([2, 3])
    assert td["cell"][:, 0].tolist() == [7, 8]  # the root cell: where the action was taken
    assert torch.equal(td["cell"][:, 1:], td["next", "cell"][:, :-1])
    assert td["next", "score"][0].tolist() == [6.0, 6.0, 6.0]  # from the start cell's score
    # the step budget cuts rollout 0 (truncated); rollout 1 terminated
    assert td["next", "truncated"][:, :, 0].tolist() == [[False, False, True], [False] * 3]
    assert td["next", "done"][:, :, 0].tolist() == [[False, False, True], [False, True, False]]
    assert td["collector", "traj_ids"][:, 0].tolist() == [10, 11]
    assert td["logits"].shape == (2, 3, 2)  # what the policy wrote stays in the batch
    assert not td["done"].any() and td["truncated"].shape == (2, 3, 1)
