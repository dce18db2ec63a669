"""CodeCorridorEnv dynamics and the generic (protocol) snapshot backend."""

import numpy as np
import pytest
import torch

from torchrl_goexplore.envs import ProtocolBackend, SnapshotError, find_backend
from torchrl_goexplore.envs.toy import CodeCorridorEnv, CorridorCells


def test_correct_action_advances_wrong_one_goes_back():
    env = CodeCorridorEnv(length=4, num_actions=3, code_seed=1)
    env.reset(seed=0)
    wrong = (int(env.code[0]) + 1) % 3
    obs, *_ = env.step(wrong)
    assert obs.argmax() == 0  # never below 0
    env.step(int(env.code[0]))
    obs, *_ = env.step((int(env.code[1]) + 1) % 3)
    assert obs.argmax() == 0
    for a in env.code:
        obs, reward, terminated, truncated, _ = env.step(int(a))
    assert (reward, terminated, truncated) == (1.0, True, False)


def test_truncates_at_max_steps():
    env = CodeCorridorEnv(length=3, num_actions=2, max_steps=5, code_seed=0)
    env.reset()
    wrong = 1 - int(env.code[0])
    out = [env.step(wrong) for _ in range(5)]
    assert [o[3] for o in out] == [False] * 4 + [True]


def test_code_is_fixed_by_code_seed_not_reset_seed():
    a, b = CodeCorridorEnv(code_seed=3), CodeCorridorEnv(code_seed=3)
    a.reset(seed=0)
    b.reset(seed=99)
    assert np.array_equal(a.code, b.code)
    assert not np.array_equal(a.code, CodeCorridorEnv(code_seed=4).code)


def test_protocol_backend_restores_exactly():
    env = CodeCorridorEnv(length=6, code_seed=0)
    env.reset(seed=0)
    backend = find_backend(env)
    assert isinstance(backend, ProtocolBackend)
    for a in env.code[:3]:
        env.step(int(a))
    snap = backend.snapshot(env)
    tail = [env.step(int(a)) for a in env.code[3:]]
    obs = backend.load(env, snap)
    assert obs.argmax() == 3 and env.elapsed_steps == 3
    again = [env.step(int(a)) for a in env.code[3:]]
    for x, y in zip(tail, again):
        assert np.array_equal(x[0], y[0]) and x[1:4] == y[1:4]


def test_protocol_snapshot_of_another_corridor_is_refused():
    a, b = CodeCorridorEnv(length=5), CodeCorridorEnv(length=6)
    a.reset()
    b.reset()
    snap = ProtocolBackend().snapshot(a)
    with pytest.raises(SnapshotError):
        ProtocolBackend().load(b, snap)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(length=0), "length"),
        (dict(num_actions=1), "num_actions"),
        (dict(length=5, max_steps=3), "max_steps"),
    ],
)
def test_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CodeCorridorEnv(**kwargs)


def test_bad_action():
    env = CodeCorridorEnv(num_actions=2)
    env.reset()
    with pytest.raises(ValueError, match="action"):
        env.step(5)


def test_corridor_cells_are_positions():
    obs = torch.zeros(3, 6)
    obs[0, 2] = obs[1, 0] = obs[2, 5] = 1
    assert CorridorCells().cells(obs).tolist() == [2, 0, 5]
