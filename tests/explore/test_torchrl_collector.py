"""GoExploreCollector as a TorchRL collector: BaseCollector API, batch layout, GAE, buffers."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.collectors import BaseCollector
from torchrl.data import LazyTensorStorage, ReplayBuffer
from torchrl.objectives.value import GAE

from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.envs import AtariExploreEnvFactory
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.tasks.montezuma import MontezumaCells

MR = "ALE/MontezumaRevenge-v5"


def _collector(seed=0, **kwargs):
    return GoExploreCollector(
        AtariExploreEnvFactory(MR),
        cell_repr=MontezumaCells(),
        frames_per_batch=150,
        steps=25,
        seed=seed,
        **kwargs,
    )


def test_is_a_torchrl_collector():
    assert issubclass(GoExploreCollector, BaseCollector)


def test_iterates_to_total_frames_then_stops():
    c = _collector(total_frames=1500)
    try:
        batches = list(c)
        assert len(batches) >= 2 and c.frames >= 1500
        assert c.frames_per_batch == 6 * 25
        assert c.next() is None  # exhausted, as TorchRL collectors say it
    finally:
        c.shutdown()


def test_batches_feed_a_replay_buffer_and_gae():
    c = _collector()
    try:
        batch = c.step().exclude("stats")
    finally:
        c.shutdown()
    # an observation-like feature for a value network: the cell key, scaled
    batch["obs"] = (batch["cell"].double() / 2**32).float().unsqueeze(-1)
    batch["next", "obs"] = (batch["next", "cell"].double() / 2**32).float().unsqueeze(-1)
    value = TensorDictModule(torch.nn.Linear(1, 1), in_keys=["obs"], out_keys=["state_value"])
    gamma = 0.9
    gae = GAE(gamma=gamma, lmbda=0.95, value_network=value)
    with torch.no_grad():
        gae(batch)
    adv = batch["advantage"].squeeze(-1)
    assert adv.shape == (6, 25) and torch.isfinite(adv).all()
    v = batch["state_value"].squeeze(-1)
    v_next = batch["next", "state_value"].squeeze(-1)
    r = batch["next", "reward"].squeeze(-1)
    mask = batch["collector", "mask"]
    terminated = batch["next", "terminated"].squeeze(-1)
    done = batch["next", "done"].squeeze(-1)
    for row in range(6):
        last = int(mask[row].sum()) - 1
        # the last step of a rollout: no bootstrap when terminated, one when truncated
        bootstrap = 0.0 if terminated[row, last] else gamma * v_next[row, last]
        assert done[row, last]
        torch.testing.assert_close(adv[row, last], r[row, last] + bootstrap - v[row, last])
    buffer = ReplayBuffer(storage=LazyTensorStorage(1000))
    buffer.extend(batch[mask])
    assert len(buffer) == int(mask.sum())
    sample = buffer.sample(32)
    assert sample["next", "reward"].shape == (32, 1) and "advantage" in sample.keys()


def test_state_dict_round_trip_covers_the_archive():
    a, b = _collector(seed=3), _collector(seed=9)
    try:
        for _ in range(3):
            a.step()
        b.load_state_dict(a.state_dict())
        np.testing.assert_array_equal(a.archive.cells, b.archive.cells)
        assert a.archive.snapshots == b.archive.snapshots
        assert (a.frames, a.iterations) == (b.frames, b.iterations)
        x, y = a.step(), b.step()  # same selection RNG: the same cells next
        assert torch.equal(x["start_cell"], y["start_cell"])
        np.testing.assert_array_equal(a.archive.cells, b.archive.cells)
    finally:
        a.shutdown()
        b.shutdown()


def test_set_seed_makes_runs_repeat():
    a, b = _collector(seed=1), _collector(seed=2)
    try:
        assert a.set_seed(7) == 7 and b.set_seed(7) == 7
        for _ in range(2):
            x, y = a.step(), b.step()
            assert torch.equal(x["action"], y["action"])
            assert torch.equal(x["next", "cell"], y["next", "cell"])
    finally:
        a.shutdown()
        b.shutdown()


@pytest.mark.parametrize("workers", [2])
def test_worker_batches_have_the_same_layout(workers):
    c = _collector(num_workers=workers)
    try:
        batch = c.step()
        assert batch["next", "cell"].shape == (6, 25)
        ended = (batch["next", "cell"] == DONE_CELL) & batch["collector", "mask"]
        assert torch.equal(ended, (batch["next", "terminated"].squeeze(-1) & ended))
    finally:
        c.shutdown()


class _LinearRamPolicy(torch.nn.Module):
    """A deterministic learned-policy stand-in: argmax of a linear map of the RAM."""

    def __init__(self, num_actions: int = 18) -> None:
        super().__init__()
        self.linear = torch.nn.Linear(128, num_actions)

    def forward(self, observation: torch.Tensor) -> torch.Tensor:
        return self.linear(observation.float() / 255).argmax(-1)


def _policy(seed):
    torch.manual_seed(seed)
    return TensorDictModule(_LinearRamPolicy(), in_keys=["observation"], out_keys=["action"])


def _acted_as(policy, batch):
    """Whether every step of ``batch`` took the action ``policy`` picks on its observation."""
    mask = batch["collector", "mask"]
    with torch.no_grad():
        picked = policy(batch.select("observation").clone())["action"]
    return torch.equal(batch["action"][mask], picked[mask])


@pytest.mark.parametrize("workers", [1, 2])
def test_a_learned_policy_explores_and_takes_new_weights(workers):
    # in one process the collector's policy is this module, and new weights overwrite it:
    # compare with fresh copies
    c = _collector(num_workers=workers, policy=_policy(0), keep_observations=True)
    try:
        batch = c.step()
        obs_actions = batch["action"][batch["collector", "mask"]]
        assert obs_actions.dtype == torch.int64 and obs_actions.max() < 18
        assert _acted_as(_policy(0), batch)
        # new weights: every worker acts as the new policy does
        c.update_policy_weights_(_policy(1))
        batch = c.step()
        assert _acted_as(_policy(1), batch) and not _acted_as(_policy(0), batch)
    finally:
        c.shutdown()


def test_the_random_policy_has_no_weights_to_update():
    c = _collector()
    try:
        with pytest.raises(RuntimeError, match="repeated-random policy, which has no weights"):
            c.update_policy_weights_()
    finally:
        c.shutdown()


# two workers: slow (make test-slow); their batch layout is checked above
@pytest.mark.parametrize("workers", [1, pytest.param(2, marks=pytest.mark.slow)])
def test_observations_kept_on_request(workers):
    c = _collector(num_workers=workers, keep_observations=True)
    try:
        batch = c.step()
    finally:
        c.shutdown()
    obs, nxt = batch["observation"], batch["next", "observation"]
    assert obs.shape == (6, 25, 128) and obs.dtype == torch.uint8
    mask = batch["collector", "mask"]
    # the root observation of a step is the one that followed the step before
    assert torch.equal(obs[:, 1:][mask[:, 1:]], nxt[:, :-1][mask[:, 1:]])
    # and the cells are the cells of those observations
    cells = MontezumaCells()
    for row in range(6):
        n = int(mask[row].sum())
        assert torch.equal(cells.cells(nxt[row, :n])[: n - 1], batch["next", "cell"][row, : n - 1])
        assert cells.cells(obs[row, :1])[0] == batch["cell"][row, 0]
    default = _collector()
    try:
        assert "observation" not in default.step().keys()
    finally:
        default.shutdown()


def test_a_learned_policys_batches_go_into_torchrls_ppo_loss_unchanged():
    from torch.distributions import Categorical
    from torchrl.modules import ProbabilisticActor, ValueOperator
    from torchrl.objectives import ClipPPOLoss

    class Scaled(torch.nn.Module):
        def __init__(self, out_features):
            super().__init__()
            self.linear = torch.nn.Linear(128, out_features)

        def forward(self, ram):
            return self.linear(ram.float() / 255.0)

    actor = ProbabilisticActor(
        TensorDictModule(Scaled(18), ["observation"], ["logits"]),
        in_keys=["logits"], distribution_class=Categorical, return_log_prob=True,
    )  # fmt: skip
    critic = ValueOperator(Scaled(1), in_keys=["observation"])
    c = _collector(policy=actor)  # no keep_observations: the actor reads them, so they come
    try:
        batch = c.step().exclude("stats")
    finally:
        c.shutdown()
    assert {"observation", "logits", "action_log_prob", "done"} <= set(batch.keys())
    assert ("next", "observation") in batch.keys(True)
    loss = ClipPPOLoss(actor, critic)
    with torch.no_grad():
        GAE(gamma=0.99, lmbda=0.95, value_network=critic)(batch)
    mask = batch["collector", "mask"]
    out = loss(batch[mask])
    total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
    assert torch.isfinite(total)
    total.backward()
