"""The demonstration buffer: sampling modes, save / load, Minari export, reward scaling."""

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from torchrl_goexplore.data import DemoBuffer, reward_multiplier, reward_scaling_transform


def _demo(n, value):
    return TensorDict(
        {
            "observation": torch.full((n, 4), value, dtype=torch.uint8),
            "action": torch.arange(n),
            "reward": torch.ones(n, 1),
            "done": torch.zeros(n, 1, dtype=torch.bool),
            "returns": torch.full((n, 1), float(value)),
            "step": torch.arange(n),
        },
        [n],
    )


def _buffer(tmp_path=None, memmap=False):
    buf = DemoBuffer(100, scratch_dir=None if tmp_path is None else tmp_path, memmap=memmap)
    buf.add_demo(_demo(12, 1), "a")
    buf.add_demo(_demo(5, 2), "b")
    buf.add_demo(_demo(30, 3), "c")
    return buf


def test_whole_demos_and_lengths():
    buf = _buffer()
    assert buf.num_demos == 3 and buf.lengths() == [12, 5, 30]
    assert buf.demo(1)["observation"].unique().tolist() == [2]
    for _ in range(10):
        d = buf.sample_demo()
        assert d["demo_id"].unique().numel() == 1
        assert len(d) == [12, 5, 30][int(d["demo_id"][0])]
    with pytest.raises(IndexError):
        buf.demo(3)


def test_slices_are_contiguous_inside_one_demo():
    buf = _buffer()
    s = buf.sample_slices(8, slice_len=6).reshape(8, 6)
    assert (s["demo_id"] == s["demo_id"][:, :1]).all()
    assert (s["step"][:, 1:] - s["step"][:, :-1] == 1).all()
    assert not (s["demo_id"] == 1).any()  # demo b is shorter than the slice
    with pytest.raises(ValueError, match="no demonstration"):
        buf.sample_slices(1, slice_len=31)


def test_single_steps_cover_all_demos():
    ids = _buffer().sample_steps(2000)["demo_id"]
    counts = torch.bincount(ids, minlength=3).double() / 2000
    assert torch.allclose(
        counts, torch.tensor([12.0, 5.0, 30.0], dtype=torch.float64) / 47, atol=0.05
    )


def test_capacity_error():
    buf = DemoBuffer(10, memmap=False)
    with pytest.raises(ValueError, match="holds 10 steps"):
        buf.add_demo(_demo(11, 1))


def test_save_load_round_trip(tmp_path):
    buf = _buffer(tmp_path / "scratch", memmap=True)
    buf.save(tmp_path / "saved")
    loaded = DemoBuffer.load(tmp_path / "saved")
    assert loaded.lengths() == [12, 5, 30] and loaded.sources == ["a", "b", "c"]
    for i in range(3):
        assert (loaded.demo(i) == buf.demo(i)).all()
    with pytest.raises(FileNotFoundError):
        DemoBuffer.load(tmp_path / "missing")


def test_reward_multiplier_against_hand_computation():
    buf = _buffer()
    mu = (12 * 1 + 5 * 2 + 30 * 3) / 47
    assert reward_multiplier(buf) == pytest.approx(10 / mu)
    assert reward_multiplier([np.array([1.0, -3.0])], c=4) == pytest.approx(2.0)
    assert float(reward_scaling_transform(buf).scale) == pytest.approx(10 / mu)
    with pytest.raises(ValueError, match="no reward"):
        reward_multiplier([np.zeros(3)])


