"""Snapshot format (encode / decode) and the ALE / MuJoCo backends."""

from __future__ import annotations

import struct
import zlib

import gymnasium as gym
import numpy as np
import pytest
import torch

from torchrl_goexplore.envs import (
    ALEBackend,
    FetchExploreEnvFactory,
    MujocoBackend,
    SnapshotError,
    decode_snapshot,
    encode_snapshot,
    find_backend,
    make_atari,
)
from torchrl_goexplore.envs.snapshot import HEADER_SIZE, MAGIC, VERSION, snapshot_length

PAYLOAD = bytes(range(256)) * 3 + b"tail"


# -- format ------------------------------------------------------------------------------
def test_header_layout():
    arr = encode_snapshot(2, 0xDEADBEEF, PAYLOAD, size=2048)
    magic, version, backend, flags, fp, length, crc = struct.unpack_from("<4sBBHIII", arr.tobytes())
    assert (magic, version, backend, flags) == (MAGIC, VERSION, 2, 0)
    assert fp == 0xDEADBEEF
    assert length == len(PAYLOAD)
    assert crc == zlib.crc32(PAYLOAD)
    assert HEADER_SIZE == 20


@pytest.mark.parametrize("size", [None, HEADER_SIZE + len(PAYLOAD), 4096])
def test_round_trip(size):
    arr = encode_snapshot(1, 42, PAYLOAD, size=size)
    assert arr.dtype == np.uint8
    assert arr.shape == (size if size is not None else HEADER_SIZE + len(PAYLOAD),)
    assert not arr[HEADER_SIZE + len(PAYLOAD) :].any()  # zero padding
    assert snapshot_length(arr) == HEADER_SIZE + len(PAYLOAD)
    assert decode_snapshot(arr, backend_id=1, fingerprint=42) == PAYLOAD
    # bytes, torch tensors and no expectations are accepted too
    assert decode_snapshot(arr.tobytes()) == PAYLOAD
    assert decode_snapshot(torch.from_numpy(arr), 1, 42) == PAYLOAD
    # a fingerprint wider than 32 bits is compared modulo 2**32
    assert decode_snapshot(encode_snapshot(1, 42 + 2**32, PAYLOAD), 1, 42) == PAYLOAD


def test_empty_payload_round_trip():
    arr = encode_snapshot(1, 7, b"", size=64)
    assert decode_snapshot(arr, 1, 7) == b""


def test_bad_magic():
    arr = encode_snapshot(1, 42, PAYLOAD, size=1024)
    arr[0] ^= 0xFF
    with pytest.raises(SnapshotError, match="bad magic"):
        decode_snapshot(arr, 1, 42)
    with pytest.raises(SnapshotError, match="no snapshot"):
        decode_snapshot(np.zeros(1024, dtype=np.uint8))


def test_bad_version():
    arr = encode_snapshot(1, 42, PAYLOAD)
    arr[4] = VERSION + 1
    with pytest.raises(SnapshotError, match="version"):
        decode_snapshot(arr)


def test_truncated_payload():
    arr = encode_snapshot(1, 42, PAYLOAD)
    with pytest.raises(SnapshotError, match="truncated"):
        decode_snapshot(arr[:-1], 1, 42)
    with pytest.raises(SnapshotError, match="truncated"):
        decode_snapshot(arr[: HEADER_SIZE + 3], 1, 42)


def test_truncated_header():
    arr = encode_snapshot(1, 42, PAYLOAD)
    with pytest.raises(SnapshotError, match="truncated"):
        decode_snapshot(arr[: HEADER_SIZE - 1])
    with pytest.raises(SnapshotError, match="truncated"):
        snapshot_length(arr[:5])


@pytest.mark.parametrize("offset", [0, 100, len(PAYLOAD) - 1])
def test_corrupt_payload(offset):
    arr = encode_snapshot(1, 42, PAYLOAD, size=2048)
    arr[HEADER_SIZE + offset] ^= 0x01
    with pytest.raises(SnapshotError, match="corrupt"):
        decode_snapshot(arr, 1, 42)


def test_corrupt_crc_field():
    arr = encode_snapshot(1, 42, PAYLOAD)
    arr[HEADER_SIZE - 1] ^= 0x80  # last byte of the crc32 field
    with pytest.raises(SnapshotError, match="corrupt"):
        decode_snapshot(arr)


def test_wrong_backend_id():
    arr = encode_snapshot(ALEBackend.backend_id, 42, PAYLOAD)
    with pytest.raises(SnapshotError, match="backend 'ale'.*'mujoco'"):
        decode_snapshot(arr, backend_id=MujocoBackend.backend_id, fingerprint=42)


