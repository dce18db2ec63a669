"""Atari factories: deterministic exploration envs, end on life loss, argument checks."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from torchrl_goexplore.envs import AtariExploreEnvFactory, is_atari, make_atari
from torchrl_goexplore.envs.atari import EndOnLifeLoss


def test_is_atari():
    assert is_atari("ALE/MontezumaRevenge-v5")
    assert not is_atari("FetchPickAndPlace-v4")
    assert not is_atari("CartPole-v1")


def test_make_atari_defaults():
    env = make_atari("ALE/MontezumaRevenge-v5")
    obs, info = env.reset(seed=0)
    assert obs.shape == (128,) and obs.dtype == np.uint8
    assert info["lives"] == 6
    assert env._frameskip == 4
    assert env._obs_type == "ram"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"env_id": "CartPole-v1"}, "ALE game"),
        ({"env_id": "ALE/NoSuchGame-v5"}, "unknown ALE env_id"),
        ({"env_id": "ALE/Pong-v5", "obs_type": "pixels"}, "obs_type"),
        ({"env_id": "ALE/Pong-v5", "frameskip": 0}, "frameskip"),
        ({"env_id": "ALE/Pong-v5", "repeat_action_probability": 1.5}, "repeat_action"),
    ],
)
def test_make_atari_invalid_args(kwargs, match):
    env_id = kwargs.pop("env_id")
    with pytest.raises(ValueError, match=match):
        make_atari(env_id, **kwargs)


def _run(env, actions):
    env.reset(seed=0)
    return [env.step(a) for a in actions]


def test_factory_is_deterministic_and_picklable():
    factory = pickle.loads(pickle.dumps(AtariExploreEnvFactory("ALE/MontezumaRevenge-v5")))
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 18, 200).tolist()
    a = [o for o, *_ in _run(factory(), actions)]
    b = [o for o, *_ in _run(factory(), actions)]
    np.testing.assert_array_equal(np.stack(a), np.stack(b))


def test_end_on_life_loss():
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 18, 2000).tolist()
    ended = AtariExploreEnvFactory("ALE/MontezumaRevenge-v5")()
    assert isinstance(ended, EndOnLifeLoss)
    ended.reset(seed=0)
    lives = [ended.unwrapped.ale.lives()]
    death = None
    for t, a in enumerate(actions):
        _, _, terminated, _, _ = ended.step(a)
        lives.append(ended.unwrapped.ale.lives())
        if terminated:
            death = t
            break
    assert death is not None and lives[-1] == lives[0] - 1
    plain = AtariExploreEnvFactory("ALE/MontezumaRevenge-v5", end_on_life_loss=False)()
    assert not isinstance(plain, EndOnLifeLoss)
    out = _run(plain, actions[: death + 1])
    assert not any(terminated for _, _, terminated, _, _ in out)
    assert out[-1][4]["lives"] == lives[-1]