def test_minari_export(tmp_path, fetch_success_archive):
    from torchrl_goexplore.data import extract_robotics_demos, replay_demonstration
    from torchrl_goexplore.data.minari_export import export_minari
    from torchrl_goexplore.envs import FetchExploreEnvFactory

    env_fn = FetchExploreEnvFactory(seed=0)
    traj = extract_robotics_demos(fetch_success_archive, count=2)
    buf = DemoBuffer(sum(len(t) for t in traj), memmap=False)
    for t in traj:
        buf.add_demo(replay_demonstration(env_fn, t, snapshot_every=5))
    info = export_minari(buf, "goexplore/test-v0", env_fn, tmp_path / "minari")
    assert info["episodes"] == len(traj) and info["steps"] == sum(len(t) for t in traj)
    import minari

    dataset = minari.load_dataset("goexplore/test-v0")
    episodes = list(dataset.iterate_episodes())
    assert len(episodes) == 2
    first = episodes[0]
    assert first.observations["observation"].shape[0] == len(first.actions) + 1
    assert np.array_equal(first.actions, buf.demo(0)["action"].numpy())
    env = dataset.recover_environment()  # the dataset records the env it was made in
    obs, _ = env.reset(seed=0)
    assert set(obs) == set(first.observations) and env.spec.id == "FetchPickAndPlace-v4"
    env.close()
    from torchrl.data.datasets import MinariExperienceReplay

    replay = MinariExperienceReplay(
        "goexplore/test-v0", batch_size=8, root=tmp_path / "torchrl", load_from_local_minari=True
    )
    assert len(replay) == sum(buf.lengths())
    keys = set(replay[:].keys(True, True))
    assert {"action", ("observation", "observation"), ("next", "reward")} <= keys
    loaded = replay[:]["action"][: len(buf.demo(0))]
    if not loaded.any():
        # torchrl 0.14.1 fills the dataset's tensordict in memory, then writes its storage
        # with memmap_like (minari_data.py, _download_and_preproc), which keeps the
        # structure and drops the values: every action reads 0. With that one call writing
        # the values (memmap), the same export reads back exactly: the gap is TorchRL's.
        from tensordict import TensorDict

        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(TensorDict, "memmap_like", _memmap_with_values)
            fixed = MinariExperienceReplay(
                "goexplore/test-v0",
                batch_size=8,
                root=tmp_path / "fixed",
                load_from_local_minari=True,
            )
        assert torch.equal(fixed[:]["action"][: len(buf.demo(0))], buf.demo(0)["action"])
        pytest.xfail("torchrl 0.14.1 MinariExperienceReplay stores zeros (memmap_like)")
    assert torch.equal(loaded, buf.demo(0)["action"])


def _memmap_with_values(td, prefix=None, *args, **kwargs):
    """``memmap_like`` as TorchRL's Minari loader needs it: the values written too."""
    return td.memmap(prefix, existsok=True)


def test_slices_come_from_torchrls_slice_sampler_and_follow_new_demos():
    from torchrl.data.replay_buffers.samplers import SliceSampler

    buf = _buffer()
    buf.sample_slices(2, slice_len=6)
    assert isinstance(buf._slice_samplers[6], SliceSampler)
    buf.add_demo(_demo(40, 4), "d")  # a new demonstration: the cached boundaries go
    ids = buf.sample_slices(400, slice_len=31)["demo_id"].unique().tolist()
    assert ids == [3]  # the only demonstration of 31 steps or more


def test_a_buffer_saved_with_a_sampler_state_still_loads(tmp_path):
    import json

    buf = _buffer(tmp_path / "scratch", memmap=True)
    buf.save(tmp_path / "saved")
    old = tmp_path / "saved" / "sampler"  # what earlier releases wrote beside the storage
    old.mkdir(exist_ok=True)
    (old / "sampler.json").write_text(
        json.dumps({"mode": "steps", "slice_len": 32, "demo_key": "demo_id"})
    )
    loaded = DemoBuffer.load(tmp_path / "saved")
    assert loaded.lengths() == [12, 5, 30] and loaded.num_demos == 3
    assert loaded.sample_slices(4, slice_len=6).shape == torch.Size([24])


@pytest.mark.parametrize("name", ["action", "returns", "observation"])
def test_flipped_bytes_in_a_saved_buffer_are_refused_naming_the_file(tmp_path, name):
    from torchrl_goexplore.data.buffer import DemoBufferError

    _buffer(tmp_path / "scratch", memmap=True).save(tmp_path / "saved")
    rng = np.random.default_rng(0)
    (file,) = (tmp_path / "saved").rglob(f"{name}.memmap")
    data = bytearray(file.read_bytes())
    for i in rng.choice(len(data), size=min(64, len(data)), replace=False):
        data[i] ^= 0xFF
    file.write_bytes(bytes(data))
    with pytest.raises(DemoBufferError, match=f"{name}.memmap is corrupt"):
        DemoBuffer.load(tmp_path / "saved")


def test_a_buffer_without_its_manifest_is_refused(tmp_path):
    from torchrl_goexplore.data.buffer import DemoBufferError

    _buffer(tmp_path / "scratch", memmap=True).save(tmp_path / "saved")
    (tmp_path / "saved" / "manifest.json").unlink()
    with pytest.raises(DemoBufferError, match="manifest.json: missing.*goexplore demos"):
        DemoBuffer.load(tmp_path / "saved")