def test_wrong_fingerprint():
    arr = encode_snapshot(1, 42, PAYLOAD)
    with pytest.raises(SnapshotError, match="another environment"):
        decode_snapshot(arr, backend_id=1, fingerprint=43)


def test_non_uint8_array_refused():
    arr = encode_snapshot(1, 42, PAYLOAD).astype(np.int16)
    with pytest.raises(SnapshotError, match="uint8"):
        decode_snapshot(arr)


def test_snapshot_size_too_small():
    with pytest.raises(SnapshotError, match=f"at least {HEADER_SIZE + len(PAYLOAD)}"):
        encode_snapshot(1, 42, PAYLOAD, size=HEADER_SIZE + len(PAYLOAD) - 1)
    # exactly fitting is fine
    encode_snapshot(1, 42, PAYLOAD, size=HEADER_SIZE + len(PAYLOAD))


def test_snapshot_error_is_value_error():
    assert issubclass(SnapshotError, ValueError)


# -- find_backend ------------------------------------------------------------------------
def test_find_backend_ale_and_mujoco():
    assert isinstance(find_backend(make_atari("ALE/Pong-v5")), ALEBackend)
    # through gymnasium's wrappers too
    import ale_py

    gym.register_envs(ale_py)
    assert isinstance(find_backend(gym.make("ALE/Pong-v5")), ALEBackend)
    assert isinstance(find_backend(FetchExploreEnvFactory("FetchReach-v4")()), MujocoBackend)


def test_find_backend_type_error_for_cartpole():
    env = gym.make("CartPole-v1")
    with pytest.raises(TypeError, match="no snapshot backend for CartPoleEnv"):
        find_backend(env)
    assert not ALEBackend.supports(env)
    assert not MujocoBackend.supports(env)


# -- ALE backend -------------------------------------------------------------------------
def _stepped(env, actions):
    env.reset(seed=0)
    for a in actions:
        env.step(a)
    return env


def test_ale_backend_round_trip_ram():
    env = _stepped(make_atari("ALE/Pong-v5"), [0, 2, 3] * 10)
    backend = ALEBackend()
    snap = backend.snapshot(env, size=16384)
    ram = env.unwrapped.ale.getRAM().copy()
    for _ in range(20):
        env.step(2)
    assert not np.array_equal(env.unwrapped.ale.getRAM(), ram)
    obs = backend.load(env, snap)
    np.testing.assert_array_equal(obs, ram)
    np.testing.assert_array_equal(env.unwrapped.ale.getRAM(), ram)
    np.testing.assert_array_equal(backend.observation(env), ram)


def test_ale_restore_alone_continues_as_after_a_reset():
    env = make_atari("ALE/MontezumaRevenge-v5")
    backend = ALEBackend()
    assert backend.restore_starts_episode(env)
    snap = backend.snapshot(_stepped(env, [0, 3, 3, 11] * 15))
    actions = [3, 3, 1, 4, 11, 0] * 10

    def continuation():
        out = [env.step(a)[:2] for a in actions]
        ale = env.unwrapped.ale
        return out, ale.getEpisodeFrameNumber(), ale.getFrameNumber()

    _stepped(env, [5] * 200)  # somewhere else, mid-episode
    backend.load(env, snap)
    alone = continuation()
    env.reset()
    backend.load(env, snap)
    after_reset = continuation()
    for (obs_a, r_a), (obs_b, r_b) in zip(alone[0], after_reset[0], strict=True):
        np.testing.assert_array_equal(obs_a, obs_b)
        assert r_a == r_b
    assert alone[1:] == after_reset[1:]


def test_ale_restore_alone_refused_with_sticky_actions_or_wrappers():
    backend = ALEBackend()
    sticky = make_atari("ALE/MontezumaRevenge-v5", repeat_action_probability=0.25)
    assert not backend.restore_starts_episode(sticky)
    limited = gym.wrappers.TimeLimit(make_atari("ALE/MontezumaRevenge-v5"), 100)
    assert not backend.restore_starts_episode(limited)


def test_ale_fingerprint_distinguishes_games():
    backend = ALEBackend()
    pong, mr = make_atari("ALE/Pong-v5"), make_atari("ALE/MontezumaRevenge-v5")
    assert backend.fingerprint(pong) == backend.fingerprint(make_atari("ALE/Pong-v5"))
    assert backend.fingerprint(pong) != backend.fingerprint(mr)


