"""StateRestoreTransform: snapshot into the tensordict, restore on reset, replay determinism."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Composite, Unbounded
from torchrl.envs import Compose, EnvBase, GrayScale, GymEnv, ToTensorImage, TransformedEnv

from torchrl_goexplore.envs import (
    ALEBackend,
    AtariExploreEnvFactory,
    BatchedGymEnv,
    FetchExploreEnvFactory,
    SnapshotError,
    StateRestoreTransform,
    decode_snapshot,
    reset_to,
)
from torchrl_goexplore.envs.snapshot import MAGIC


def _rollout(env, td, actions, keys=("observation",)):
    """Steps ``env`` with ``actions`` from ``td``; returns stacked outputs and rewards."""
    obs, rewards = [], []
    for a in actions:
        td = td.clone()
        td["action"] = a
        out = env.step(td)["next"]
        obs.append(out.select(*keys).clone())
        rewards.append(out["reward"].clone())
        td = out.exclude("reward")
    return torch.stack(obs), torch.stack(rewards), td


def _assert_td_equal(a, b):
    assert set(a.keys()) == set(b.keys())
    for k in a.keys():
        assert torch.equal(a[k], b[k]), k


# -- ALE: BatchedGymEnv ------------------------------------------------------------------
@pytest.fixture
def montezuma4():
    env = TransformedEnv(
        BatchedGymEnv(AtariExploreEnvFactory("ALE/MontezumaRevenge-v5"), 4, seed=0),
        StateRestoreTransform(),
    )
    yield env
    env.close()


def test_batched_ale_snapshot_shape(montezuma4):
    montezuma4.reset()
    snap = montezuma4.transform.snapshot()
    assert snap.shape == (4, 16384) and snap.dtype == torch.uint8
    assert montezuma4.transform.snapshot([1, 3]).shape == (2, 16384)
    assert montezuma4.transform.snapshot(2).shape == (16384,)
    assert torch.equal(montezuma4.transform.snapshot(2), snap[2])
    # the default mode declares nothing: rollouts carry no snapshots
    assert "sim_state" not in montezuma4.state_spec.keys()
    assert "sim_state" not in montezuma4.observation_spec.keys()


def test_batched_ale_restore_replay_is_deterministic(montezuma4):
    env = montezuma4
    gen = torch.Generator().manual_seed(0)
    td = env.reset()
    for _ in range(15):
        td = td.clone()
        td["action"] = torch.randint(0, 8, (4,), generator=gen)
        td = env.step(td)["next"].exclude("reward")
    obs_at_snapshot = td["observation"].clone()
    snap = env.transform.snapshot()
    actions = torch.randint(0, 8, (30, 4), generator=gen)

    # the original continuation
    ref_obs, ref_rew, _ = _rollout(env, td, actions)
    assert not torch.equal(ref_obs[-1]["observation"], obs_at_snapshot)

    replays = []
    for _ in range(2):
        restored = reset_to(env, snap)
        assert torch.equal(restored["observation"], obs_at_snapshot)
        assert not restored["done"].any()
        replays.append(_rollout(env, restored, actions))
    for obs, rew, _ in replays:
        _assert_td_equal(obs, ref_obs)
        assert torch.equal(rew, ref_rew)


def test_batched_ale_partial_restore(montezuma4):
    env = montezuma4
    start = env.reset()["observation"].clone()
    td = start
    gen = torch.Generator().manual_seed(1)
    td = env.reset()
    for _ in range(10):
        td = td.clone()
        td["action"] = torch.randint(0, 8, (4,), generator=gen)
        td = env.step(td)["next"].exclude("reward")
    moved = td["observation"].clone()
    snap = env.transform.snapshot()
    snap[1] = 0  # no snapshot: ordinary reset
    for _ in range(5):
        td = td.clone()
        td["action"] = torch.randint(0, 8, (4,), generator=gen)
        td = env.step(td)["next"].exclude("reward")
    out = reset_to(env, snap)
    for i in (0, 2, 3):
        assert torch.equal(out["observation"][i], moved[i])
    assert torch.equal(out["observation"][1], start[1])


def test_batched_ale_restore_respects_reset_mask(montezuma4):
    env = montezuma4
    start = env.reset()
    snap = env.transform.snapshot()
    gen = torch.Generator().manual_seed(2)
    td = start
    for _ in range(10):
        td = td.clone()
        td["action"] = torch.randint(0, 8, (4,), generator=gen)
        td = env.step(td)["next"].exclude("reward")
    ram_now = np.stack([e.unwrapped.ale.getRAM() for e in env.base_env.envs])
    assert not np.array_equal(ram_now, start["observation"].numpy())
    mask = torch.tensor([[True], [False], [False], [True]])
    # TorchRL's partial-reset convention: entries not reset come from the input tensordict
    inp = td.clone().update({"_reset": mask})
    env.transform.restore_at_reset(snap)
    out = env.reset(inp)
    now = env.transform.snapshot()
    for i in range(4):
        if mask[i]:
            assert torch.equal(now[i], snap[i])
            assert torch.equal(out["observation"][i], start["observation"][i])
        else:
            np.testing.assert_array_equal(env.base_env.envs[i].unwrapped.ale.getRAM(), ram_now[i])
            assert torch.equal(out["observation"][i], td["observation"][i])


def test_snapshot_on_step_restores_that_step():
    env = TransformedEnv(
        BatchedGymEnv(AtariExploreEnvFactory("ALE/Pong-v5"), 2),
        StateRestoreTransform(snapshot_on_step=True),
    )
    td = env.reset()
    assert td["sim_state"].shape == (2, 16384)
    assert "sim_state" in env.observation_spec.keys()
    outs = []
    for a in ([2, 3], [3, 2], [0, 1]):
        td = td.clone()
        td["action"] = torch.tensor(a)
        out = env.step(td)["next"]
        outs.append(out.clone())
        td = out.exclude("reward")
    assert (outs[0]["sim_state"][:, :4].numpy() == np.frombuffer(MAGIC, np.uint8)).all()
    restored = env.reset(TensorDict({"sim_state": outs[0]["sim_state"]}, [2]))
    assert torch.equal(restored["observation"], outs[0]["observation"])
    env.close()


def test_transform_snapshot_size_too_small():
    env = TransformedEnv(
        BatchedGymEnv(AtariExploreEnvFactory("ALE/Pong-v5"), 2),
        StateRestoreTransform(snapshot_size=64),
    )
    env.reset()
    with pytest.raises(SnapshotError, match="snapshot_size=64"):
        env.transform.snapshot()
    env.close()


def test_restore_wrong_game_raises():
    pong = TransformedEnv(
        BatchedGymEnv(AtariExploreEnvFactory("ALE/Pong-v5"), 1), StateRestoreTransform()
    )
    mr = TransformedEnv(
        BatchedGymEnv(AtariExploreEnvFactory("ALE/MontezumaRevenge-v5"), 1),
        StateRestoreTransform(),
    )
    pong.reset()
    mr.reset()
    snap = pong.transform.snapshot()
    with pytest.raises(SnapshotError, match="another environment"):
        reset_to(mr, snap)


# -- ALE: torchrl GymEnv -----------------------------------------------------------------
def _pong_gymenv(obs_type):
    return TransformedEnv(
        GymEnv("ALE/Pong-v5", obs_type=obs_type, frame_skip=4, repeat_action_probability=0.0),
        StateRestoreTransform(),
    )


def _onehots(n, k, seed):
    gen = torch.Generator().manual_seed(seed)
    idx = torch.randint(0, k, (n,), generator=gen)
    return torch.nn.functional.one_hot(idx, k).to(torch.int64)


@pytest.mark.parametrize("obs_type", ["ram", "grayscale"])
def test_gymenv_pong_restore_replay_is_deterministic(obs_type):
    env = _pong_gymenv(obs_type)
    assert env.action_spec.shape == (6,)
    td = env.reset()
    _, _, td = _rollout(env, td, _onehots(40, 6, seed=0))
    obs_at_snapshot = td["observation"].clone()
    snap = env.transform.snapshot()
    assert snap.shape == ((16384,) if obs_type == "ram" else (65536,))
    actions = _onehots(40, 6, seed=1)
    ref_obs, ref_rew, _ = _rollout(env, td, actions)
    assert not torch.equal(ref_obs[-1]["observation"], obs_at_snapshot)
    for _ in range(2):
        restored = reset_to(env, snap)
        assert torch.equal(restored["observation"], obs_at_snapshot)
        obs, rew, _ = _rollout(env, restored, actions)
        _assert_td_equal(obs, ref_obs)
        assert torch.equal(rew, ref_rew)
    env.close()


def test_gymenv_pong_grayscale_restore_returns_stored_screen():
    env = _pong_gymenv("grayscale")
    td = env.reset()
    _, _, td = _rollout(env, td, _onehots(30, 6, seed=3))
    snap = env.transform.snapshot()
    stored = ALEBackend.screen_of(decode_snapshot(snap), (210, 160))
    assert torch.equal(td["observation"], torch.from_numpy(stored.copy()))
    _, _, later = _rollout(env, td, _onehots(30, 6, seed=4))
    assert not torch.equal(later["observation"], td["observation"])
    restored = reset_to(env, snap)
    assert restored["observation"].shape == (210, 160)
    assert torch.equal(restored["observation"], torch.from_numpy(stored.copy()))
    env.close()


def test_gymenv_reset_without_snapshot_is_plain_reset():
    env = _pong_gymenv("ram")
    first = env.reset()["observation"].clone()
    _rollout(env, env.reset(), _onehots(10, 6, seed=5))
    empty = torch.zeros(env.transform.snapshot_size, dtype=torch.uint8)
    again = reset_to(env, empty)
    assert torch.equal(again["observation"], first)
    env.close()


# -- MuJoCo: Fetch -----------------------------------------------------------------------
FETCH_KEYS = ("observation", "achieved_goal", "desired_goal")


@pytest.fixture
def fetch2():
    env = TransformedEnv(
        BatchedGymEnv(FetchExploreEnvFactory("FetchPickAndPlace-v4", seed=0), 2, seed=0),
        StateRestoreTransform(),
    )
    yield env
    env.close()


def _fetch_actions(n, seed):
    gen = torch.Generator().manual_seed(seed)
    return torch.rand(n, 2, 4, generator=gen) * 2 - 1


def test_fetch_restore_replay_is_bitwise_deterministic(fetch2):
    env = fetch2
    td = env.reset()
    _, _, td = _rollout(env, td, _fetch_actions(12, seed=0), FETCH_KEYS)
    snap = env.transform.snapshot()
    assert snap.shape == (2, env.transform.snapshot_size)
    actions = _fetch_actions(20, seed=1)
    replays = []
    for _ in range(3):
        restored = reset_to(env, snap)
        replays.append(_rollout(env, restored, actions, FETCH_KEYS))
    for obs, rew, _ in replays[1:]:
        _assert_td_equal(obs, replays[0][0])
        assert torch.equal(rew, replays[0][1])
    # the replay actually moved the arm
    assert not torch.equal(replays[0][0][0]["observation"], replays[0][0][-1]["observation"])


def test_fetch_restore_restores_goal(fetch2):
    env = fetch2
    td = env.reset()
    goal = td["desired_goal"].clone()
    snap = env.transform.snapshot()
    for sub in env.base_env.envs:
        sub.unwrapped.goal = sub.unwrapped.goal + 0.05
    assert not np.allclose(env.base_env.envs[0].unwrapped.goal, goal[0].numpy())
    restored = reset_to(env, snap)
    assert torch.equal(restored["desired_goal"], goal)
    for i, sub in enumerate(env.base_env.envs):
        np.testing.assert_array_equal(sub.unwrapped.goal, goal[i].numpy())


def test_fetch_restore_restores_time_limit(fetch2):
    env = fetch2
    td = env.reset()
    _, _, td = _rollout(env, td, _fetch_actions(6, seed=2), FETCH_KEYS)
    snap = env.transform.snapshot()
    _rollout(env, td, _fetch_actions(9, seed=3), FETCH_KEYS)
    assert [_elapsed(e) for e in env.base_env.envs] == [15, 15]
    reset_to(env, snap)
    assert [_elapsed(e) for e in env.base_env.envs] == [6, 6]


def _elapsed(env):
    while not hasattr(env, "_elapsed_steps"):
        env = env.env
    return env._elapsed_steps


def test_fetch_restore_reproduces_original_continuation(fetch2):
    # FetchSuccessWrapper refreshes the kinematics after each step, so a restored env is
    # bit for bit the env it was cloned from
    env = fetch2
    td = env.reset()
    _, _, td = _rollout(env, td, _fetch_actions(12, seed=0), FETCH_KEYS)
    at_snapshot = td.select(*FETCH_KEYS).clone()
    snap = env.transform.snapshot()
    actions = _fetch_actions(20, seed=1)
    ref_obs, ref_rew, _ = _rollout(env, td, actions, FETCH_KEYS)
    restored = reset_to(env, snap)
    obs, rew, _ = _rollout(env, restored, actions, FETCH_KEYS)
    _assert_td_equal(restored.select(*FETCH_KEYS), at_snapshot)
    _assert_td_equal(obs, ref_obs)


# -- no backend --------------------------------------------------------------------------
def test_no_backend_gymenv_raises_type_error():
    env = TransformedEnv(GymEnv("CartPole-v1"), StateRestoreTransform())
    with pytest.raises(TypeError, match="no snapshot backend for CartPoleEnv"):
        env.reset()
        env.transform.snapshot()


def test_no_backend_batched_raises_type_error():
    env = TransformedEnv(BatchedGymEnv(lambda: gym.make("CartPole-v1"), 2), StateRestoreTransform())
    with pytest.raises(TypeError, match="no snapshot backend"):
        env.reset()
        env.transform.snapshot()


class _NotGym(EnvBase):
    """A minimal TorchRL env that wraps no gymnasium env."""

    def __init__(self):
        super().__init__(batch_size=torch.Size([]))
        self.observation_spec = Composite(observation=Unbounded(shape=(1,)))
        self.action_spec = Unbounded(shape=(1,))
        self.reward_spec = Unbounded(shape=(1,))

    def _reset(self, tensordict=None, **kwargs):
        return TensorDict(
            {"observation": torch.zeros(1), "done": torch.zeros(1, dtype=torch.bool)}, []
        )

    def _step(self, tensordict):
        return TensorDict(
            {
                "observation": torch.zeros(1),
                "reward": torch.zeros(1),
                "done": torch.zeros(1, dtype=torch.bool),
            },
            [],
        )

    def _set_seed(self, seed):
        pass


def test_non_gym_env_raises_type_error():
    env = TransformedEnv(_NotGym(), StateRestoreTransform(snapshot_size=64))
    with pytest.raises(TypeError, match="needs an env with a restore backend"):
        env.reset()
        env.transform.snapshot()


# -- the place in the stack: after observation transforms a restore is refused ------------
def _pong():
    return GymEnv("ALE/Pong-v5", frame_skip=4, repeat_action_probability=0.0)


def test_restore_after_observation_transforms_is_refused():
    env = TransformedEnv(_pong(), Compose(ToTensorImage(), GrayScale(), StateRestoreTransform()))
    env.reset()
    snap = env.transform[2].snapshot()
    with pytest.raises(TypeError, match="comes after ToTensorImage, GrayScale.*insert_transform"):
        reset_to(env, snap)
    env.close()


def test_restore_first_in_the_stack_gives_the_transformed_observation():
    env = TransformedEnv(_pong(), Compose(StateRestoreTransform(), ToTensorImage(), GrayScale()))
    env.set_seed(0)
    data = env.rollout(6)
    snap = env.transform[0].snapshot()
    env.rollout(4)
    restored = reset_to(env, snap)
    assert restored["pixels"].shape == (1, 210, 160) and restored["pixels"].dtype == torch.float32
    assert torch.equal(restored["pixels"], data[-1]["next", "pixels"])
    env.close()
