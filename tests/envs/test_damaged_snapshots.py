"""Damaged snapshots are refused by name on every restore path; only zeros mean "none"."""

from __future__ import annotations

import struct

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import GymEnv, TransformedEnv
from torchrl.envs.custom.pendulum import PendulumEnv

from torchrl_goexplore.envs import (
    AtariExploreEnvFactory,
    BatchedGymEnv,
    SnapshotError,
    StateRestoreTransform,
    reset_to,
)
from torchrl_goexplore.envs.snapshot import HEADER_SIZE


def _set_length(a: np.ndarray) -> None:
    a[12:16] = np.frombuffer(struct.pack("<I", a.size), np.uint8)  # longer than the array


def _random(a: np.ndarray) -> None:
    a[:] = np.random.default_rng(0).integers(0, 256, a.size, dtype=np.uint8)


# each case damages one valid snapshot (a uint8 numpy array, in place); the reason expected
DAMAGE = {
    "random bytes": (_random, "bad magic"),
    "flipped marker byte": (lambda a: a.__setitem__(2, a[2] ^ 0x01), "bad magic"),
    "zero header, data after": (lambda a: a.__setitem__(slice(0, HEADER_SIZE), 0), "all zeros"),
    "version": (lambda a: a.__setitem__(4, a[4] + 1), "format version"),
    "backend": (lambda a: a.__setitem__(5, 1 if a[5] != 1 else 2), "made by backend"),
    "layout": (lambda a: a.__setitem__(6, a[6] ^ 0x04), "payload layout"),
    "fingerprint": (lambda a: a.__setitem__(8, a[8] ^ 0x01), "another environment"),
    "length": (_set_length, "truncated"),
    "checksum": (lambda a: a.__setitem__(HEADER_SIZE + 3, a[HEADER_SIZE + 3] ^ 0x10), "checksum"),
    "padding": (lambda a: a.__setitem__(-1, 7), "after the payload"),
}


# -- BatchedGymEnv -----------------------------------------------------------------------
@pytest.fixture(scope="module")
def pong3():
    env = TransformedEnv(
        BatchedGymEnv(AtariExploreEnvFactory("ALE/Pong-v5"), 3, seed=0), StateRestoreTransform()
    )
    yield env
    env.close()


def _advance(env, n, actions=(2, 3)):
    td = env.reset()
    for t in range(n):
        td = td.clone()
        td["action"] = torch.full(env.batch_size, actions[t % 2])
        td = env.step(td)["next"].exclude("reward")
    return td


def _rams(env):
    return np.stack([e.unwrapped.ale.getRAM().copy() for e in env.base_env.envs])


@pytest.mark.parametrize("case", list(DAMAGE))
def test_batched_damaged_entry_raises_naming_env_and_restores_nothing(pong3, case):
    damage, reason = DAMAGE[case]
    env = pong3
    _advance(env, 12)
    snap = env.transform.snapshot()
    _advance(env, 20)
    before = _rams(env)
    bad = snap.clone()
    damage(bad[1].numpy())
    with pytest.raises(SnapshotError, match=f"env 1: .*{reason}"):
        reset_to(env, bad)
    np.testing.assert_array_equal(_rams(env), before)  # env 0 and 2 not restored either


def test_batched_float_sim_state_raises(pong3):
    pong3.reset()
    snap = pong3.transform.snapshot()
    with pytest.raises(SnapshotError, match="dtype torch.float32.*uint8"):
        reset_to(pong3, snap.float())


def test_batched_shorter_sim_state_raises(pong3):
    pong3.reset()
    snap = pong3.transform.snapshot()[:, :100]
    with pytest.raises(SnapshotError, match=r"shape \(3, 100\).*\(3, 16384\)"):
        reset_to(pong3, snap)


def test_batched_all_zero_entry_is_an_ordinary_reset(pong3):
    start = pong3.reset()["observation"].clone()
    _advance(pong3, 12)
    snap = pong3.transform.snapshot()
    moved = _rams(pong3)
    snap[0] = 0
    out = reset_to(pong3, snap)
    assert torch.equal(out["observation"][0], start[0])
    np.testing.assert_array_equal(out["observation"][1:].numpy(), moved[1:])
    assert "sim_state" not in out.keys()  # the default mode writes no snapshots


def test_batched_damaged_entry_outside_the_reset_mask_is_ignored(pong3):
    _advance(pong3, 5)
    snap = pong3.transform.snapshot()
    bad = snap.clone()
    bad[2] = 255
    mask = torch.tensor([[True], [True], [False]])
    pong3.transform.restore_at_reset(bad)
    pong3.reset(TensorDict({"_reset": mask}, [3]))


# -- torchrl GymEnv ----------------------------------------------------------------------
@pytest.fixture(scope="module")
def pong_gym():
    env = TransformedEnv(
        GymEnv("ALE/Pong-v5", obs_type="ram", frame_skip=4, repeat_action_probability=0.0),
        StateRestoreTransform(),
    )
    yield env
    env.close()


@pytest.mark.parametrize("case", list(DAMAGE))
def test_gymenv_damaged_snapshot_raises(pong_gym, case):
    damage, reason = DAMAGE[case]
    pong_gym.rollout(8)
    snap = pong_gym.transform.snapshot().clone()
    damage(snap.numpy())
    with pytest.raises(SnapshotError, match=f"env 0: .*{reason}"):
        reset_to(pong_gym, snap)


def test_gymenv_float_and_short_sim_state_raise(pong_gym):
    pong_gym.reset()
    snap = pong_gym.transform.snapshot()
    with pytest.raises(SnapshotError, match="dtype torch.float64"):
        reset_to(pong_gym, snap.double())
    with pytest.raises(SnapshotError, match="shape"):
        reset_to(pong_gym, snap[:-1])


# -- TorchRL env with set_state ----------------------------------------------------------
@pytest.fixture(scope="module")
def pendulum():
    return TransformedEnv(PendulumEnv(), StateRestoreTransform())


@pytest.mark.parametrize("case", [c for c in DAMAGE if c != "layout"])
def test_tensor_state_damaged_snapshot_raises(pendulum, case):
    damage, reason = DAMAGE[case]
    pendulum.rollout(4)
    snap = pendulum.transform.snapshot().clone()
    damage(snap.numpy())
    with pytest.raises(SnapshotError, match=f"env 0: .*{reason}"):
        reset_to(pendulum, snap, set_state=True)


def test_tensor_state_float_sim_state_raises(pendulum):
    pendulum.reset()
    snap = pendulum.transform.snapshot()
    with pytest.raises(SnapshotError, match="dtype"):
        reset_to(pendulum, snap.float(), set_state=True)


def test_tensor_state_reset_that_ignores_the_state_raises(pendulum):
    pendulum.rollout(4)
    snap = pendulum.transform.snapshot()
    pendulum.rollout(4)
    with pytest.raises(SnapshotError, match="set_state=True"):
        reset_to(pendulum, snap, set_state=False)
