"""The goal-conditioned Gaussian actor for vector observations: shapes, bounds, the entropy
temperature multiplying the scale exactly, and recurrent mode over [B, T] sequences."""

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Composite, Unbounded
from torchrl.envs import Compose, EnvBase, InitTracker, TransformedEnv
from torchrl.modules import TanhNormal, set_recurrent_mode

from torchrl_goexplore.modules.goal_policy import (
    TemperedNormalParams,
    make_goal_conditioned_gaussian_actor_critic,
)
from torchrl_goexplore.modules.step_policy import StepPolicy

OBS, ACT, GOAL, HIDDEN = 8, 2, 12, 16


def _inputs(batch=5, temperature=1.0, seed=0):
    g = torch.Generator().manual_seed(seed)
    goal = torch.zeros(batch, GOAL)
    goal[torch.arange(batch), torch.randint(0, GOAL, (batch,), generator=g)] = 1.0
    return TensorDict(
        {
            "observation_vector": torch.randn(batch, OBS, generator=g),
            "goal": goal,
            "entropy_temperature": torch.full((batch, 1), temperature),
            "is_init": torch.ones(batch, 1, dtype=torch.bool),
        },
        [batch],
    )


def _networks(**kwargs):
    torch.manual_seed(0)
    return make_goal_conditioned_gaussian_actor_critic(OBS, ACT, GOAL, hidden=HIDDEN, **kwargs)


def test_shapes_keys_and_bounds():
    actor, critic, gru = _networks(low=-0.5, high=0.5)
    with torch.no_grad():
        td = critic(actor(_inputs()))
    assert td["action"].shape == (5, ACT) and td["action_log_prob"].shape == (5,)
    assert td["loc"].shape == td["scale"].shape == (5, ACT)
    assert td["state_value"].shape == (5, 1) and td["next", "recurrent_state"].shape == (5, 1, 16)
    assert float(td["action"].abs().max()) <= 0.5  # the tanh squashes into the bounds
    assert isinstance(actor.get_dist(td), TanhNormal)
    # the heads read [GRU output, FC output], as the Atari network's
    head = actor.module[0].module[2].module
    assert head.linear.in_features == 2 * HIDDEN and head.linear.out_features == 2 * ACT
    # the collection fast path runs the same modules
    assert StepPolicy.supports(actor)


def test_the_temperature_multiplies_the_scale_exactly():
    actor, _, _ = _networks()
    with torch.no_grad():
        one = actor(_inputs(temperature=1.0))
        hot = actor(_inputs(temperature=3.0))
    assert torch.equal(hot["loc"], one["loc"])
    assert torch.equal(hot["scale"], one["scale"] * 3.0)
    # before the squash the entropy grows by log T per action dimension
    normal = torch.distributions.Normal(one["loc"], one["scale"])
    hotter = torch.distributions.Normal(hot["loc"], hot["scale"])
    gain = (hotter.entropy() - normal.entropy()).sum(-1)
    assert torch.allclose(gain, torch.full((5,), ACT * math.log(3.0)), atol=1e-5)


def test_temperature_per_env_and_bad_temperatures():
    head = TemperedNormalParams(4, ACT)
    f, e = torch.randn(3, 4), torch.randn(3, 4)
    temperature = torch.tensor([[1.0], [2.0], [4.0]])
    _, base = head(f, e, torch.ones(3, 1))
    _, scale = head(f, e, temperature)
    assert torch.equal(scale, base * temperature)
    with pytest.raises(ValueError, match="temperature must be > 0"):
        head(f, e, torch.zeros(3, 1))
    with pytest.raises(ValueError, match="temperature must have shape"):
        head(f, e, torch.ones(3))
    with pytest.raises(ValueError, match="init_scale must be > 0"):
        TemperedNormalParams(4, ACT, init_scale=0.0)
    with pytest.raises(ValueError, match="low must be < high"):
        make_goal_conditioned_gaussian_actor_critic(OBS, ACT, GOAL, low=1.0, high=1.0)
    with pytest.raises(ValueError, match="action_dim must be >= 1"):
        make_goal_conditioned_gaussian_actor_critic(OBS, 0, GOAL)


class _VectorGoalEnv(EnvBase):
    """Observations that depend on the step, a one-hot goal and a temperature per step;
    episodes of ``length`` steps (a rollout resets inside the sequence)."""

    def __init__(self, batch=2, length=3):
        super().__init__(batch_size=torch.Size([batch]))
        self.length = length
        self.obs = torch.randn(length + 1, batch, OBS, generator=torch.Generator().manual_seed(1))
        self.t = torch.zeros(batch, dtype=torch.int64)
        self.observation_spec = Composite(
            observation_vector=Unbounded((batch, OBS)),
            goal=Bounded(0.0, 1.0, (batch, GOAL)),
            entropy_temperature=Unbounded((batch, 1)),
            shape=(batch,),
        )
        self.action_spec = Bounded(-1.0, 1.0, (batch, ACT))
        self.reward_spec = Unbounded((batch, 1))

    def _observation(self) -> TensorDict:
        env = torch.arange(self.batch_size[0])
        goal = torch.nn.functional.one_hot((self.t + env) % GOAL, GOAL)
        return TensorDict(
            {
                "observation_vector": self.obs[self.t, env],
                "goal": goal.float(),
                "entropy_temperature": 1.0 + 0.5 * self.t.unsqueeze(-1).float(),
            },
            self.batch_size,
        )

    def _reset(self, tensordict):
        if tensordict is not None and "_reset" in tensordict.keys():
            self.t[tensordict["_reset"].reshape(-1)] = 0
        else:
            self.t.zero_()
        out = self._observation()
        out["done"] = out["terminated"] = torch.zeros(*self.batch_size, 1, dtype=torch.bool)
        return out

    def _step(self, tensordict):
        self.t += 1
        out = self._observation()
        out["reward"] = torch.zeros(*self.batch_size, 1)
        out["done"] = out["terminated"] = (self.t >= self.length).unsqueeze(-1)
        return out

    def _set_seed(self, seed):
        return seed


def test_rollout_steps_equal_recurrent_mode_over_the_sequence():
    actor, critic, gru = _networks()
    env = TransformedEnv(_VectorGoalEnv(), Compose(InitTracker(), gru.make_tensordict_primer()))
    with torch.no_grad():
        rollout = env.rollout(7, lambda td: critic(actor(td)), break_when_any_done=False)
    assert rollout.batch_size == (2, 7)
    assert rollout["is_init"][..., 0].tolist() == [[True, False, False] * 2 + [True]] * 2
    keys = ("observation_vector", "goal", "entropy_temperature", "is_init", "recurrent_state")
    seq = rollout.select(*keys)
    with torch.no_grad(), set_recurrent_mode(True):
        replay = critic(actor(seq.clone()))
        log_prob = actor.get_dist(seq.clone()).log_prob(rollout["action"])
    for key in ("loc", "scale", "state_value"):
        assert torch.allclose(replay[key], rollout[key], atol=1e-5), key
    assert torch.allclose(log_prob, rollout["action_log_prob"], atol=1e-4)
    # the hidden state matters: without it the second step's outputs differ
    no_memory = seq.clone()
    no_memory["is_init"] = torch.ones_like(seq["is_init"])
    no_memory["recurrent_state"] = torch.zeros_like(seq["recurrent_state"])
    with torch.no_grad(), set_recurrent_mode(True):
        forgetful = actor(no_memory)["loc"]
    assert not torch.allclose(forgetful[:, 1], rollout["loc"][:, 1], atol=1e-4)
