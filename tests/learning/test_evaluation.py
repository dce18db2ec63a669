"""bootstrap_ci, summarise_scores and evaluate_policy (quotas, cuts, stop score)."""

import functools

import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModule
from torchrl.envs import GymWrapper, SerialEnv

from torchrl_goexplore.envs.toy import CodeCorridorEnv
from torchrl_goexplore.learning import bootstrap_ci, evaluate_policy, summarise_scores


def test_bootstrap_ci_brackets_the_mean_and_narrows_with_more_data():
    rng = np.random.default_rng(0)
    small = rng.normal(5.0, 1.0, 20)
    large = rng.normal(5.0, 1.0, 2000)
    lo, hi = bootstrap_ci(small)
    assert lo < small.mean() < hi
    lo2, hi2 = bootstrap_ci(large)
    assert hi2 - lo2 < hi - lo
    assert bootstrap_ci(small, seed=3) == bootstrap_ci(small, seed=3)


def test_bootstrap_ci_bad_input():
    with pytest.raises(ValueError, match="empty"):
        bootstrap_ci([])
    with pytest.raises(ValueError, match="level"):
        bootstrap_ci([1.0], level=1.5)


def test_summarise_scores():
    out = summarise_scores([0.0, 1.0, 1.0, 1.0], success_score=1.0, lengths=[3, 4, 5, 6])
    assert out["mean_score"] == 0.75 and out["success_rate"] == 0.75
    assert out["episodes"] == 4 and out["mean_length"] == 4.5
    assert len(out["ci95"]) == 2 and "success_rate" not in summarise_scores([1.0])


def _code_policy(code):
    """Plays the corridor's code: the optimal policy."""
    table = torch.as_tensor(np.append(code, 0))

    def act(obs):
        return table[obs.argmax(-1)]

    return TensorDictModule(act, ["observation"], ["action"])


def _corridors(n, **kwargs):
    fns = [
        functools.partial(
            lambda: GymWrapper(CodeCorridorEnv(**kwargs), categorical_action_encoding=True)
        )
        for _ in range(n)
    ]
    return SerialEnv(n, fns)


def test_optimal_policy_succeeds_in_every_episode():
    env = _corridors(3, length=5, code_seed=0)
    policy = _code_policy(CodeCorridorEnv(length=5, code_seed=0).code)
    scores, lengths = evaluate_policy(env, policy, 7)
    assert scores == [1.0] * 7 and lengths == [5] * 7
    env.close()


def test_max_steps_cuts_episodes_and_stop_score_ends_them():
    code = CodeCorridorEnv(length=5, code_seed=0).code
    wrong = TensorDictModule(
        lambda obs: torch.full(obs.shape[:-1], int(code[0] + 1) % 4), ["observation"], ["action"]
    )
    env = _corridors(2, length=5, code_seed=0)
    scores, lengths = evaluate_policy(env, wrong, 4, max_steps=7)
    assert scores == [0.0] * 4 and lengths == [7] * 4
    scores, lengths = evaluate_policy(env, _code_policy(code), 3, stop_score=1.0)
    assert scores == [1.0] * 3
    with pytest.raises(ValueError, match="episodes"):
        evaluate_policy(env, wrong, 0)
    env.close()
