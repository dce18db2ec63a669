"""Repeated-random exploration policies."""

from __future__ import annotations

import pytest
import torch
from tensordict import TensorDict

from torchrl_goexplore.explore import RepeatedRandomContinuousPolicy, RepeatedRandomDiscretePolicy


def _run(policy, batch, steps):
    td = TensorDict({}, [batch])
    actions = []
    for _ in range(steps):
        td = policy(td)
        actions.append(td["action"].clone())
        td = TensorDict({"prev_action": td["prev_action"]}, [batch])
    return torch.stack(actions)  # [steps, batch, ...]


@pytest.mark.parametrize("num_actions", [2, 18, 1000])
def test_discrete_repeat_fraction(num_actions):
    p = 0.95
    gen = torch.Generator().manual_seed(0)
    policy = RepeatedRandomDiscretePolicy(num_actions, p, batch_size=500, generator=gen)
    actions = _run(policy, 500, 200)
    same = (actions[1:] == actions[:-1]).double().mean().item()
    # an action is kept with probability p, or redrawn and equal by chance
    expected = p + (1 - p) / num_actions
    assert abs(same - 0.95) < 0.02 + 1 / num_actions
    assert abs(same - expected) < 0.005


def test_discrete_run_lengths_are_geometric():
    gen = torch.Generator().manual_seed(1)
    policy = RepeatedRandomDiscretePolicy(1000, 0.9, batch_size=200, generator=gen)
    actions = _run(policy, 200, 400)
    changes = (actions[1:] != actions[:-1]).sum().item()
    mean_run = actions[1:].numel() / changes
    assert mean_run == pytest.approx(1 / (1 - 0.9 + 0.1 / 1000), rel=0.05)


def test_discrete_actions_uniform():
    n = 18
    gen = torch.Generator().manual_seed(2)
    policy = RepeatedRandomDiscretePolicy(n, 0.0, batch_size=1000, generator=gen)
    actions = _run(policy, 1000, 100)
    assert actions.dtype == torch.int64
    assert actions.min() >= 0 and actions.max() < n
    counts = torch.bincount(actions.flatten(), minlength=n).double()
    expected = actions.numel() / n
    chi2 = ((counts - expected) ** 2 / expected).sum().item()
    assert chi2 < 45  # 17 degrees of freedom: p < 1e-3 above 40.8
    assert (counts / expected - 1).abs().max() < 0.05
    # with repeat_prob=0 consecutive actions are independent
    same = (actions[1:] == actions[:-1]).double().mean().item()
    assert same == pytest.approx(1 / n, abs=0.005)


def test_discrete_writes_keys_and_is_reproducible():
    def make():
        return RepeatedRandomDiscretePolicy(
            6, batch_size=4, generator=torch.Generator().manual_seed(3)
        )

    td = make()(TensorDict({}, [4]))
    assert td["action"].shape == (4,) and torch.equal(td["action"], td["prev_action"])
    assert torch.equal(_run(make(), 4, 50), _run(make(), 4, 50))
    policy = make()
    assert policy.in_keys == ["prev_action"] and policy.out_keys == ["action", "prev_action"]
    # custom keys
    custom = RepeatedRandomDiscretePolicy(6, action_key="a", prev_action_key="pa")
    out = custom(TensorDict({}, [1]))
    assert set(out.keys()) == {"a", "pa"}


def test_discrete_keeps_prev_action_from_tensordict():
    gen = torch.Generator().manual_seed(4)
    policy = RepeatedRandomDiscretePolicy(1000, 0.95, batch_size=2000, generator=gen)
    prev = torch.full((2000,), 7)
    out = policy(TensorDict({"prev_action": prev}, [2000]))
    kept = (out["action"] == 7).double().mean().item()
    assert kept == pytest.approx(0.95, abs=0.015)


