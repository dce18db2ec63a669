"""The goal-conditioned network of policy-based Go-Explore: layout, keys, tempered logits,
goal input, GRU resets, and an env rollout whose steps equal recurrent mode over [B, T]."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import Compose, EnvBase, InitTracker, TransformedEnv
from torchrl.modules import set_recurrent_mode

from torchrl_goexplore.modules import AtariTorso, make_goal_conditioned_actor_critic

TINY = {"widths": (4, 4, 4), "hidden": 8, "frames": 2}


def _inputs(batch=3, goal_size=5, channels=6, temperature=1.0, seed=0):
    g = torch.Generator().manual_seed(seed)
    goal = torch.zeros(batch, goal_size)
    goal[torch.arange(batch), torch.randint(0, goal_size, (batch,), generator=g)] = 1.0
    return TensorDict(
        {
            "pixels": torch.randint(0, 256, (batch, channels, 105, 80), generator=g).to(
                torch.uint8
            ),
            "goal": goal,
            "entropy_temperature": torch.full((batch, 1), temperature),
            "is_init": torch.ones(batch, 1, dtype=torch.bool),
        },
        [batch],
    )


def test_layout_follows_the_published_runs():
    actor, critic, gru = make_goal_conditioned_actor_critic(18, goal_size=51)
    torso = actor.module[0].module[0].module
    convs = [m for m in torso.conv if isinstance(m, torch.nn.Conv2d)]
    assert [(c.in_channels, c.out_channels, c.kernel_size[0], c.stride[0]) for c in convs] == [
        (12, 64, 8, 4),
        (64, 128, 4, 2),
        (128, 128, 3, 1),
    ]
    # the goal enters after the flattened convolutions (128 x 9 x 6 on 105 x 80 frames)
    assert torso.fc[0].in_features == 128 * 9 * 6 + 51
    assert torso.fc[0].out_features == 800 and isinstance(torso.fc[1], torch.nn.LayerNorm)
    assert gru.gru.input_size == 800 and gru.gru.hidden_size == 800
    # both heads read [GRU out, FC out]
    policy_head = actor.module[0].module[2].module
    assert policy_head.linear.in_features == 1600 and policy_head.linear.out_features == 18
    assert critic.head.module.linear.in_features == 1600


def _expected_parameters(num_actions, goal_size, channels=12, hidden=800):
    """The paper's network size from its layer sizes (weights + biases)."""
    convs = [(channels, 64, 8), (64, 128, 4), (128, 128, 3)]
    conv = sum(c_in * c_out * k * k + c_out for c_in, c_out, k in convs)
    flat = 128 * 9 * 6
    fc = (flat + goal_size) * hidden + hidden + 2 * hidden  # Linear + LayerNorm
    gru = 3 * (2 * hidden * hidden + 2 * hidden)
    heads = (2 * hidden * num_actions + num_actions) + (2 * hidden + 1)
    return conv + fc + gru + heads


def test_parameter_count_of_the_paper_size():
    # Montezuma's Revenge: 18 actions, goal one-hot of about 51 values
    actor, critic, _ = make_goal_conditioned_actor_critic(18, goal_size=51)
    params = {id(p): p for p in [*actor.parameters(), *critic.parameters()]}
    count = sum(p.numel() for p in params.values())
    assert count == _expected_parameters(18, 51) == 9_776_019


def test_shapes_and_keys():
    actor, critic, gru = make_goal_conditioned_actor_critic(5, goal_size=5, **TINY)
    td = critic(actor(_inputs()))
    assert td["action"].shape == (3,) and td["action"].dtype == torch.int64
    assert td["logits"].shape == (3, 5) and td["state_value"].shape == (3, 1)
    assert td["embed"].shape == td["features"].shape == (3, 8)
    assert td["next", "recurrent_state"].shape == (3, 1, 8)
    assert {"pixels", "goal", "entropy_temperature", "is_init", "recurrent_state"} <= set(
        actor.in_keys
    )
    primer = gru.make_tensordict_primer()
    assert "recurrent_state" in primer.primers.keys()
    shared = {id(p) for p in actor.parameters()} & {id(p) for p in critic.parameters()}
    assert len(shared) > 0  # torso and GRU are shared