def test_ale_snapshot_refused_by_other_game():
    backend = ALEBackend()
    pong = _stepped(make_atari("ALE/Pong-v5"), [0] * 5)
    mr = make_atari("ALE/MontezumaRevenge-v5")
    mr.reset(seed=0)
    snap = backend.snapshot(pong)
    ram = mr.unwrapped.ale.getRAM().copy()
    with pytest.raises(SnapshotError, match="another environment"):
        backend.load(mr, snap)
    # the refused snapshot left the env untouched
    np.testing.assert_array_equal(mr.unwrapped.ale.getRAM(), ram)


def test_ale_snapshot_refused_by_mujoco_backend():
    snap = ALEBackend().snapshot(_stepped(make_atari("ALE/Pong-v5"), [0]))
    fetch = FetchExploreEnvFactory("FetchReach-v4")()
    fetch.reset()
    with pytest.raises(SnapshotError, match="backend"):
        MujocoBackend().load(fetch, snap)


def test_ale_backend_too_small_size():
    env = _stepped(make_atari("ALE/Pong-v5"), [0])
    with pytest.raises(SnapshotError, match="does not fit snapshot_size=256"):
        ALEBackend().snapshot(env, size=256)


def test_ale_grayscale_snapshot_holds_screen():
    env = _stepped(make_atari("ALE/Pong-v5", obs_type="grayscale"), [0, 2, 3] * 10)
    backend = ALEBackend()
    screen = env.unwrapped.ale.getScreenGrayscale().copy()
    snap = backend.snapshot(env)
    payload = decode_snapshot(snap)
    np.testing.assert_array_equal(ALEBackend.screen_of(payload, (210, 160)), screen)
    for _ in range(30):
        env.step(3)
    assert not np.array_equal(env.unwrapped.ale.getScreenGrayscale(), screen)
    np.testing.assert_array_equal(backend.load(env, snap), screen)


def test_ale_rgb_snapshot_holds_screen():
    env = _stepped(make_atari("ALE/Pong-v5", obs_type="rgb"), [0, 2] * 10)
    backend = ALEBackend()
    screen = env.unwrapped.ale.getScreenRGB().copy()
    snap = backend.snapshot(env)
    for _ in range(30):
        env.step(3)
    obs = backend.load(env, snap)
    assert obs.shape == (210, 160, 3)
    np.testing.assert_array_equal(obs, screen)


def test_ale_screen_of_ram_snapshot_raises():
    env = _stepped(make_atari("ALE/Pong-v5"), [0])
    payload = decode_snapshot(ALEBackend().snapshot(env))
    with pytest.raises(SnapshotError, match="no screen"):
        ALEBackend.screen_of(payload, (210, 160))


def test_ale_ram_snapshot_into_pixel_env_raises():
    snap = ALEBackend().snapshot(_stepped(make_atari("ALE/Pong-v5"), [0]))
    pix = make_atari("ALE/Pong-v5", obs_type="grayscale")
    pix.reset(seed=0)
    with pytest.raises(SnapshotError, match="no screen"):
        ALEBackend().load(pix, snap)


# -- MuJoCo backend ----------------------------------------------------------------------
def test_mujoco_backend_restores_state_goal_and_time_limit():
    env = FetchExploreEnvFactory("FetchPickAndPlace-v4", seed=0)()
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(7):
        env.step(rng.uniform(-1, 1, 4))
    backend = MujocoBackend()
    u = env.unwrapped
    qpos, qvel, goal = u.data.qpos.copy(), u.data.qvel.copy(), u.goal.copy()
    time_limit = env.env
    while not hasattr(time_limit, "_elapsed_steps"):
        time_limit = time_limit.env
    assert time_limit._elapsed_steps == 7
    snap = backend.snapshot(env, size=8192)
    for _ in range(5):
        env.step(rng.uniform(-1, 1, 4))
    u.goal = goal + 0.1
    assert time_limit._elapsed_steps == 12
    obs = backend.load(env, snap)
    np.testing.assert_array_equal(u.data.qpos, qpos)
    np.testing.assert_array_equal(u.data.qvel, qvel)
    np.testing.assert_array_equal(u.goal, goal)
    np.testing.assert_array_equal(obs["desired_goal"], goal)
    assert time_limit._elapsed_steps == 7


