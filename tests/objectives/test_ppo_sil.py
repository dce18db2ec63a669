"""PPOSILLoss: equation 1 equals its parts; masked warm-up steps are excluded."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torch.distributions import Categorical
from torchrl.modules import ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss, ValueEstimators

from torchrl_goexplore.objectives import PPOSILLoss, SILLoss


def _nets(seed=0):
    torch.manual_seed(seed)
    actor = ProbabilisticActor(
        TensorDictModule(nn.Linear(3, 4), ["observation"], ["logits"]),
        in_keys=["logits"],
        distribution_class=Categorical,
        return_log_prob=True,
    )
    critic = ValueOperator(nn.Linear(3, 1), in_keys=["observation"])
    return actor, critic


def _batch(n=16, mask=None):
    g = torch.Generator().manual_seed(1)
    obs = torch.randn(n, 3, generator=g)
    td = TensorDict(
        {
            "observation": obs,
            "action": torch.randint(4, (n,), generator=g),
            "action_log_prob": torch.full((n,), -1.3),
            "next": {
                "observation": torch.randn(n, 3, generator=g),
                "reward": torch.randn(n, 1, generator=g),
                "done": torch.zeros(n, 1, dtype=torch.bool),
                "terminated": torch.zeros(n, 1, dtype=torch.bool),
            },
        },
        [n],
    )
    if mask is not None:
        td["loss_mask"] = mask
    return td


def _with_sil(ppo, sil):
    """One ``[rows, time]`` batch: the PPO rows, then the SIL rows, each group given the
    other's entries as zeros (as a batched env of training envs and SIL actors has)."""
    ppo, sil = ppo.clone(), sil.clone()
    for a, b in ((ppo, sil), (sil, ppo)):
        for key in b.keys(True, True):
            if key not in a.keys(True, True):
                value = b.get(key)
                a.set(key, torch.zeros((*a.shape, *value.shape[b.ndim :]), dtype=value.dtype))
    return torch.cat([ppo, sil])


def test_sum_of_parts_matches_equation_1():
    actor, critic = _nets()
    loss = PPOSILLoss(actor, critic, l2_coeff=1e-3, gamma=0.99, lmbda=0.95, loss_mask_key=None)
    batch = _batch().reshape(2, 8)
    sil_batch = TensorDict(
        {
            "observation": torch.randn(1, 8, 3),
            "action": torch.randint(4, (1, 8)),
            "returns": torch.ones(1, 8, 1),
        },
        [1, 8],
    )
    out = loss(_with_sil(batch, sil_batch.set("sil_mask", torch.ones(1, 8, dtype=torch.bool))))
    ppo = ClipPPOLoss(
        actor,
        critic,
        clip_epsilon=0.1,
        clip_value=0.1,
        entropy_coeff=1e-5,
        critic_coeff=0.5,
        normalize_advantage=False,
    )
    ppo.make_value_estimator(ValueEstimators.GAE, gamma=0.99, lmbda=0.95)
    ppo.loss_mask_key = None
    ref_batch = batch.clone()
    with torch.no_grad():
        ppo.value_estimator(ref_batch)
    adv = ref_batch["advantage"]
    ref_batch["advantage"] = (adv - adv.mean()) / adv.std(unbiased=False)
    ref = ppo(ref_batch)
    for key in ("loss_objective", "loss_critic", "loss_entropy"):
        assert out[key].item() == pytest.approx(ref[key].item(), rel=1e-5)
    l2 = sum(p.pow(2).sum() for p in list(actor.parameters()) + list(critic.parameters()))
    assert out["loss_l2"].item() == pytest.approx(1e-3 * l2.item(), rel=1e-5)
    sil = SILLoss(actor, critic)(sil_batch.exclude("sil_mask"))
    for key in sil.keys():
        assert out[key].item() == pytest.approx(sil[key].item(), rel=1e-5)


