"""The generic backend: TorchRL envs that implement set_state (PendulumEnv)."""

import pytest
import torch
from torchrl.envs import TransformedEnv
from torchrl.envs.custom.pendulum import PendulumEnv

from torchrl_goexplore.envs import SnapshotError, StateRestoreTransform, reset_to


def _env():
    return TransformedEnv(PendulumEnv(), StateRestoreTransform())


def test_restore_returns_state_at_snapshot_and_replays_exactly():
    env = _env()
    env.reset()
    rollout = env.rollout(7)
    snap = env.transform.snapshot()
    last = rollout[-1]["next"]
    actions = torch.linspace(-2, 2, 12).unsqueeze(-1)

    def replay():
        td = reset_to(env, snap, set_state=True)
        assert torch.equal(td["th"], last["th"])
        assert torch.equal(td["thdot"], last["thdot"])
        out = []
        for a in actions:
            td = env.step(td.set("action", a))
            out.append((td["next", "th"].clone(), td["next", "reward"].clone()))
            td = env.step_mdp(td)
        return out

    first, second = replay(), replay()
    for (th1, r1), (th2, r2) in zip(first, second):
        assert torch.equal(th1, th2) and torch.equal(r1, r2)
    # the trajectory actually moves, so equality is not trivial
    assert not torch.equal(first[0][0], first[-1][0])


def test_snapshot_before_reset_is_an_error():
    env = _env()
    with pytest.raises(SnapshotError, match="reset"):
        env.transform.snapshot()


def test_corrupt_tensor_state_snapshot_is_refused():
    env = _env()
    env.reset()
    snap = env.transform.snapshot().clone()
    snap[30] ^= 0xFF
    with pytest.raises(SnapshotError, match="corrupt"):
        reset_to(env, snap, set_state=True)
