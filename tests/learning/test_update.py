"""learning.update: the thread limit of collection, loading the learner from a checkpoint,
the GAE estimator's options."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.modules import MLP, ValueOperator

from torchrl_goexplore.learning import PPOConfig, make_loss
from torchrl_goexplore.learning.update import load_learner_state, next_batch
from torchrl_goexplore.modules import make_mlp_actor_critic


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


def test_load_learner_state_restores_weights_and_optimizer_at_the_new_rate():
    def learner(seed):
        torch.manual_seed(seed)
        actor, critic = torch.nn.Linear(3, 2), torch.nn.Linear(3, 1)
        params = list(actor.parameters()) + list(critic.parameters())
        return actor, critic, torch.optim.Adam(params, lr=1e-3)

    actor, critic, optimizer = learner(0)
    loss = actor(torch.ones(1, 3)).sum() + critic(torch.ones(1, 3)).sum()
    loss.backward()
    optimizer.step()
    state = {
        "actor": actor.state_dict(),
        "critic": critic.state_dict(),
        "optimizer": optimizer.state_dict(),
    }
    other_actor, other_critic, other_optimizer = learner(1)
    load_learner_state(state, other_actor, other_critic, other_optimizer, lr=5e-4)
    assert torch.equal(other_actor.weight, actor.weight)
    assert torch.equal(other_critic.bias, critic.bias)
    assert other_optimizer.state_dict()["state"][0]["step"] == 1
    assert [g["lr"] for g in other_optimizer.param_groups] == [5e-4]


def test_vectorized_gae_is_an_option_close_to_the_loop():
    torch.manual_seed(0)
    actor, _ = make_mlp_actor_critic(3, 2)
    critic = ValueOperator(MLP(out_features=1, num_cells=[8]), in_keys=["observation"])
    rows, steps = 3, 300
    done = torch.rand(rows, steps, 1) < 0.02
    batch = TensorDict(
        {
            "state_value": torch.randn(rows, steps, 1),
            ("next", "state_value"): torch.randn(rows, steps, 1),
            ("next", "reward"): (torch.rand(rows, steps, 1) < 0.1).float(),
            ("next", "done"): done,
            ("next", "terminated"): done,
        },
        [rows, steps],
    )
    advantages = {}
    for vectorized in (False, True):
        loss = make_loss(actor, critic, PPOConfig(gamma=0.99, vectorized_gae=vectorized))
        assert loss.value_estimator.vectorized is vectorized
        advantages[vectorized] = loss.value_estimator(batch.clone())["advantage"]
    torch.testing.assert_close(advantages[True], advantages[False], atol=1e-4, rtol=0)