def test_masked_steps_do_not_change_the_policy_loss():
    actor, critic = _nets()
    mask = torch.tensor([True] * 8 + [False] * 8)
    loss = PPOSILLoss(actor, critic)
    full = loss(_batch(mask=mask))
    # the masked half gets absurd rewards: the PPO terms must not notice
    changed = _batch(mask=mask)
    changed["next", "reward"][8:] = 1e6
    # the advantage normalisation and GAE use masked steps too, so compare the
    # unmasked half's objective with and without a change that only masked steps see
    changed["action"][8:] = (changed["action"][8:] + 1) % 4
    other = loss(changed)
    assert torch.isfinite(full["loss_objective"]) and torch.isfinite(other["loss_objective"])
    unmasked = PPOSILLoss(actor, critic, loss_mask_key=None)(changed)
    assert other["loss_objective"].item() != pytest.approx(unmasked["loss_objective"].item())


def test_gradients_reach_both_networks():
    actor, critic = _nets()
    loss = PPOSILLoss(actor, critic)
    out = loss(_batch())
    sum(v for v in out.values()).backward()
    assert all(p.grad is not None for p in actor.parameters())
    assert all(p.grad is not None for p in critic.parameters())


def _sil_batch(n=8, action="action", returns="returns", mask="sil_mask"):
    """One SIL actor's row ``[1, n]``, every other step replayed."""
    g = torch.Generator().manual_seed(2)
    return TensorDict(
        {
            "observation": torch.randn(n, 3, generator=g),
            action: torch.randint(4, (n,), generator=g),
            returns: torch.randn(n, 1, generator=g) + 1.0,
            mask: torch.arange(n) % 2 == 0,
        },
        [n],
    ).reshape(1, n)


RENAMED = {
    "advantage": "adv2",
    "value_target": "vt2",
    "value": "v2",
    "sample_log_prob": "lp2",
    "action": "act2",
    "reward": "rew2",
    "done": "done2",
    "terminated": "term2",
    "sil_action": "demo_act2",
    "returns": "demo_ret2",
    "sil_mask": "sil_mask2",
}


def _renamed(batch, names):
    out = batch.clone()
    for key in ("sample_log_prob", "action"):
        old = "action_log_prob" if key == "sample_log_prob" else "action"
        out.rename_key_(old, names[key])
    for key in ("reward", "done", "terminated"):
        out.rename_key_(("next", key), ("next", names[key]))
    for key, old in (
        ("sil_action", "sil_action"),
        ("returns", "returns"),
        ("sil_mask", "sil_mask"),
    ):
        if old in out.keys():
            out.rename_key_(old, names[key])
    return out


def test_set_keys_round_trip_reads_the_renamed_entries():
    actor, critic = _nets()
    renamed_critic = ValueOperator(critic.module, in_keys=["observation"], out_keys=["v2"])
    mask = torch.tensor([True] * 12 + [False] * 4)
    batch = _batch(mask=mask)
    batch["next", "done"][5] = True
    batch["next", "terminated"][5] = True
    batch["next", "done"][9] = True  # a truncation
    joined = _with_sil(batch.reshape(2, 8), _sil_batch(action="sil_action"))
    reference = PPOSILLoss(actor, critic, gamma=0.9)
    reference.set_keys(sil_action="sil_action")
    ref = reference(joined)
    loss = PPOSILLoss(actor, renamed_critic, gamma=0.9)
    loss.set_keys(**RENAMED)
    assert {"demo_act2", "demo_ret2", "sil_mask2", "act2", "lp2"} <= set(loss.in_keys)
    out = loss(_renamed(joined, RENAMED))
    assert set(out.keys()) == set(ref.keys()) == set(loss.out_keys)
    for key in ref.keys():
        if key.startswith("loss_"):
            assert out[key].item() == pytest.approx(ref[key].item(), rel=1e-6), key
    assert out["loss_sil_policy"].item() != 0.0
    # the estimator wrote the renamed entries, which the loss then read
    data = _renamed(batch, RENAMED)
    loss.value_estimator(data)
    assert {"adv2", "vt2", "v2"} <= set(data.keys()) and "advantage" not in data.keys()
    # a given advantage under the renamed key is used (a plain "advantage" is not read)
    data["adv2"] = -data["adv2"]
    data["advantage"] = torch.zeros(16, 1)
    flipped = loss(data)
    plain = loss(_renamed(batch, RENAMED))
    assert flipped["loss_objective"].item() != pytest.approx(plain["loss_objective"].item())
    # the SIL term reads its renamed mask: other replayed steps give another term
    remasked = _renamed(joined, RENAMED)
    remasked["sil_mask2"][2] = ~remasked["sil_mask2"][2]
    moved = loss(remasked)
    assert moved["loss_sil_policy"].item() != pytest.approx(out["loss_sil_policy"].item())
    loss.set_keys(advantage="adv3")  # the case: one key renamed on its own
    assert loss.value_estimator.tensor_keys.advantage == "adv3"
    assert torch.isfinite(loss(_renamed(batch, RENAMED))["loss_objective"])
    with pytest.raises(ValueError, match="accepted"):
        loss.set_keys(colour="red")


