"""SILLoss against a hand computation of equations 8-10."""

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torch import nn
from torch.distributions import Categorical
from torchrl.modules import ProbabilisticActor, ValueOperator

from torchrl_goexplore.objectives import SILLoss


def _modules():
    torch.manual_seed(0)
    logits = nn.Linear(3, 4)
    value = nn.Linear(3, 1)
    actor = ProbabilisticActor(
        TensorDictModule(logits, ["observation"], ["logits"]),
        in_keys=["logits"],
        distribution_class=Categorical,
    )
    return actor, ValueOperator(value, in_keys=["observation"]), logits, value


def test_terms_match_hand_computation():
    actor, critic, logits_net, value_net = _modules()
    loss = SILLoss(actor, critic, sil_coef=0.1, value_coef=0.01, entropy_coef=1e-5)
    obs = torch.randn(6, 3)
    action = torch.tensor([0, 1, 2, 3, 1, 0])
    returns = torch.tensor([[2.0], [-5.0], [0.5], [3.0], [-1.0], [1.5]])
    out = loss(TensorDict({"observation": obs, "action": action, "returns": returns}, [6]))
    with torch.no_grad():
        dist = Categorical(logits=logits_net(obs))
        v = value_net(obs)
        adv = (returns - v).clamp(min=0)
        pg = -(dist.log_prob(action).unsqueeze(-1) * adv).mean()
        vf = 0.5 * (adv**2).mean()
        ent = dist.entropy().mean()
    assert out["loss_sil_policy"].item() == pytest.approx(0.1 * pg.item(), rel=1e-5)
    assert out["loss_sil_value"].item() == pytest.approx(0.1 * 0.01 * vf.item(), rel=1e-5)
    assert out["loss_sil_entropy"].item() == pytest.approx(-0.1 * 1e-5 * ent.item(), rel=1e-5)


def test_only_better_than_value_returns_contribute_and_gradients_flow():
    actor, critic, logits_net, value_net = _modules()
    loss = SILLoss(actor, critic)
    obs = torch.randn(4, 3)
    with torch.no_grad():
        low = value_net(obs) - 10.0  # every return below the value: no imitation
    data = TensorDict(
        {"observation": obs, "action": torch.zeros(4, dtype=torch.long), "returns": low}, [4]
    )
    out = loss(data)
    assert out["loss_sil_policy"].item() == 0.0 and out["loss_sil_value"].item() == 0.0
    data["returns"] = low + 20.0
    out = loss(data)
    total = out["loss_sil_policy"] + out["loss_sil_value"]
    total.backward()
    grads = [p.grad for p in loss.parameters() if p.grad is not None]
    assert grads and any(g.abs().sum() > 0 for g in grads)


def test_keys_are_configurable_and_bad_weights_rejected():
    actor, critic, _, _ = _modules()
    loss = SILLoss(actor, critic)
    loss.set_keys(returns="R")
    obs = torch.randn(2, 3)
    out = loss(
        TensorDict({"observation": obs, "action": torch.tensor([1, 2]), "R": torch.ones(2, 1)}, [2])
    )
    assert torch.isfinite(out["loss_sil_policy"])
    with pytest.raises(ValueError, match="value_coef"):
        SILLoss(actor, critic, value_coef=-1)


def test_mask_key_restricts_the_averages_to_masked_steps():
    actor, critic, _, _ = _modules()
    obs = torch.randn(6, 3)
    action = torch.tensor([0, 1, 2, 3, 1, 0])
    returns = torch.full((6, 1), 4.0)
    mask = torch.tensor([True, False, True, True, False, False])
    data = TensorDict(
        {"observation": obs, "action": action, "returns": returns, "sil_mask": mask}, [6]
    )
    masked = SILLoss(actor, critic)(data)  # the mask entry counts when the batch holds it
    subset = SILLoss(actor, critic)(data[mask].exclude("sil_mask"))
    for key in masked.keys():
        assert masked[key].item() == pytest.approx(subset[key].item(), rel=1e-5)
    unmasked = SILLoss(actor, critic)(data.exclude("sil_mask"))
    assert unmasked["loss_sil_value"].item() != pytest.approx(masked["loss_sil_value"].item())
    renamed = SILLoss(actor, critic)
    renamed.set_keys(mask="valid")  # the mask is an accepted key: a renamed one is read
    out = renamed(data.rename_key_("sil_mask", "valid"))
    for key in masked.keys():
        assert out[key].item() == pytest.approx(masked[key].item(), rel=1e-5)
    with pytest.raises(TypeError):
        SILLoss(actor, critic, mask_key="sil_mask")  # keys are set with set_keys