def test_configurable_keys_and_grey_frames():
    actor, critic, gru = make_goal_conditioned_actor_critic(
        3,
        goal_size=4,
        grey=True,
        pixels_key="obs",
        goal_key="g",
        temperature_key="temp",
        recurrent_state_key="h",
        **TINY,
    )
    src = _inputs(goal_size=4, channels=2)
    td = TensorDict(
        {
            "obs": src["pixels"],
            "g": src["goal"],
            "temp": src["entropy_temperature"],
            "is_init": src["is_init"],
        },
        [3],
    )
    td = critic(actor(td))
    assert td["logits"].shape == (3, 3) and ("next", "h") in td.keys(True)
    assert "h" in gru.make_tensordict_primer().primers.keys()


def test_temperature_divides_the_logits():
    torch.manual_seed(0)
    actor, _, _ = make_goal_conditioned_actor_critic(6, goal_size=5, **TINY)
    one, two = _inputs(temperature=1.0), _inputs(temperature=2.0)
    with torch.no_grad():
        logits_one = actor(one.clone())["logits"]
        logits_two = actor(two.clone())["logits"]
        dist_one, dist_two = actor.get_dist(one), actor.get_dist(two)
    assert not torch.allclose(logits_one, torch.zeros_like(logits_one))
    assert torch.allclose(logits_two, logits_one / 2, atol=1e-6)
    # on the distribution: softmax(l / 2), a flatter policy with a higher entropy
    assert torch.allclose(dist_two.probs, torch.softmax(logits_one / 2, -1), atol=1e-6)
    assert torch.allclose(dist_two.logits, torch.log_softmax(dist_one.logits / 2, -1), atol=1e-6)
    assert bool((dist_two.entropy() > dist_one.entropy()).all())


def test_temperature_per_env():
    torch.manual_seed(0)
    actor, _, _ = make_goal_conditioned_actor_critic(6, goal_size=5, **TINY)
    td = _inputs()
    with torch.no_grad():
        base = actor(td.clone())["logits"]
        td["entropy_temperature"] = torch.tensor([[1.0], [4.0], [0.5]])
        scaled = actor(td)["logits"]
    assert torch.allclose(scaled, base / torch.tensor([[1.0], [4.0], [0.5]]), atol=1e-6)


def test_the_goal_changes_the_output():
    torch.manual_seed(0)
    actor, critic, _ = make_goal_conditioned_actor_critic(6, goal_size=5, **TINY)
    td = _inputs(batch=1)
    other = td.clone()
    other["goal"] = 1.0 - td["goal"]
    with torch.no_grad():
        a, b = critic(actor(td)), critic(actor(other))
    assert not torch.allclose(a["logits"], b["logits"], atol=1e-4)
    assert not torch.allclose(a["state_value"], b["state_value"], atol=1e-5)
    # and the gradient reaches the goal input
    goal = td["goal"].clone().requires_grad_(True)
    td = _inputs(batch=1)
    td["goal"] = goal
    critic(actor(td))["state_value"].sum().backward()
    assert goal.grad is not None and goal.grad.abs().sum() > 0


def test_gru_state_resets_on_is_init():
    torch.manual_seed(0)
    actor, critic, _ = make_goal_conditioned_actor_critic(6, goal_size=5, **TINY)
    td = _inputs()
    with torch.no_grad():
        fresh = critic(actor(td.clone()))
        carried = td.clone()
        carried["recurrent_state"] = torch.randn(3, 1, 8)
        reset = critic(actor(carried.clone()))
        carried["is_init"] = torch.zeros(3, 1, dtype=torch.bool)
        kept = critic(actor(carried))
    # is_init: the carried state is dropped, as if it were zero
    assert torch.allclose(reset["logits"], fresh["logits"], atol=1e-6)
    assert torch.allclose(reset["state_value"], fresh["state_value"], atol=1e-6)
    # not is_init: the carried state is used
    assert not torch.allclose(kept["logits"], fresh["logits"], atol=1e-4)


