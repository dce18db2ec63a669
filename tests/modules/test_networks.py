"""Robustification networks: shapes, and step-by-step GRU == recurrent mode over a sequence."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import step_mdp
from torchrl.modules import set_recurrent_mode

from torchrl_goexplore.modules import (
    AtariTorso,
    make_atari_actor_critic,
    make_fetch_actor_critic,
    make_mlp_gaussian_actor_critic,
)


def test_atari_torso_layers_follow_the_paper():
    torso = AtariTorso(channels=12)
    convs = [m for m in torso.conv if isinstance(m, torch.nn.Conv2d)]
    assert [(c.out_channels, c.kernel_size[0], c.stride[0]) for c in convs] == [
        (64, 8, 4),
        (128, 4, 2),
        (128, 3, 1),
    ]
    assert torso.fc[0].out_features == 800 and isinstance(torso.fc[1], torch.nn.LayerNorm)


def test_atari_actor_critic_share_torso_and_write_hidden_state():
    actor, critic, gru = make_atari_actor_critic(18, hidden=32)
    td = TensorDict(
        {
            "pixels": torch.randint(0, 256, (3, 12, 105, 80), dtype=torch.uint8),
            "is_init": torch.ones(3, 1, dtype=torch.bool),
        },
        [3],
    )
    out = critic(actor(td))
    assert out["logits"].shape == (3, 18) and out["state_value"].shape == (3, 1)
    assert ("next", "recurrent_state") in out.keys(True)
    shared = {id(p) for p in actor.parameters()} & {id(p) for p in critic.parameters()}
    assert len(shared) > 0  # torso and GRU are shared


def test_fetch_gru_step_by_step_equals_recurrent_mode():
    torch.manual_seed(0)
    actor, critic, grus = make_fetch_actor_critic(10)
    steps = 6
    obs = torch.randn(2, steps, 10)
    is_init = torch.zeros(2, steps, 1, dtype=torch.bool)
    is_init[:, 0] = True
    # step by step, carrying the hidden state (as during demo warm-up)
    td = TensorDict({"observation_vector": obs[:, 0], "is_init": is_init[:, 0]}, [2])
    values = []
    for t in range(steps):
        td["observation_vector"] = obs[:, t]
        td["is_init"] = is_init[:, t]
        td = critic(td)
        values.append(td["state_value"])
        td = step_mdp(td, keep_other=True)
    stepwise = torch.stack(values, 1)
    seq = TensorDict({"observation_vector": obs, "is_init": is_init}, [2, steps])
    with set_recurrent_mode(True):
        recurrent = critic(seq)["state_value"]
    assert torch.allclose(stepwise, recurrent, atol=1e-5)
    # the hidden state matters: a fresh state at every step gives other values
    fresh = critic(TensorDict({"observation_vector": obs[:, -1], "is_init": is_init[:, 0]}, [2]))
    assert not torch.allclose(fresh["state_value"], stepwise[:, -1])


def test_bad_sizes():
    with pytest.raises(ValueError, match="num_actions"):
        make_atari_actor_critic(0)
    with pytest.raises(ValueError, match="obs_dim"):
        make_fetch_actor_critic(0)
    with pytest.raises(ValueError, match="init_scale"):
        make_fetch_actor_critic(10, init_scale=0.0)


@pytest.mark.parametrize("init_scale", [1.0, 0.3])
def test_fetch_actor_scale_starts_at_init_scale(init_scale):
    torch.manual_seed(0)
    actor, _, _ = make_fetch_actor_critic(10, init_scale=init_scale)
    head = actor.module[0][-1].module[0]  # Linear(128, 2 * action_dim)
    torch.nn.init.zeros_(head.weight)
    torch.nn.init.zeros_(head.bias)
    td = TensorDict(
        {"observation_vector": torch.randn(5, 10), "is_init": torch.ones(5, 1, dtype=torch.bool)},
        [5],
    )
    td = actor(td)
    torch.testing.assert_close(td["scale"], torch.full((5, 4), init_scale))
    torch.testing.assert_close(td["loc"], torch.zeros(5, 4))


def _reference_torso(torso, pixels):
    """The torso computed in plain NCHW float32, layer by layer."""
    x = pixels.float() / 255.0
    for layer in torso.conv:
        x = layer(x.contiguous()) if isinstance(layer, torch.nn.Conv2d) else layer(x)
    return torso.fc(x)


def test_channels_last_torso_matches_the_plain_computation():
    torch.manual_seed(0)
    torso = AtariTorso(channels=4, hidden=32, widths=(8, 16, 16))
    assert torso.conv[0].weight.is_contiguous(memory_format=torch.channels_last)
    pixels = torch.randint(0, 256, (5, 4, 105, 80), dtype=torch.uint8)
    with torch.no_grad():
        assert torch.allclose(torso(pixels), _reference_torso(torso, pixels), atol=1e-5)


def test_bfloat16_convolutions_stay_close_to_float32_and_train():
    torch.manual_seed(0)
    exact = AtariTorso(channels=4, hidden=32, widths=(8, 16, 16))
    fast = AtariTorso(channels=4, hidden=32, widths=(8, 16, 16), conv_dtype=torch.bfloat16)
    fast.load_state_dict(exact.state_dict())
    pixels = torch.randint(0, 256, (6, 4, 105, 80), dtype=torch.uint8)
    out = fast(pixels)
    assert out.dtype == torch.float32
    with torch.no_grad():
        reference = exact(pixels)
    assert (out - reference).abs().max() < 0.05 * reference.abs().max()
    out.square().mean().backward()
    grad = fast.conv[0].weight.grad
    assert grad is not None and grad.dtype == torch.float32 and grad.abs().sum() > 0


def test_unknown_conv_dtype_is_refused():
    with pytest.raises(ValueError, match="conv_dtype"):
        AtariTorso(channels=4, conv_dtype=torch.float16)


def test_fast_bfloat16_is_false_where_bfloat16_would_be_emulated(monkeypatch):
    from torchrl_goexplore.modules.policies import fast_bfloat16

    assert fast_bfloat16("meta") is False
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert fast_bfloat16("cuda") is False
    monkeypatch.setattr(torch.backends.mkldnn, "is_available", lambda: False)
    assert fast_bfloat16("cpu") is False


def test_mlp_gaussian_actor_critic_is_feed_forward_with_a_state_independent_scale():
    torch.manual_seed(0)
    actor, critic = make_mlp_gaussian_actor_critic(10, 4, hidden=16, init_scale=0.3)
    linears = [m for m in actor.modules() if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(10, 16), (16, 16), (16, 4)]
    td = critic(actor(TensorDict({"observation_vector": torch.randn(5, 10)}, [5])))
    assert td["action"].shape == (5, 4) and td["state_value"].shape == (5, 1)
    # one scale for every state, init_scale at the start; the mean starts near 0
    torch.testing.assert_close(td["scale"], torch.full((5, 4), 0.3))
    assert float(td["loc"].detach().abs().max()) < 0.1
    assert not any(
        k[0].startswith("recurrent") for k in td.keys(True, True) if isinstance(k, tuple)
    )
    scale_params = [n for n, _ in actor.named_parameters() if "state_independent_scale" in n]
    assert len(scale_params) == 1
    with pytest.raises(ValueError, match="hidden"):
        make_mlp_gaussian_actor_critic(10, 4, hidden=0)
    with pytest.raises(ValueError, match="init_scale"):
        make_mlp_gaussian_actor_critic(10, 4, init_scale=0.0)