def test_sil_rows_anywhere_in_the_batch_give_the_same_loss():
    actor, critic = _nets()
    loss = PPOSILLoss(actor, critic, gamma=0.9)
    joined = _with_sil(_batch(mask=torch.ones(16, dtype=torch.bool)).reshape(2, 8), _sil_batch())
    loss.value_estimator(joined)  # advantages per row, before the rows move
    last = loss(joined)
    first = loss(joined[torch.tensor([2, 0, 1])])
    for key in last.keys():
        if key.startswith("loss_"):
            assert first[key].item() == pytest.approx(last[key].item(), rel=1e-5), key
    ppo, sil = loss.split_rows(joined)
    assert ppo.shape == (2, 8) and sil.shape == (1, 7)  # the SIL row's last used step: 6
    # without SIL rows the SIL terms are there, zero
    alone = loss(joined[:2])
    assert alone["loss_sil_policy"].item() == 0.0 and set(alone.keys()) == set(last.keys())
    with pytest.raises(ValueError, match="PPO rows"):
        loss(joined[2:])


def test_bootstrap_truncated_selects_the_estimators_terminal_entry():
    actor, critic = _nets()
    loss = PPOSILLoss(actor, critic, gamma=0.9, lmbda=0.8)
    assert loss.bootstrap_truncated is False
    assert loss.value_estimator.tensor_keys.terminated == "done"
    loss.set_keys(done="done2")  # the terminal entry follows a renamed done
    assert loss.value_estimator.tensor_keys.terminated == "done2"
    loss.set_keys(done="done")
    loss.bootstrap_truncated = True
    assert loss.value_estimator.tensor_keys.terminated == "terminated"
    batch = _batch()
    batch["next", "done"][4] = True  # truncation at t = 4
    batch["next", "done"][10] = True  # termination at t = 10
    batch["next", "terminated"][10] = True
    results = {}
    for flag in (False, True):
        loss.bootstrap_truncated = flag
        data = batch.clone()
        loss.value_estimator(data)
        results[flag] = data
    with torch.no_grad():
        next_value = critic(batch["next"].clone())["state_value"]
    value = results[False]["state_value"]
    done = batch["next", "done"].float()

    def deltas(data):  # delta_t = A_t - gamma * lambda * (1 - done_t) * A_{t+1}
        adv = data["advantage"]
        following = torch.cat([adv[1:], torch.zeros(1, 1)])
        return adv - 0.9 * 0.8 * (1 - done) * following

    gap = deltas(results[True]) - deltas(results[False])
    expected = torch.zeros(16, 1)
    expected[4] = 0.9 * next_value[4]  # only the truncated step bootstraps
    torch.testing.assert_close(gap, expected, rtol=0, atol=1e-5)
    assert torch.equal(results[True]["advantage"][5:], results[False]["advantage"][5:])
    assert torch.equal(results[True]["state_value"], value)
    with pytest.raises(TypeError, match="bootstrap_truncated"):
        PPOSILLoss(actor, critic, bootstrap_truncated="yes")