def test_discrete_unbatched_tensordict():
    policy = RepeatedRandomDiscretePolicy(5, generator=torch.Generator().manual_seed(0))
    out = policy(TensorDict({}, []))
    assert out["action"].shape == ()
    out = policy(TensorDict({"prev_action": out["prev_action"]}, []))
    assert out["action"].shape == ()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"num_actions": 0},
        {"num_actions": 4, "repeat_prob": 1.0},
        {"num_actions": 4, "repeat_prob": -0.1},
    ],
)
def test_discrete_invalid_args(kwargs):
    with pytest.raises(ValueError):
        RepeatedRandomDiscretePolicy(**kwargs)


def test_continuous_actions_in_range_and_repeat_fraction():
    gen = torch.Generator().manual_seed(5)
    policy = RepeatedRandomContinuousPolicy(4, 0.9, std=2.0, batch_size=500, generator=gen)
    actions = _run(policy, 500, 200)
    assert actions.shape == (200, 500, 4) and actions.dtype == torch.float32
    assert actions.min() >= -1.0 and actions.max() <= 1.0
    same = (actions[1:] == actions[:-1]).all(-1).double().mean().item()
    assert same == pytest.approx(0.9, abs=0.01)
    # the whole action vector is held or redrawn together
    partial = (actions[1:] == actions[:-1]).any(-1) & ~(actions[1:] == actions[:-1]).all(-1)
    assert not partial.any()


def test_continuous_distribution_is_tanh_gaussian():
    gen = torch.Generator().manual_seed(6)
    policy = RepeatedRandomContinuousPolicy(3, 0.0, std=0.5, batch_size=20000, generator=gen)
    a = policy(TensorDict({}, [20000]))["action"]
    raw = torch.atanh(a.double().clamp(-0.999999, 0.999999))
    assert raw.mean().item() == pytest.approx(0.0, abs=0.02)
    assert raw.std().item() == pytest.approx(0.5, rel=0.03)
    wide = RepeatedRandomContinuousPolicy(3, 0.0, std=2.0, batch_size=20000, generator=gen)
    b = wide(TensorDict({}, [20000]))["action"]
    assert b.abs().mean() > a.abs().mean()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"action_dim": 0},
        {"action_dim": 4, "std": 0.0},
        {"action_dim": 4, "std": -1.0},
        {"action_dim": 4, "repeat_prob": 1.0},
        {"action_dim": 4, "repeat_prob": 2.0},
    ],
)
def test_continuous_invalid_args(kwargs):
    with pytest.raises(ValueError):
        RepeatedRandomContinuousPolicy(**kwargs)


def test_discrete_policy_writes_one_hot_actions_and_keeps_the_index():
    policy = RepeatedRandomDiscretePolicy(
        6, 0.5, 8, torch.Generator().manual_seed(0), one_hot_dtype=torch.bool
    )
    td = policy(TensorDict({}, [8]))
    assert td["action"].shape == (8, 6) and td["action"].dtype == torch.bool
    assert torch.equal(td["action"].long().argmax(-1), td["prev_action"])
    assert (td["action"].sum(-1) == 1).all()


def test_continuous_policy_maps_onto_the_bounds():
    low, high = torch.tensor([0.0, -3.0]), torch.tensor([2.0, -1.0])
    policy = RepeatedRandomContinuousPolicy(
        2, 0.0, batch_size=500, generator=torch.Generator().manual_seed(0), bounds=(low, high)
    )
    action = policy(TensorDict({}, [500]))["action"]
    assert ((action >= low) & (action <= high)).all()
    # both ends are reached (tanh of N(0, 4) saturates), so the whole range is used
    assert torch.allclose(action.min(0).values, low, atol=1e-2)
    assert torch.allclose(action.max(0).values, high, atol=1e-2)


def test_continuous_policy_refuses_bad_bounds():
    with pytest.raises(ValueError, match="bounds"):
        RepeatedRandomContinuousPolicy(2, bounds=(torch.ones(2), torch.zeros(2)))
