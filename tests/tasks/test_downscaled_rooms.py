"""A run on downscaled cells counted in the game's rooms (tasks/atari.py: domain_task,
domain_fields, DownscaledAtariTask.summary / draw_archive)."""

import json

import numpy as np
import pytest

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.cli import main
from torchrl_goexplore.explore.run import exploration_checkpoint
from torchrl_goexplore.tasks import get_task
from torchrl_goexplore.tasks.atari import domain_fields, domain_task
from torchrl_goexplore.tasks.montezuma import MontezumaCells

MR = "ALE/MontezumaRevenge-v5"
SMALL = ["--cells-per-iteration", "10", "--steps", "20", "--frames", "12000"]


def _explore(tmp_path, cells):
    out = tmp_path / cells
    assert main(["explore", "--env", MR, "--cells", cells, "--out", str(out), *SMALL]) == 0
    return out


@pytest.fixture(scope="module")
def downscaled_run(tmp_path_factory):
    return _explore(tmp_path_factory.mktemp("downscaled"), "downscaled")


def test_each_games_domain_task():
    assert domain_task(MR).name == "montezuma"
    assert domain_task("ALE/Pitfall-v5").name == "pitfall"
    assert domain_task("ALE/Pong-v5") is None


def test_restored_states_give_back_the_domain_runs_own_keys(tmp_path):
    # a domain run's keys are MontezumaCells of the RAM at each stored state: restoring the
    # snapshots and reading the RAM again must give every row's key back
    run = _explore(tmp_path, "montezuma")
    checkpoint, config = exploration_checkpoint(run)
    cells = MontezumaCells(**config["montezuma_cells"])
    archive = Archive.load(checkpoint / "archive.npz")
    valid = archive.cells != DONE_CELL
    assert valid.sum() > 5
    fields = domain_fields(archive, MR, cells)
    keys = np.array(
        [cells.encode({k: int(v[r]) for k, v in fields.items()}) for r in range(len(archive))]
    )
    np.testing.assert_array_equal(keys[valid], archive.cells[valid])


def test_a_downscaled_run_reports_its_rooms_and_draws_them(downscaled_run):
    run = downscaled_run
    summary = json.loads((run / "summary.json").read_text())
    assert summary["cells_kind"] == "downscaled" and summary["rooms_by"] == "montezuma"
    checkpoint, config = exploration_checkpoint(run)
    archive = Archive.load(checkpoint / "archive.npz")
    rooms = domain_fields(archive, MR, MontezumaCells())["room"][archive.cells != DONE_CELL]
    assert summary["rooms"] == len(np.unique(rooms)) >= 1 and summary["levels"] == 1
    assert (run / "rooms.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_game_without_domain_cells_has_no_rooms():
    task = get_task("downscaled")
    archive = Archive()
    archive.add_start(5, b"")
    config = {"env": "ALE/Pong-v5"}
    assert task.summary(archive, [], config) == {}
    assert task.draw_archive(archive, config, "unused.png") is False


def test_snapshots_of_another_game_are_refused(downscaled_run):
    from torchrl_goexplore.envs.snapshot import SnapshotError

    checkpoint, _ = exploration_checkpoint(downscaled_run)
    archive = Archive.load(checkpoint / "archive.npz")
    with pytest.raises(SnapshotError):
        domain_fields(archive, "ALE/Pong-v5", MontezumaCells())