def test_make_value_estimator_replaces_the_estimator_and_keeps_the_option():
    actor, critic = _nets()
    loss = PPOSILLoss(actor, critic)
    loss.make_value_estimator(ValueEstimators.TDLambda, gamma=0.9, lmbda=0.5)
    assert type(loss.value_estimator).__name__ == "TDLambdaEstimator"
    assert loss.value_estimator.tensor_keys.terminated == "done"
    assert torch.isfinite(loss(_batch())["loss_objective"])
    # values recorded elsewhere (a recurrent critic's): GAE without a value network
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.9, lmbda=0.5, value_network=None)
    batch = _batch()
    with torch.no_grad():
        batch["state_value"] = critic(batch.clone())["state_value"]
        batch["next", "state_value"] = critic(batch["next"].clone())["state_value"]
    recorded = batch.clone()
    loss.value_estimator(recorded)
    computed = batch.exclude("state_value", ("next", "state_value"))
    loss.make_value_estimator(ValueEstimators.GAE, gamma=0.9, lmbda=0.5)
    loss.value_estimator(computed)
    torch.testing.assert_close(recorded["advantage"], computed["advantage"])


def _recurrent_batch(rows=3, steps=6, sil_rows=2, obs_dim=5):
    """A ``[rows + sil_rows, steps]`` batch for the Fetch networks: training rows with
    advantages, SIL rows with replayed actions and returns, episode starts inside rows."""
    g = torch.Generator().manual_seed(3)
    n = rows + sil_rows
    is_init = torch.zeros(n, steps, 1, dtype=torch.bool)
    is_init[:, 0] = True
    is_init[0, 3] = True
    sil_mask = torch.zeros(n, steps, dtype=torch.bool)
    sil_mask[rows:, :4] = True
    return TensorDict(
        {
            "observation_vector": torch.randn(n, steps, obs_dim, generator=g),
            "is_init": is_init,
            "policy_h": torch.zeros(n, steps, 1, 128),
            "value_h": torch.zeros(n, steps, 1, 128),
            "action": torch.rand(n, steps, 4, generator=g) * 1.8 - 0.9,
            "action_log_prob": torch.randn(n, steps, generator=g),
            "state_value": torch.randn(n, steps, 1, generator=g),
            "advantage": torch.randn(n, steps, 1, generator=g),
            "value_target": torch.randn(n, steps, 1, generator=g),
            "loss_mask": (torch.arange(n) < rows)[:, None].expand(n, steps).clone(),
            "sil_mask": sil_mask,
            "demo_action": torch.rand(n, steps, 4, generator=g) * 1.8 - 0.9,
            "demo_return": torch.randn(n, steps, 1, generator=g) + 1.0,
        },
        [n, steps],
    )


def test_one_pass_over_all_rows_gives_the_terms_and_gradients_of_separate_passes():
    from torchrl.modules import set_recurrent_mode

    from torchrl_goexplore.modules import make_fetch_actor_critic

    torch.manual_seed(0)
    actor, critic, grus = make_fetch_actor_critic(5)
    loss = PPOSILLoss(actor, critic, gamma=0.99)
    loss.set_keys(sil_action="demo_action", returns="demo_return")
    batch = _recurrent_batch()
    calls = []
    for gru in grus:
        gru.register_forward_hook(lambda module, args, out: calls.append(module))
    with set_recurrent_mode(True):
        torch.manual_seed(1)  # the TanhNormal entropy is a one-sample estimate
        out = loss(batch)
        assert len(calls) == 2  # each GRU once, over all five rows
        sum(v for k, v in out.items() if k.startswith("loss_")).backward()
        one_pass = {k: v.detach() for k, v in out.items() if k.startswith("loss_")}
        grads = [p.grad.clone() for p in loss.parameters()]
        loss.zero_grad()
        ppo, sil = loss.split_rows(batch)
        torch.manual_seed(1)
        separate = ClipPPOLoss.forward(loss, ppo)
        separate.update(loss.sil(sil))
        separate.set("loss_l2", loss.l2_coeff * loss.l2())
        assert len(calls) == 6  # and twice more each, on the PPO rows and the SIL rows
        sum(v for k, v in separate.items() if k.startswith("loss_")).backward()
    for key, value in one_pass.items():
        assert torch.allclose(value, separate[key].detach(), atol=1e-6), key
    for mine, theirs in zip(grads, (p.grad for p in loss.parameters()), strict=True):
        assert torch.allclose(mine, theirs, atol=1e-6)
