"""GoExploreCollector end to end on Montezuma's Revenge (RAM and downscaled) and Fetch."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cells import DONE_CELL, DownscaleCells
from torchrl_goexplore.cells.downscale import DynamicRepresentationConfig
from torchrl_goexplore.envs import (
    ALEBackend,
    AtariExploreEnvFactory,
    FetchExploreEnvFactory,
    decode_snapshot,
)
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.explore.checkpoint import restore_collector, save_collector
from torchrl_goexplore.tasks.fetch import FetchCells
from torchrl_goexplore.tasks.montezuma import MontezumaCells, MontezumaSelectionWeights

MR = "ALE/MontezumaRevenge-v5"
COLUMNS = ("cells", "score", "length", "seen", "chosen", "chosen_since_new", "traj_entry")


def _replay_mismatches(factory, cell_of, archive):
    """Replays every stored trajectory from ``reset(seed=0)``; lists the cells that differ."""
    env = factory()
    bad = []
    for row, cell in enumerate(archive.cells.tolist()):
        actions, rewards = archive.actions_and_rewards(cell)
        obs, _ = env.reset(seed=0)
        score, terminated = 0.0, False
        for a in actions:
            obs, r, terminated, truncated, _ = env.step(a if a.ndim else int(a))
            score += r
        reached = DONE_CELL if terminated else cell_of(obs)
        ok = (
            reached == cell
            and score == archive.score[row]
            and len(actions) == archive.length[row]
            and float(rewards.sum()) == score
        )
        if not ok:
            bad.append(cell)
    env.close()
    return bad


def _ram_cell(cells):
    return lambda obs: int(cells.cells(torch.from_numpy(obs)[None])[0])


def _fetch_cell(cells):
    def cell_of(obs):
        o = torch.from_numpy(obs["observation"])[None]
        g = torch.from_numpy(obs["desired_goal"])[None]
        return int(cells.cells_from(o, g)[0])

    return cell_of


def _assert_valid_archive(archive):
    assert len(np.unique(archive.cells)) == len(archive)
    assert all(archive.row(c) == i for i, c in enumerate(archive.cells))
    assert (archive.length >= 0).all()
    for c in archive.cells:
        assert len(archive.actions_and_rewards(c)[0]) == archive.length[archive.row(c)]


# -- Montezuma, one process --------------------------------------------------------------
@pytest.fixture
def mr_collector():
    collector = GoExploreCollector(
        AtariExploreEnvFactory(MR),
        cell_repr=MontezumaCells(),
        frames_per_batch=160,
        steps=20,
        seed=0,
    )
    yield collector
    collector.close()


def test_montezuma_collector_iterations(mr_collector):
    c = mr_collector
    sizes = [len(c.archive)]
    assert sizes == [1]
    for it in range(4):
        frames_before = c.frames
        batch = c.step()
        assert batch.batch_size == (8, 20)
        assert batch["action"].shape == (8, 20) and batch["action"].dtype == torch.int64
        nxt = batch["next"]
        assert nxt["reward"].shape == (8, 20, 1) and nxt["done"].shape == (8, 20, 1)
        assert batch["cell"].shape == (8, 20) and batch["collector", "mask"].dtype == torch.bool
        mask = batch["collector", "mask"]
        # frames = 4 x valid steps; a rollout stops at its episode's end
        assert c.frames - frames_before == 4 * int(mask.sum())
        done = nxt["done"].squeeze(-1)
        terminated, truncated = nxt["terminated"].squeeze(-1), nxt["truncated"].squeeze(-1)
        assert torch.equal(done[mask], (terminated | truncated)[mask])
        for row in range(8):
            valid = mask[row].nonzero().flatten()
            n = len(valid)
            assert torch.equal(valid, torch.arange(n))
            # every rollout ends done: its episode ended (the end-of-episode cell), or the
            # step budget cut it (truncated: the collector does not continue it)
            assert done[row, n - 1] and not done[row, : n - 1].any()
            if nxt["cell"][row, n - 1] != DONE_CELL:
                assert n == 20 and truncated[row, n - 1] and not terminated[row, n - 1]
            # the root cell is the cell the action was taken in
            assert batch["cell"][row, 0] == batch["start_cell"][row, 0]
            assert torch.equal(batch["cell"][row, 1:n], nxt["cell"][row, : n - 1])
        assert batch["collector", "traj_ids"][:, 0].tolist() == list(range(8 * it, 8 * it + 8))
        # every visited cell is in the archive
        for cell in nxt["cell"][mask].unique().tolist():
            assert cell in c.archive
        stats = batch["stats"]
        assert stats["frames"] == c.frames and stats["iterations"] == it + 1
        assert stats["cells"] == len(c.archive) - int(DONE_CELL in c.archive)
        sizes.append(len(c.archive))
    assert sizes == sorted(sizes) and sizes[-1] > 5
    assert c.iterations == 4 and c.env_steps * 4 == c.frames
    a = c.archive
    assert a.chosen.sum() == 4 * 8
    start_row = 0
    assert (np.delete(a.seen, start_row) > 0).all()
    assert a.found_at[start_row] == 0
    _assert_valid_archive(a)
    assert _replay_mismatches(AtariExploreEnvFactory(MR), _ram_cell(c.cell_repr), a) == []
    # score milestones: (frames, best finished score), both increasing
    ms = c.score_milestones
    if DONE_CELL in a:
        assert ms and ms[-1][1] == a.done_score
        assert all(f0 < f1 and s0 < s1 for (f0, s0), (f1, s1) in zip(ms, ms[1:]))
        assert all(0 < f <= c.frames for f, _ in ms)
    else:
        assert ms == []


def test_iterating_stops_at_total_frames():
    c = GoExploreCollector(
        AtariExploreEnvFactory(MR),
        cell_repr=MontezumaCells(),
        frames_per_batch=40,
        steps=10,
        total_frames=300,
    )
    batches = list(c)
    c.close()
    assert c.frames >= 300 and c.frames - 4 * 4 * 10 < 300
    assert len(batches) == c.iterations


def test_save_restore_from(mr_collector, tmp_path):
    c = mr_collector
    for _ in range(3):
        c.step()
    save_collector(c, tmp_path, config={"run": "test"})
    assert (tmp_path / "archive.npz").exists() and (tmp_path / "collector.json").exists()
    fresh = GoExploreCollector(
        AtariExploreEnvFactory(MR),
        cell_repr=MontezumaCells(),
        frames_per_batch=160,
        steps=20,
        seed=0,
    )
    try:
        restore_collector(fresh, tmp_path)
        for col in COLUMNS:
            np.testing.assert_array_equal(getattr(fresh.archive, col), getattr(c.archive, col))
        assert fresh.archive.snapshots == c.archive.snapshots
        np.testing.assert_array_equal(fresh.archive.log.action.view(), c.archive.log.action.view())
        np.testing.assert_array_equal(fresh.archive.log.parent.view(), c.archive.log.parent.view())
        assert (fresh.frames, fresh.env_steps, fresh.iterations) == (
            c.frames,
            c.env_steps,
            c.iterations,
        )
        assert fresh.stats()["cells"] == c.stats()["cells"]
        assert fresh.score_milestones == c.score_milestones
        # the selection rng was restored: both pick the same cells next
        size = len(c.archive)
        a, b = c.step(), fresh.step()
        assert torch.equal(a["start_cell"], b["start_cell"])
        assert (
            fresh.iterations == 4
            and fresh.frames > c.frames - int(a["collector", "mask"].sum()) * 4
        )
        assert len(fresh.archive) >= size
        for _ in range(2):
            fresh.step()
        assert fresh.archive.chosen.sum() == 6 * 8
        _assert_valid_archive(fresh.archive)
        bad = _replay_mismatches(
            AtariExploreEnvFactory(MR), _ram_cell(fresh.cell_repr), fresh.archive
        )
        assert bad == []
    finally:
        fresh.close()


def test_resume_via_archive_argument(mr_collector, tmp_path):
    c = mr_collector
    c.step()
    c.archive.save(tmp_path / "a.npz")
    loaded = Archive.load(tmp_path / "a.npz")
    d = GoExploreCollector(
        AtariExploreEnvFactory(MR),
        cell_repr=MontezumaCells(),
        frames_per_batch=40,
        steps=10,
        archive=loaded,
    )
    try:
        assert d.archive is loaded and loaded.fields_fn is not None
        d.step()
        assert len(d.archive) >= len(c.archive)
        assert d.archive.stats()["rooms"] >= 1
    finally:
        d.close()


def test_record_finished_episodes():
    c = GoExploreCollector(
        AtariExploreEnvFactory(MR),
        cell_repr=MontezumaCells(),
        frames_per_batch=160,
        steps=20,
        record_finished_min_score=0.0,
    )
    try:
        n_done = 0
        for _ in range(3):
            batch = c.step()
            # episodes that ended (not rollouts cut by the step budget)
            ended = (batch["next", "cell"] == DONE_CELL) & batch["collector", "mask"]
            n_done += int(ended.sum())
        f = c.archive.finished
        assert n_done > 0 and len(f["entry"]) == n_done
        env = AtariExploreEnvFactory(MR)()
        for entry, score, length in zip(f["entry"], f["score"], f["length"]):
            actions, rewards = c.archive.log.trajectory(int(entry))
            assert len(actions) == length and float(rewards.sum()) == score
            env.reset(seed=0)
            outs = [env.step(int(a)) for a in actions]
            assert outs[-1][2] and not any(o[2] for o in outs[:-1])  # ends exactly there
            assert sum(o[1] for o in outs) == score
    finally:
        c.close()
    high = GoExploreCollector(
        AtariExploreEnvFactory(MR), cell_repr=MontezumaCells(), frames_per_batch=80, steps=20,
        record_finished_min_score=1e9,
    )  # fmt: skip
    try:
        high.step()
        assert len(high.archive.finished["entry"]) == 0
    finally:
        high.close()


def test_max_cells_cap_in_collector():
    c = GoExploreCollector(
        AtariExploreEnvFactory(MR),
        cell_repr=MontezumaCells(),
        frames_per_batch=160,
        steps=20,
        max_cells=4,
    )
    try:
        with pytest.warns(UserWarning, match="archive cap"):
            for _ in range(3):
                c.step()
        assert c.stats()["cells"] == 4  # the end-of-episode row is not counted
        assert c.stats()["refused_cells"] > 0
        _assert_valid_archive(c.archive)
    finally:
        c.close()


def test_batch_score_uses_score_at_selection_time(mr_collector):
    c = mr_collector
    start = int(c.archive.cells[0])
    # a second cell holding the start state with a higher score: rollouts from it reach
    # the start cell with that score, improving it during the iteration
    c.archive.offer(start + 1, 5.0, 0, c.archive.snapshots[0], -1)
    scores_before = {int(k): float(s) for k, s in zip(c.archive.cells, c.archive.score)}
    batch = c.step()
    first = batch["start_cell"][:, 0].tolist()
    assert set(first) == {start, start + 1}
    for row, cell in enumerate(first):
        expected = scores_before[cell] + batch["next", "reward"][row, :, 0].double().cumsum(0)
        assert torch.equal(batch["next", "score"][row], expected)


# -- several workers ---------------------------------------------------------------------
def test_two_workers():
    c = GoExploreCollector(
        AtariExploreEnvFactory(MR),
        cell_repr=MontezumaCells(),
        frames_per_batch=40,
        steps=10,
        num_workers=2,
    )
    try:
        assert c.num_workers == 2
        for _ in range(3):
            before = c.frames
            batch = c.step()
            assert batch.batch_size == (4, 10)
            assert c.frames - before == 4 * int(batch["collector", "mask"].sum())
        a = c.archive
        assert len(a) > 1 and a.chosen.sum() == 12
        _assert_valid_archive(a)
        assert _replay_mismatches(AtariExploreEnvFactory(MR), _ram_cell(c.cell_repr), a) == []
    finally:
        c.close()
    for k in c._workers.workers:  # the worker processes exit on close
        k.proc.join(timeout=10)
        assert k.proc.exitcode is not None


# -- argument checks ---------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"frames_per_batch": 0}, "frames_per_batch"),
        ({"frames_per_batch": 150, "steps": 100}, "frames_per_batch"),
        ({"frames_per_batch": 200, "steps": 100, "num_workers": 3}, "num_workers"),
        ({"num_workers": 0}, "num_workers"),
        ({"steps": 0}, "steps"),
        ({"frames_per_step": 0}, "frames_per_step"),
        ({"dynamic": DynamicRepresentationConfig()}, "DownscaleCells"),
    ],
)
def test_invalid_args(kwargs, match):
    with pytest.raises(ValueError, match=match):
        GoExploreCollector(AtariExploreEnvFactory(MR), cell_repr=MontezumaCells(), **kwargs)


# -- dynamic downscaled representation ---------------------------------------------------
def _gray_factory():
    return AtariExploreEnvFactory(MR, obs_type="grayscale")


def _assert_keys_match_screens(collector):
    archive, cells = collector.archive, collector.cell_repr
    for row, cell in enumerate(archive.cells.tolist()):
        if cell == DONE_CELL:
            continue
        screen = ALEBackend.screen_of(decode_snapshot(archive.snapshots[row]), (210, 160))
        assert int(cells.cells(torch.from_numpy(screen.copy())[None])[0]) == cell


def test_dynamic_representation_recomputes():
    dyn = DynamicRepresentationConfig(
        first_recompute_steps=200, pool_size=500, sample_prob=0.5, proposals=50
    )
    c = GoExploreCollector(
        _gray_factory(),
        cell_repr=DownscaleCells(8, 10, 8),
        frames_per_batch=160,
        steps=20,
        dynamic=dyn,
    )
    try:
        for _ in range(6):
            c.step()
            if c.representation_history:
                break
        assert len(c.representation_history) == 1
        record = c.representation_history[0]
        assert record["steps"] >= 200
        assert (record["w"], record["h"], record["d"]) == c.cell_repr.params
        assert 1 <= record["w"] <= 159 and 1 <= record["h"] <= 209 and 2 <= record["d"] <= 255
        assert c.dynamic_repr.next_recompute == record["steps"] + dyn.recompute_interval_steps
        assert c.stats()["representation"] == list(c.cell_repr.params)
        c.step()  # exploring goes on with the new representation
        _assert_keys_match_screens(c)
        _assert_valid_archive(c.archive)
    finally:
        c.close()


def test_recompute_representation_rekeys_archive():
    dyn = DynamicRepresentationConfig(
        first_recompute_steps=10**9, pool_size=300, sample_prob=0.5, proposals=20
    )
    c = GoExploreCollector(
        _gray_factory(),
        cell_repr=DownscaleCells(8, 10, 8),
        frames_per_batch=160,
        steps=20,
        dynamic=dyn,
    )
    try:
        for _ in range(2):
            c.step()
        assert c.representation_history == [] and c.dynamic_repr.pool.size > 2
        old = c.archive
        n_old = len(old)
        sums = (old.seen.sum(), old.chosen.sum(), old.chosen_since_new.sum())
        best = old.score.max()
        params = c.recompute_representation()
        assert params == c.cell_repr.params
        new = c.archive
        assert new is not old and len(new) <= n_old
        assert (new.seen.sum(), new.chosen.sum(), new.chosen_since_new.sum()) == sums
        assert new.score.max() == best
        assert c.dynamic_repr.pool.size == 0
        assert c.representation_history[0]["cells_after"] == len(new) - int(DONE_CELL in new)
        _assert_keys_match_screens(c)
        # every old row went to the new cell of its screen, whose entry is at least as good
        for row, cell in enumerate(old.cells.tolist()):
            if cell == DONE_CELL:
                continue
            screen = ALEBackend.screen_of(decode_snapshot(old.snapshots[row]), (210, 160))
            key = int(c.cell_repr.cells(torch.from_numpy(screen.copy())[None])[0])
            r = new.row(key)
            assert (new.score[r], -new.length[r]) >= (old.score[row], -old.length[row])
        batch = c.step()
        assert batch["collector", "mask"].any()
        _assert_keys_match_screens(c)
    finally:
        c.close()


def test_dynamic_state_saved_and_restored(tmp_path):
    dyn = DynamicRepresentationConfig(
        first_recompute_steps=10**9, pool_size=300, sample_prob=0.5, proposals=5
    )
    c = GoExploreCollector(_gray_factory(), cell_repr=DownscaleCells(8, 10, 8),
                           frames_per_batch=40, steps=10, dynamic=dyn)  # fmt: skip
    try:
        c.step()
        c.recompute_representation()
        c.step()
        save_collector(c, tmp_path)
        assert (tmp_path / "pool.npz").exists()
        d = GoExploreCollector(_gray_factory(), cell_repr=DownscaleCells(),
                               frames_per_batch=40, steps=10, dynamic=dyn)  # fmt: skip
        try:
            restore_collector(d, tmp_path)
            assert d.cell_repr.params == c.cell_repr.params
            assert d.representation_history == c.representation_history
            assert d.dynamic_repr.pool.size == c.dynamic_repr.pool.size
            np.testing.assert_array_equal(d.dynamic_repr.pool.data(), c.dynamic_repr.pool.data())
            np.testing.assert_array_equal(d.archive.cells, c.archive.cells)
            d.step()
            _assert_keys_match_screens(d)
        finally:
            d.close()
    finally:
        c.close()


# -- Fetch -------------------------------------------------------------------------------
def _fetch_collector(**kwargs):
    return GoExploreCollector(
        FetchExploreEnvFactory("FetchPickAndPlace-v4", seed=0),
        cell_repr=FetchCells(),
        frames_per_batch=40,
        steps=10,
        frames_per_step=1,
        seed=0,
        **kwargs,
    )


def test_fetch_collector():
    c = _fetch_collector()
    try:
        for _ in range(2):
            before = c.frames
            batch = c.step()
            assert batch.batch_size == (4, 10)
            assert batch["action"].shape == (4, 10, 4)
            assert batch["action"].dtype == torch.float32
            valid = batch["action"][batch["collector", "mask"]]
            assert valid.abs().max() <= 1.0
            assert c.frames - before == int(batch["collector", "mask"].sum())
        a = c.archive
        assert len(a) > 1 and a.chosen.sum() == 8
        assert a.log.action_shape == (4,) and a.log.action.view().dtype == np.float32
        fields = FetchCells().decode(a.cells[a.cells != DONE_CELL])
        assert set(fields) >= {"ox", "oy", "oz", "at_target"}
        _assert_valid_archive(a)
        assert c.stats()["cells"] >= 1
    finally:
        c.close()


def test_fetch_trajectories_replay():
    c = _fetch_collector()
    try:
        for _ in range(3):
            c.step()
        factory = FetchExploreEnvFactory("FetchPickAndPlace-v4", seed=0)
        assert _replay_mismatches(factory, _fetch_cell(c.cell_repr), c.archive) == []
    finally:
        c.close()


def test_no_warnings_in_plain_run(mr_collector):
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        mr_collector.step()


def test_reset_on_improve_zeroes_counters_of_cells_stored_this_iteration():
    weights = MontezumaSelectionWeights(reset_on_improve=True)
    c = GoExploreCollector(
        AtariExploreEnvFactory(MR),
        cell_repr=MontezumaCells(),
        frames_per_batch=160,
        steps=20,
        seed=0,
        weights=weights,
    )
    try:
        checked = 0
        for _ in range(4):
            a = c.archive
            before = {int(k): (a.score[i], a.length[i]) for i, k in enumerate(a.cells)}
            c.step()
            a = c.archive
            stored = [
                i for i, k in enumerate(a.cells) if before.get(int(k)) != (a.score[i], a.length[i])
            ]
            # the rollouts that stored them visited them, yet they start again from zero
            assert (a.seen[stored] == 0).all() and (a.chosen[stored] == 0).all()
            checked += len(stored)
        assert (a.seen > 0).any()  # cells left alone keep their counts
    finally:
        c.close()
    assert checked > 5
