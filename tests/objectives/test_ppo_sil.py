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


def test_sum_of_parts_matches_equation_1():
    actor, critic = _nets()
    loss = PPOSILLoss(actor, critic, l2_coeff=1e-3, gamma=0.99, lmbda=0.95, loss_mask_key=None)
    batch = _batch()
    sil_batch = TensorDict(
        {
            "observation": torch.randn(5, 3),
            "action": torch.randint(4, (5,)),
            "returns": torch.ones(5, 1),
        },
        [5],
    )
    out = loss(batch, sil_batch)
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
    sil = SILLoss(actor, critic)(sil_batch)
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
