"""PolicyArchive with continuous actions: float action vectors kept exactly, saved and
loaded in their own layout, and a layout that does not fit refused by name."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from torchrl_goexplore.archive import ArchiveError
from torchrl_goexplore.policy_explore.goals import PolicyArchive

KEY = ("next", "executed_action")


def batch(cells, next_cells, actions, done=None):
    """One env, T steps, float32 actions [T, 2]."""
    t = len(cells)
    done = torch.tensor([done or [False] * t]).unsqueeze(-1)
    return TensorDict(
        {
            "cell": torch.tensor([cells]),
            "next": {
                "cell": torch.tensor([next_cells]),
                "reward": torch.zeros(1, t, 1),
                "done": done,
                "terminated": done.clone(),
                "executed_action": torch.tensor([actions], dtype=torch.float32),
            },
        },
        [1, t],
    )


def rollout(seed: int, steps: int = 60) -> list[TensorDict]:
    """A random walk on a line driven by float actions, in batches of 20."""
    rng = np.random.default_rng(seed)
    cell, rows = 0, []
    for _ in range(steps):
        action = rng.uniform(-1, 1, 2).astype(np.float32)
        nxt = max(0, cell + int(np.sign(action[0])))
        done = bool(rng.random() < 0.05)
        rows.append((cell, nxt, action.tolist(), done))
        cell = 0 if done else nxt
    out = []
    for i in range(0, steps, 20):
        c, n, a, d = map(list, zip(*rows[i : i + 20]))
        out.append(batch(c, n, a, d))
    return out


def test_float_actions_are_kept_exactly():
    archive = PolicyArchive(action_key=KEY, action_dim=2)
    actions = [[0.1, -0.7], [1.0, -1.0], [1 / 3, 0.999]]
    archive.update_from_batch(batch([0, 0, 1], [0, 1, 2], actions))
    assert archive.actions(0).shape == (0, 2)
    kept = archive.actions(2)
    assert kept.dtype == np.float64 and kept.shape == (3, 2)
    # float64 holds every float32 value: cast back, the executed actions come out unchanged
    assert torch.equal(torch.tensor(kept).float(), torch.tensor(actions))
    assert archive.actions(1).tolist() == kept[:2].tolist()


def test_save_load_round_trip_of_float_actions(tmp_path):
    archive = PolicyArchive(action_key=KEY, action_dim=2)
    for b in rollout(0):
        archive.update_from_batch(b)
    path = tmp_path / "policy_archive.npz"
    archive.save(path)
    with np.load(path) as stored:
        assert stored["cell_actions"].dtype == np.float64
        assert stored["cell_actions"].shape[1:] == (2,)
    loaded = PolicyArchive.load(path, action_key=KEY, action_dim=2)
    assert loaded.cells.tolist() == archive.cells.tolist()
    for cell in archive.cells:
        assert np.array_equal(loaded.actions(cell), archive.actions(cell))
    # the open episodes come back too: both go on identically from the same batches
    for b in rollout(1):
        archive.update_from_batch(b.clone())
        loaded.update_from_batch(b.clone())
    for cell in archive.cells:
        assert np.array_equal(loaded.actions(cell), archive.actions(cell))
    assert all(np.array_equal(a, b) for a, b in zip(loaded.state_dict().values(),
                                                     archive.state_dict().values()))  # fmt: skip


def test_layouts_that_do_not_fit_are_refused(tmp_path):
    path = tmp_path / "policy_archive.npz"
    floats = PolicyArchive(action_key=KEY, action_dim=2)
    floats.update_from_batch(batch([0], [1], [[0.5, 0.5]]))
    floats.save(path)
    with pytest.raises(ArchiveError, match="cell_actions"):
        PolicyArchive.load(path, action_key=KEY)  # a discrete archive
    with pytest.raises(ArchiveError, match=r"\[M, 3\]"):
        PolicyArchive.load(path, action_key=KEY, action_dim=3)
    ints = PolicyArchive(action_key=KEY)
    ints.update_from_batch(batch([0], [1], [[0.5, 0.5]]).set(KEY, torch.tensor([[2]])))
    ints.save(path)
    with pytest.raises(ArchiveError, match="cell_actions"):
        PolicyArchive.load(path, action_key=KEY, action_dim=2)
    with pytest.raises(ValueError, match="one float action of 2 values"):
        floats.update_from_batch(batch([1], [2], [[0.5, 0.5]]).set(KEY, torch.tensor([[2]])))
    with pytest.raises(ValueError, match="action_dim must be >= 1 with an action_key"):
        PolicyArchive(action_dim=2)