class _PixelGoalEnv(EnvBase):
    """Batched frames that depend on the step, a one-hot goal and a temperature per step;
    episodes of ``length`` steps (so a rollout resets inside the sequence)."""

    def __init__(self, batch=2, channels=6, goal_size=5, num_actions=4, length=3):
        super().__init__(batch_size=torch.Size([batch]))
        self.length, self.goal_size = length, goal_size
        g = torch.Generator().manual_seed(1)
        self.frames = torch.randint(0, 256, (length + 1, batch, channels, 105, 80), generator=g)
        self.frames = self.frames.to(torch.uint8)
        self.t = torch.zeros(batch, dtype=torch.int64)
        self.observation_spec = Composite(
            pixels=Bounded(0, 255, (batch, channels, 105, 80), dtype=torch.uint8),
            goal=Bounded(0.0, 1.0, (batch, goal_size)),
            entropy_temperature=Unbounded((batch, 1)),
            shape=(batch,),
        )
        self.action_spec = Categorical(num_actions, shape=(batch,))
        self.reward_spec = Unbounded((batch, 1))

    def _observation(self) -> TensorDict:
        env = torch.arange(self.batch_size[0])
        goal = torch.nn.functional.one_hot((self.t + env) % self.goal_size, self.goal_size)
        return TensorDict(
            {
                "pixels": self.frames[self.t, env],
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
    torch.manual_seed(0)
    actor, critic, gru = make_goal_conditioned_actor_critic(4, goal_size=5, **TINY)
    env = TransformedEnv(_PixelGoalEnv(), Compose(InitTracker(), gru.make_tensordict_primer()))
    with torch.no_grad():
        rollout = env.rollout(7, lambda td: critic(actor(td)), break_when_any_done=False)
    assert rollout.batch_size == (2, 7)
    # episodes of 3 steps: the GRU is reset inside the sequence
    assert rollout["is_init"][..., 0].tolist() == [[True, False, False] * 2 + [True]] * 2
    assert not torch.equal(
        rollout["entropy_temperature"][:, 0], rollout["entropy_temperature"][:, 1]
    )
    seq = rollout.select("pixels", "goal", "entropy_temperature", "is_init", "recurrent_state")
    with torch.no_grad(), set_recurrent_mode(True):
        replay = critic(actor(seq.clone()))
        log_prob = actor.get_dist(seq.clone()).log_prob(rollout["action"])
    assert torch.allclose(replay["logits"], rollout["logits"], atol=1e-5)
    assert torch.allclose(replay["state_value"], rollout["state_value"], atol=1e-5)
    step_log_prob = torch.distributions.Categorical(logits=rollout["logits"]).log_prob(
        rollout["action"]
    )
    assert torch.allclose(log_prob, step_log_prob, atol=1e-5)
    # the hidden state matters: from zero states at every step the outputs differ (in
    # recurrent mode each segment starts from the stored state, which the primer zeroes)
    no_memory = seq.clone()
    no_memory["is_init"] = torch.ones_like(seq["is_init"])
    no_memory["recurrent_state"] = torch.zeros_like(seq["recurrent_state"])
    with torch.no_grad(), set_recurrent_mode(True):
        forgetful = actor(no_memory)["logits"]
    assert not torch.allclose(forgetful[:, 1], rollout["logits"][:, 1], atol=1e-4)


def test_bad_inputs():
    with pytest.raises(ValueError, match="num_actions"):
        make_goal_conditioned_actor_critic(0, goal_size=5)
    with pytest.raises(ValueError, match="goal_size"):
        make_goal_conditioned_actor_critic(4, goal_size=0)
    with pytest.raises(ValueError, match="frames"):
        make_goal_conditioned_actor_critic(4, goal_size=5, frames=0)
    with pytest.raises(ValueError, match="conv_dtype"):
        make_goal_conditioned_actor_critic(4, goal_size=5, conv_dtype=torch.float16)
    with pytest.raises(ValueError, match="widths"):
        make_goal_conditioned_actor_critic(4, goal_size=5, widths=(4, 4))
    actor, _, _ = make_goal_conditioned_actor_critic(4, goal_size=5, **TINY)
    td = _inputs(goal_size=6)
    with pytest.raises(ValueError, match="goal must have shape"):
        actor(td)
    td = _inputs(temperature=0.0)
    with pytest.raises(ValueError, match="temperature must be > 0"):
        actor(td)
    td = _inputs()
    td["entropy_temperature"] = torch.ones(3)
    with pytest.raises(ValueError, match="temperature must have shape"):
        actor(td)


def test_torso_goal_checks():
    with pytest.raises(ValueError, match="goal_size"):
        AtariTorso(3, 8, (4, 4, 4), goal_size=-1)
    with pytest.raises(ValueError, match="needs a goal"):
        AtariTorso(3, 8, (4, 4, 4), goal_size=2)(torch.zeros(1, 3, 105, 80))
    with pytest.raises(ValueError, match="goal_size=0"):
        AtariTorso(3, 8, (4, 4, 4))(torch.zeros(1, 3, 105, 80), torch.zeros(1, 2))
