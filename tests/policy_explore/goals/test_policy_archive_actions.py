"""PolicyArchive with an action key: each cell keeps the actions of its trajectory."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from torchrl_goexplore.archive import ArchiveError
from torchrl_goexplore.policy_explore.goals import PolicyArchive

KEY = ("next", "executed_action")


def batch(cells, next_cells, actions, rewards=None, done=None):
    """One env, T steps."""
    t = len(cells)
    col = lambda v, dtype: torch.tensor([v], dtype=dtype).unsqueeze(-1)  # noqa: E731
    done = col(done or [False] * t, torch.bool)
    return TensorDict(
        {
            "cell": torch.tensor([cells]),
            "next": {
                "cell": torch.tensor([next_cells]),
                "reward": col(rewards or [0.0] * t, torch.float32),
                "done": done,
                "terminated": done.clone(),
                "executed_action": torch.tensor([actions]),
            },
        },
        [1, t],
    )


def rollout(seed: int, steps: int = 80) -> list[TensorDict]:
    """A random walk on a line, with episodes ending now and then, in batches of 20."""
    rng = np.random.default_rng(seed)
    cell, out, rows = 0, [], []
    for _ in range(steps):
        action = int(rng.integers(3))
        nxt = max(0, cell + action - 1)
        done = bool(rng.random() < 0.05)
        rows.append((cell, nxt, action, float(nxt == 5), done))
        cell = 0 if done else nxt
    for i in range(0, steps, 20):
        c, n, a, r, d = map(list, zip(*rows[i : i + 20]))
        out.append(batch(c, n, a, r, d))
    return out


def test_each_cell_keeps_the_actions_of_its_trajectory():
    archive = PolicyArchive(action_key=KEY)
    archive.update_from_batch(batch([0, 0, 1], [0, 1, 2], [4, 2, 3]))
    assert archive.actions(0).tolist() == []
    assert archive.actions(1).tolist() == [4, 2]
    assert archive.actions(2).tolist() == [4, 2, 3]
    # the same episode goes on in the next batch; a better (shorter) path replaces the old
    archive.update_from_batch(batch([2], [3], [1]))
    assert archive.actions(3).tolist() == [4, 2, 3, 1]
    archive.update_from_batch(batch([3, 0], [0, 1], [0, 7], done=[True, False]))
    assert archive.actions(1).tolist() == [7]  # the new episode: 1 action instead of 2
    archive.update_from_batch(batch([1], [2], [6]))
    assert archive.actions(2).tolist() == [7, 6]
    archive.update_from_batch(batch([2], [1], [8]))  # longer: the first stays
    assert archive.actions(1).tolist() == [7]
    for cell in archive.cells:
        assert len(archive.actions(cell)) == archive.length[archive.row(cell)]


def test_actions_are_read_only_and_need_an_action_key():
    archive = PolicyArchive(action_key=KEY)
    archive.update_from_batch(batch([0], [1], [2]))
    with pytest.raises(ValueError):
        archive.actions(1)[0] = 9
    with pytest.raises(RuntimeError, match="action_key"):
        PolicyArchive().actions(0)
    with pytest.raises(KeyError, match="executed_action"):
        archive.update_from_batch(batch([0], [1], [2]).exclude(KEY))


def test_save_load_round_trip_keeps_actions_and_open_episodes(tmp_path):
    archive = PolicyArchive(action_key=KEY)
    for b in rollout(0):
        archive.update_from_batch(b)
    path = tmp_path / "policy_archive.npz"
    archive.save(path)
    loaded = PolicyArchive.load(path, action_key=KEY)
    assert loaded.cells.tolist() == archive.cells.tolist()
    for cell in archive.cells:
        assert loaded.actions(cell).tolist() == archive.actions(cell).tolist()
    # both go on identically from the same batches
    for b in rollout(1):
        archive.update_from_batch(b.clone())
        loaded.update_from_batch(b.clone())
    for cell in archive.cells:
        assert loaded.actions(cell).tolist() == archive.actions(cell).tolist()
    assert loaded.score.tolist() == archive.score.tolist()


def test_loading_with_or_without_actions_must_match(tmp_path):
    path = tmp_path / "policy_archive.npz"
    with_actions = PolicyArchive(action_key=KEY)
    with_actions.update_from_batch(batch([0], [1], [2]))
    with_actions.save(path)
    with pytest.raises(ArchiveError, match="keeps actions"):
        PolicyArchive.load(path)  # the actions would be lost
    plain = PolicyArchive()
    plain.update_from_batch(batch([0], [1], [2]))
    plain.save(path)
    with pytest.raises(ArchiveError, match="keeps no actions"):
        PolicyArchive.load(path, action_key=KEY)


def test_inconsistent_actions_are_refused():
    archive = PolicyArchive(action_key=KEY)
    archive.update_from_batch(batch([0, 0], [1, 2], [2, 1]))
    state = archive.state_dict()
    state["cell_actions"] = state["cell_actions"][:-1]
    state["cell_action_offsets"] = np.minimum(
        state["cell_action_offsets"], len(state["cell_actions"])
    )
    before = archive.actions(2).tolist()
    with pytest.raises(ValueError, match="actions"):
        archive.load_state_dict(state)
    assert archive.actions(2).tolist() == before