def test_mujoco_restored_time_limit_truncates_on_time():
    env = FetchExploreEnvFactory("FetchReach-v4", max_episode_steps=12)()
    env.reset()
    zero = np.zeros(4)
    for _ in range(8):
        env.step(zero)
    snap = MujocoBackend().snapshot(env)
    for _ in range(4):
        *_, truncated, _ = env.step(zero)
    assert truncated
    MujocoBackend().load(env, snap)
    flags = [env.step(zero)[3] for _ in range(4)]
    assert flags == [False, False, False, True]


def _raw_fetch():
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    return gym.make("FetchPickAndPlace-v4", disable_env_checker=True)


def test_mujoco_restore_behind_refresh_wrapper_reproduces_continuation():
    from torchrl_goexplore.envs import MujocoRefreshWrapper

    src, dst = MujocoRefreshWrapper(_raw_fetch()), MujocoRefreshWrapper(_raw_fetch())
    src.reset(seed=0)
    dst.reset(seed=0)
    rng = np.random.default_rng(0)
    for _ in range(10):
        obs, *_ = src.step(rng.uniform(-1, 1, 4))
    backend = MujocoBackend()
    restored = backend.load(dst, backend.snapshot(src))
    actions = rng.uniform(-1, 1, (10, 4))
    a = np.stack([src.step(x)[0]["observation"] for x in actions])
    b = np.stack([dst.step(x)[0]["observation"] for x in actions])
    np.testing.assert_array_equal(b, a)
    np.testing.assert_array_equal(restored["observation"], obs["observation"])


def test_mujoco_restore_plain_fetch_env_reproduces_continuation():
    """Without the refresh wrapper too: the snapshot carries mj_step's stale kinematics."""
    src, dst = _raw_fetch(), _raw_fetch()
    src.reset(seed=0)
    dst.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(10):
        obs, *_ = src.step(rng.uniform(-1, 1, 4))
    backend = MujocoBackend()
    restored = backend.load(dst, backend.snapshot(src))
    actions = rng.uniform(-1, 1, (10, 4))
    a = np.stack([src.step(x)[0]["observation"] for x in actions])
    b = np.stack([dst.step(x)[0]["observation"] for x in actions])
    np.testing.assert_array_equal(b, a)
    np.testing.assert_array_equal(restored["observation"], obs["observation"])


def test_mujoco_snapshot_of_old_layout_refused():
    env = FetchExploreEnvFactory("FetchReach-v4")()
    env.reset()
    backend = MujocoBackend()
    for old in (0, 1):  # 1: the uncompressed payload of earlier versions
        snap = encode_snapshot(backend.backend_id, backend.fingerprint(env), b"x" * 64, layout=old)
        with pytest.raises(SnapshotError, match=f"layout {old}, this backend reads layout 2"):
            backend.load(env, snap)


def test_mujoco_snapshot_with_a_corrupt_compressed_body_refused():
    env = FetchExploreEnvFactory("FetchReach-v4")()
    env.reset()
    backend = MujocoBackend()
    payload = bytearray(backend.clone(env))
    payload[-5] ^= 0xFF  # inside the compressed body (the header's checksum is rebuilt)
    snap = encode_snapshot(
        backend.backend_id, backend.fingerprint(env), bytes(payload), layout=backend.layout
    )
    with pytest.raises(SnapshotError, match="MuJoCo snapshot"):
        backend.load(env, snap)


def test_mujoco_snapshots_are_compressed():
    env = FetchExploreEnvFactory("FetchPickAndPlace-v4")()
    env.reset()
    rng = np.random.default_rng(0)
    for _ in range(20):
        env.step(rng.uniform(-1, 1, 4))
    import mujoco

    u = env.unwrapped
    raw = 8 * mujoco.mj_stateSize(u.model, mujoco.mjtState.mjSTATE_INTEGRATION)
    assert len(MujocoBackend().clone(env)) < raw / 2


def test_mujoco_default_size_holds_a_snapshot_of_a_plain_env():
    env = _raw_fetch()
    env.reset(seed=0)
    for _ in range(3):
        env.step(np.full(4, 0.5))
    backend = MujocoBackend()
    size = backend.default_size(env)
    assert size % 1024 == 0 and size >= 8192
    assert snapshot_length(backend.snapshot(env, size)) <= size


def test_mujoco_fingerprint_distinguishes_models():
    backend = MujocoBackend()
    reach = FetchExploreEnvFactory("FetchReach-v4")()
    pick = FetchExploreEnvFactory("FetchPickAndPlace-v4")()
    reach.reset()
    pick.reset()
    assert backend.fingerprint(reach) != backend.fingerprint(pick)
    with pytest.raises(SnapshotError, match="another environment"):
        backend.load(reach, backend.snapshot(pick))
