"""pack_masked_steps: the recurrent loss on the packed steps is the loss on the batch."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.modules import set_recurrent_mode

from torchrl_goexplore.learning.update import (
    compute_advantages,
    join_row_groups,
    stale_actor_keys,
)
from torchrl_goexplore.policy_explore import PolicyExploreConfig, PolicyExplorer
from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig
from torchrl_goexplore.policy_explore.learning import end_returns_at_goal, pack_for_update
from torchrl_goexplore.policy_explore.packing import needed_runs, pack_masked_steps


def test_needed_runs_reach_back_to_the_last_fresh_state():
    mask = np.array([[False, False, True, False, False, True, True, False]])
    is_init = np.array([[False, False, False, False, True, False, False, False]])
    # step 2 reads the state from the row's start; steps 5-6 from the fresh state at 4
    assert needed_runs(mask, is_init) == [(0, 0, 3), (0, 4, 7)]
    assert needed_runs(np.zeros((2, 3), bool), np.ones((2, 3), bool)) == []


def test_packs_fresh_runs_into_the_shortest_rows_and_pads_unmasked():
    t = torch.arange(16).reshape(2, 8)
    mask = torch.zeros(2, 8, dtype=torch.bool)
    is_init = torch.zeros(2, 8, dtype=torch.bool)
    mask[0, :3] = True  # continues the episode of the row's start: opens packed row 0
    is_init[0, 4] = is_init[0, 6] = is_init[1, 2] = True
    mask[0, 4:8] = mask[1, 2:4] = True  # fresh runs of 4 steps (two episodes) and 2
    batch = TensorDict({"t": t, "loss_mask": mask, "is_init": is_init}, [2, 8])
    packed = pack_masked_steps(batch)
    assert packed.shape == (2, 5)
    kept = [row[m].tolist() for row, m in zip(packed["t"], packed["loss_mask"])]
    assert kept == [[0, 1, 2, 10, 11], [4, 5, 6, 7]]  # the longer fresh run first
    assert packed["t"][1, -1] == 7 and not packed["loss_mask"][1, -1]  # padding


def test_unshortened_batch_is_returned_as_is():
    batch = TensorDict(
        {"loss_mask": torch.ones(2, 4, dtype=torch.bool), "is_init": torch.zeros(2, 4).bool()},
        [2, 4],
    )
    assert pack_masked_steps(batch) is batch
    with pytest.raises(ValueError, match="batch must have 2 dimensions"):
        pack_masked_steps(batch[0])


@pytest.fixture(scope="module")
def explorer_batch():
    config = PolicyExploreConfig(
        num_envs=3,
        num_sil_envs=1,
        hidden=8,
        widths=(2, 2, 2),
        seed=3,
        ppo=PolicyExplorePPOConfig(rollout_len=32),
    )
    explorer = PolicyExplorer(config)
    explorer.train(frames=2 * 3 * 32 * 4)
    batch = explorer.collect()
    explorer._bookkeep(batch)
    end_returns_at_goal(batch)
    batch = batch.exclude(*stale_actor_keys(explorer.actor))
    compute_advantages(batch, explorer.loss, explorer.critic)
    yield explorer, batch
    explorer.close()


def _loss_and_grads(loss, ppo_rows, sil_rows):
    loss.zero_grad()
    with set_recurrent_mode(True):
        out = loss(join_row_groups(ppo_rows, sil_rows, ("loss_mask", "sil_mask")))
    total = sum(v for k, v in out.items() if k.startswith("loss_"))
    total.backward()
    grads = [p.grad.clone() for p in loss.parameters() if p.grad is not None]
    return {k: v.detach() for k, v in out.items() if k.startswith("loss_")}, grads


@pytest.mark.parametrize("seed", [0, 1])
def test_the_loss_on_packed_steps_is_the_loss_on_the_batch(explorer_batch, seed):
    explorer, batch = explorer_batch
    rng = np.random.default_rng(seed)
    batch = batch.clone()
    # masks of every shape: the packing must be exact for any, not only returning prefixes
    ppo, sil = batch[:3], batch[3:]
    ppo.set("loss_mask", torch.as_tensor(rng.random(ppo.shape) < 0.3))
    ppo.set("is_init", torch.as_tensor(rng.random(ppo.shape) < 0.1).unsqueeze(-1))
    sil.set("sil_mask", torch.as_tensor(rng.random(sil.shape) < 0.5))
    sil.set("loss_mask", torch.zeros(sil.shape, dtype=torch.bool))  # as mask_returns sets it
    full, full_grads = _loss_and_grads(explorer.loss, ppo, sil)
    packed_ppo = pack_masked_steps(ppo)
    packed_sil = pack_masked_steps(sil, mask_key="sil_mask")
    assert packed_ppo.shape[1] < ppo.shape[1]
    assert int(packed_ppo["loss_mask"].sum()) == int(ppo["loss_mask"].sum())
    packed, packed_grads = _loss_and_grads(explorer.loss, packed_ppo, packed_sil)
    assert full.keys() == packed.keys()
    for key in full.keys():
        torch.testing.assert_close(packed[key], full[key], rtol=1e-4, atol=1e-6)
    for a, b in zip(full_grads, packed_grads):
        torch.testing.assert_close(b, a, rtol=1e-3, atol=1e-6)


def test_the_update_batch_packs_returning_and_replayed_steps(explorer_batch):
    explorer, batch = explorer_batch
    batch = batch.clone()
    mask = ~batch["exploring"]
    mask[3:] = False
    batch.set("loss_mask", mask)
    ppo, sil = pack_for_update(batch, num_envs=3)
    assert ppo.shape[0] == 3 and sil.shape[0] == 1
    assert int(ppo["loss_mask"].sum()) == int(mask.sum())
    assert int(sil["sil_mask"].sum()) == int(batch["sil_mask"][3:].sum())
    assert not sil["loss_mask"].any()
    full, _ = _loss_and_grads(explorer.loss, batch[:3], batch[3:])
    short, _ = _loss_and_grads(explorer.loss, ppo, sil)
    for key in full.keys():
        torch.testing.assert_close(short[key], full[key], rtol=1e-4, atol=1e-6)
