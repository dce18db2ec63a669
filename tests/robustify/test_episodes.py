"""DemoStarts (the backward-start logic both robustification env stacks run) on plain values,
and run_noops."""

import pytest
import torch
from tensordict import TensorDict

from torchrl_goexplore.envs.toy import CodeCorridorEnv
from torchrl_goexplore.robustify.curriculum import VIRTUAL_DEMO
from torchrl_goexplore.robustify.episodes import DemoStarts, run_noops


def _demo(n=10, final=1.0, action_dtype=torch.int64):
    score = torch.zeros(n, 1)
    score[n // 2 :] = final
    action = torch.arange(n).to(action_dtype)
    return TensorDict({"action": action, "score": score, "returns": torch.ones(n, 1)}, [n])


def _starts(**kwargs):
    kwargs = {"spread": 0, "later_prob": 0.0, **kwargs}
    return DemoStarts([_demo()], **kwargs)


def test_warmup_replays_then_the_policy_acts():
    starts = _starts(warmup=3, extra_coef=0.0)
    assert starts.begin(torch.tensor([6]), 0.0) == 3
    replayed = []
    while not starts.policy_acts():
        replayed.append(int(starts.replay_action()))
        assert not starts.advance(0.0 if starts.episode.i < 4 else 1.0)
    assert replayed == [3, 4, 5]
    assert starts.replay_action() is None and starts.episode.i == 6


def test_budget_is_the_rest_of_the_demo_plus_extra_steps():
    starts = _starts(extra_coef=0.0, lag_window=0)  # exp(0) = 1 extra step
    starts.begin(torch.tensor([5]), 0.0)
    assert starts.episode.budget == 10 - 5 + 1
    cuts = [starts.advance(1.0) for _ in range(7)]
    assert cuts == [False] * 6 + [True]


def test_lagging_behind_the_demo_score_cuts_a_policy_episode():
    starts = _starts(lag_window=0)
    starts.begin(torch.tensor([5]), 0.0)  # the demo's score is 1 from step 5 on
    assert starts.advance(0.0)


def test_success_and_the_virtual_demo():
    starts = _starts()
    assert starts.begin(torch.tensor([5]), 1.0) is None
    assert starts.episode.demo == VIRTUAL_DEMO and starts.policy_acts()
    assert starts.replay_action() is None
    starts.advance(0.5)
    assert not starts.episode.success
    starts.advance(0.5)  # the best final score of the demos matched
    assert starts.episode.success
    action, ret, sil = starts.targets()
    assert int(action) == 0 and ret == 0.0 and not sil


def test_sil_actor_replays_a_segment_and_gives_targets():
    starts = _starts(role="sil", sil_before=2, sil_after=3, return_scale=2.0)
    assert starts.begin(torch.tensor([5]), 1.0) == 3  # never the virtual demo
    assert not starts.policy_acts() and starts.episode.budget == 8 - 3 - 1
    action, ret, sil = starts.targets()
    assert int(action) == 3 and ret == 2.0 and sil


def test_continuous_sil_targets_stay_inside_the_tanh_range():
    demo = _demo(action_dtype=torch.float32)
    demo["action"] = torch.ones(10, 1)
    starts = DemoStarts([demo], spread=0, later_prob=0.0, role="sil")
    starts.begin(torch.tensor([5]), 0.0)
    target, _, _ = starts.targets()
    assert float(target.max()) < 1.0
    assert float(starts.replay_action().max()) == 1.0  # the env executes the demo's action


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"role": "eval"}, "role must be one of"),
        ({"warmup": -1}, "warmup and lag_window"),
        ({"sil_after": 0}, "sil_after"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        _starts(**kwargs)
    with pytest.raises(ValueError, match="at least one demonstration"):
        DemoStarts([])
    with pytest.raises(ValueError, match="no returns"):
        DemoStarts([_demo().exclude("returns")])


def test_run_noops_steps_and_resets():
    env = CodeCorridorEnv(length=3)
    env.reset(seed=0)
    assert run_noops(env, 0) is None
    obs = run_noops(env, 5)
    assert obs is not None and env.observation_space.contains(obs)
