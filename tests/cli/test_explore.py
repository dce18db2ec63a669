"""The goexplore command line: explore, resume, plot, argument errors."""

from __future__ import annotations

import json
import re
import shutil

import numpy as np
import pytest

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.cli import main
from torchrl_goexplore.explore.run import build_collector
from torchrl_goexplore.tasks import TaskError, get_task
from torchrl_goexplore.tasks.montezuma import MontezumaCells
from torchrl_goexplore.tasks.pitfall import PITFALL_CELLS


def montezuma_cells(config):
    return get_task("montezuma").explore_cells(config)


def pitfall_cells(config):
    return get_task("pitfall").explore_cells(config)


MR = "ALE/MontezumaRevenge-v5"
SMALL = ["--cells-per-iteration", "10", "--steps", "20"]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "mr"
    argv = ["explore", "--env", MR, "--cells", "montezuma", "--frames", "20000", "--out", str(out)]
    assert main(argv + SMALL) == 0
    return out


def state_milestones(path):
    return json.loads((path / "collector.json").read_text())["collector"]["score_milestones"]


def _summary(path):
    return json.loads((path / "summary.json").read_text())


def test_explore_outputs(run_dir, capsys):
    for name in ("summary.json", "progress.png", "rooms.png", "archive.npz", "collector.json"):
        assert (run_dir / name).is_file(), name
        assert (run_dir / name).stat().st_size > 0
    assert (run_dir / "history.json").is_file()
    assert (run_dir / "logs").is_dir()
    assert (run_dir / "progress.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    s = _summary(run_dir)
    for key in ("frames", "seconds", "frames_per_second", "cells", "max_score",
                "max_cell_score", "rooms", "levels"):  # fmt: skip
        assert key in s, key
    # 10 cells x 20 steps x 4 frames at most per iteration
    assert 20000 <= s["frames"] < 20000 + 10 * 20 * 4
    assert s["seconds"] > 0
    assert s["frames_per_second"] == pytest.approx(s["frames"] / s["seconds"])
    assert s["env"] == MR and s["cells_kind"] == "montezuma" and s["workers"] == 1
    assert s["rooms"] >= 1 and s["levels"] >= 1
    assert s["max_cell_score"] >= 0
    archive = Archive.load(run_dir / "archive.npz", fields_fn=MontezumaCells().decode)
    assert s["cells"] == int((archive.cells != DONE_CELL).sum()) > 1
    assert s["rooms"] == archive.stats()["rooms"]
    if s["max_score"] is not None:
        assert s["max_score"] == archive.score[archive.row(DONE_CELL)]
    assert s["score_milestones"] == [list(m) for m in state_milestones(run_dir)]
    state = json.loads((run_dir / "collector.json").read_text())
    assert state["config"]["frames"] == 20000
    assert state["config"]["cells_per_iteration"] == 10 and state["config"]["steps"] == 20
    assert state["collector"]["frames"] == s["frames"]
    history = json.loads((run_dir / "history.json").read_text())
    frames = [h["frames"] for h in history]
    assert frames == sorted(frames) and frames[-1] == s["frames"]


def test_resume_continues(run_dir, tmp_path):
    run = tmp_path / "resumed"
    shutil.copytree(run_dir, run)
    before = _summary(run)
    cells_before = len(Archive.load(run / "archive.npz"))
    history_before = json.loads((run / "history.json").read_text())
    assert main(["explore", "--resume", str(run), "--frames", "26000"]) == 0
    after = _summary(run)
    assert after["frames"] >= 26000 > before["frames"]
    assert after["cells"] >= before["cells"]
    assert len(Archive.load(run / "archive.npz")) >= cells_before
    state = json.loads((run / "collector.json").read_text())
    assert state["config"]["frames"] == 26000
    assert (
        state["collector"]["iterations"]
        > json.loads((run_dir / "collector.json").read_text())["collector"]["iterations"]
    )
    history = json.loads((run / "history.json").read_text())
    assert history[: len(history_before)] == history_before
    assert len(history) > len(history_before)


def test_stop_score(tmp_path):
    out = tmp_path / "stop"
    argv = ["explore", "--env", MR, "--cells", "montezuma", "--frames", "20000"]
    assert main(argv + ["--out", str(out), "--stop-score", "0", *SMALL]) == 0
    s = _summary(out)
    # the first finished episode (score >= 0) stops the run long before 20000 frames
    assert s["frames"] < 20000 and s["max_score"] is not None and s["max_score"] >= 0
    assert s["score_milestones"] and s["score_milestones"][0][0] <= s["frames"]


def test_minutes_stop_the_call_and_resume_goes_on(tmp_path):
    out = tmp_path / "minutes"
    argv = ["explore", "--env", MR, "--cells", "montezuma", "--frames", "200000"]
    # a deadline already passed after the first iteration: one iteration, then a checkpoint
    assert main(argv + ["--out", str(out), "--minutes", "1e-6", *SMALL]) == 0
    first = _summary(out)
    assert first["status"] == "stopped" and not first["interrupted"]
    # one iteration of 10 cells x 20 steps (4 frames each) at most
    assert 0 < first["frames"] <= 10 * 20 * 4
    assert main(["explore", "--resume", str(out), "--minutes", "1e-6"]) == 0
    second = _summary(out)
    assert second["status"] == "stopped"
    assert first["frames"] < second["frames"] <= first["frames"] + 10 * 20 * 4
    # --minutes belongs to the call, not to the run: the run's settings do not keep it
    assert "minutes" not in json.loads((out / "run.json").read_text()).get("config", {})


def test_plot_redraws(run_dir, tmp_path, capsys):
    run = tmp_path / "plot"
    shutil.copytree(run_dir, run)
    (run / "progress.png").unlink()
    (run / "rooms.png").unlink()
    assert main(["plot", str(run)]) == 0
    assert (run / "progress.png").is_file() and (run / "rooms.png").is_file()
    assert "wrote pictures" in capsys.readouterr().out


def test_plot_compares_runs_and_saved_histories(run_dir, tmp_path, capsys):
    history = json.loads((run_dir / "history.json").read_text())
    saved = tmp_path / "other seed.json"
    saved.write_text(json.dumps([dict(h, cells=h["cells"] + 5) for h in history[:-1]]))
    out = tmp_path / "seeds.png"
    assert main(["plot", str(run_dir), str(saved), "--out", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"wrote {out} (2 runs)" in capsys.readouterr().out
    with pytest.raises(SystemExit, match="exists: replace it with --overwrite"):
        main(["plot", str(run_dir), "--out", str(out)])
    assert main(["plot", str(run_dir), "--out", str(out), "--overwrite"]) == 0
    with pytest.raises(SystemExit, match="several need --out"):
        main(["plot", str(run_dir), str(saved)])
    (tmp_path / "empty.json").write_text("[]")
    for bad, match in [
        (tmp_path / "nowhere", "does not exist"),
        (tmp_path / "empty.json", "no history"),
    ]:
        with pytest.raises(SystemExit, match=match):
            main(["plot", str(run_dir), str(bad), "--out", str(tmp_path / "x.png")])
        assert not (tmp_path / "x.png").exists()


def test_bad_cells_choice(tmp_path, capsys):
    with pytest.raises(SystemExit) as err:
        main(
            ["explore", "--env", MR, "--cells", "pixels", "--frames", "10", "--out", str(tmp_path)]
        )
    assert err.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("env", "cells", "match"),
    [
        ("FetchPickAndPlace-v4", "montezuma", "needs an ALE env"),
        ("ALE/Pong-v5", "fetch", "needs a Fetch env"),
        ("CartPole-v1", "downscaled", "needs an ALE env"),
    ],
)
def test_env_cells_mismatch(tmp_path, env, cells, match):
    argv = ["explore", "--env", env, "--cells", cells, "--frames", "10", "--out", str(tmp_path)]
    with pytest.raises(SystemExit, match=match):
        main(argv)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (["explore", "--env", MR, "--cells", "montezuma", "--frames", "0", "--out", "x"],
         "argument --frames: must be an integer >= 1"),
        (["explore", "--env", MR, "--cells", "montezuma", "--frames", "10", "--out", "x",
          "--workers", "0"], "argument --workers: must be an integer >= 1"),
        (["explore", "--env", MR, "--cells", "montezuma", "--frames", "10"], "explore needs"),
    ],
)  # fmt: skip
def test_bad_arguments_exit(argv, match, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    message = capsys.readouterr().err if exit_info.value.code == 2 else str(exit_info.value)
    assert re.search(match, message)


def test_resume_without_checkpoint(tmp_path):
    with pytest.raises(SystemExit, match="no run there"):
        main(["explore", "--resume", str(tmp_path), "--frames", "100"])


def test_build_collector_bad_cells():
    config = {"env": MR, "cells": "bogus"}
    with pytest.raises(ValueError, match="--cells must be one of"):
        build_collector(config)


SMALL_CONFIG = {
    "seed": 0,
    "workers": 1,
    "cells_per_iteration": 2,
    "steps": 3,
    "frames": 100,
    "end_on_life_loss": True,
    "generic_weights": False,
    "max_episode_steps": 50,
}


def test_build_collector_kinds():
    base = SMALL_CONFIG
    mr = dict(base, env=MR, cells="montezuma", montezuma_cells={"x_repeat": 2, "lives": False})
    c = build_collector(mr)
    try:
        assert c.archive.weights.kind == "montezuma" and c.frames_per_step == 4
    finally:
        c.close()
    c = build_collector(dict(mr, generic_weights=True))
    try:
        assert c.archive.weights.kind == "counts"
    finally:
        c.close()
    c = build_collector(dict(base, env="FetchPickAndPlace-v4", cells="fetch"))
    try:
        assert c.frames_per_step == 1 and c._workers.workers[0].kernel.action_shape == (4,)
        c.step()
        assert np.isfinite(c.archive.score).all()
    finally:
        c.close()


# -- Pitfall defaults ---------------------------------------------------------------------
PF = "ALE/Pitfall-v5"


def _config(path):
    return json.loads((path / "collector.json").read_text())["config"]


def test_pitfall_keeps_lives_and_new_cells_by_default(tmp_path):
    out = tmp_path / "pf"
    argv = ["explore", "--env", PF, "--cells", "pitfall", "--frames", "4000", "--out", str(out)]
    assert main(argv + SMALL) == 0
    config = _config(out)
    assert config["end_on_life_loss"] is False
    assert config["pitfall_cells"] == PITFALL_CELLS
    archive = Archive.load(out / "archive.npz", fields_fn=pitfall_cells(config).decode)
    fields = archive.fields()
    valid = archive.cells != DONE_CELL
    assert set(fields) == {"lives", "room", "x", "y"}
    assert (fields["lives"][valid] <= 2).all() and (fields["room"][valid] == 196).any()
    assert _summary(out)["rooms"] >= 1
    assert main(["plot", str(out)]) == 0


@pytest.mark.parametrize(
    ("cells", "flag", "ends"),
    [
        ("pitfall", [], False),
        ("pitfall", ["--end-on-life-loss"], True),
        ("montezuma", [], True),
        ("montezuma", ["--keep-lives"], False),
    ],
)
def test_life_loss_flags(tmp_path, cells, flag, ends):
    env = PF if cells == "pitfall" else MR
    out = tmp_path / "run"
    argv = ["explore", "--env", env, "--cells", cells, "--frames", "400", "--out", str(out)]
    assert main(argv + SMALL + flag) == 0
    assert _config(out)["end_on_life_loss"] is ends
    assert ("pitfall_cells" in _config(out)) is (cells == "pitfall")


def test_montezuma_cell_options(tmp_path):
    out = tmp_path / "mr"
    argv = ["explore", "--env", MR, "--cells", "montezuma", "--frames", "2000", "--out", str(out)]
    assert main(argv + SMALL + ["--x-repeat", "2", "--cell-lives", "--keep-lives"]) == 0
    config = _config(out)
    assert config["montezuma_cells"] == {"x_repeat": 2, "lives": True}
    cells = montezuma_cells(config)
    archive = Archive.load(out / "archive.npz", fields_fn=cells.decode)
    fields = archive.fields()
    valid = archive.cells != DONE_CELL
    assert (fields["lives"][valid] == 5).any()
    assert (fields["x"][valid] == 77 * 2 // 16).any()  # the start column, 8 pixels wide
    assert main(["explore", "--resume", str(out), "--frames", "3000"]) == 0
    assert _summary(out)["frames"] >= 3000
    resumed = Archive.load(out / "archive.npz", fields_fn=cells.decode)
    assert len(resumed) >= len(archive)


@pytest.mark.parametrize(("flag", "x_repeat"), [([], 2), (["--x-repeat", "1"], 1)])
def test_montezuma_default_cells_are_the_papers(tmp_path, flag, x_repeat):
    out = tmp_path / "mr"
    argv = ["explore", "--env", MR, "--cells", "montezuma", "--frames", "400", "--out", str(out)]
    assert main(argv + SMALL + flag) == 0
    config = _config(out)
    assert config["montezuma_cells"] == {"x_repeat": x_repeat, "lives": False}
    archive = Archive.load(out / "archive.npz", fields_fn=montezuma_cells(config).decode)
    assert (archive.fields()["x"][archive.cells != DONE_CELL] == 77 * x_repeat // 16).any()


@pytest.mark.parametrize("task", ["montezuma", "pitfall"])
def test_a_configuration_without_its_cells_entry_is_refused(task):
    with pytest.raises(TaskError, match=f"no '{task}_cells' entry"):
        get_task(task).explore_cells({})


@pytest.mark.parametrize("flag", [["--x-repeat", "2"], ["--cell-lives"]])
def test_montezuma_cell_options_need_montezuma(tmp_path, flag):
    argv = ["explore", "--env", PF, "--cells", "pitfall", "--frames", "10", "--out", str(tmp_path)]
    with pytest.raises(SystemExit, match="needs --cells montezuma"):
        main(argv + flag)


@pytest.mark.parametrize(
    ("x_repeat", "match"),
    [("0", "argument --x-repeat: must be an integer >= 1"), ("17", "--x-repeat must be in 1..16")],
)
def test_montezuma_x_repeat_range(tmp_path, x_repeat, match, capsys):
    out = str(tmp_path)
    argv = ["explore", "--env", MR, "--cells", "montezuma", "--frames", "10", "--out", out]
    with pytest.raises(SystemExit) as exit_info:
        main(argv + ["--x-repeat", x_repeat])
    message = capsys.readouterr().err if exit_info.value.code == 2 else str(exit_info.value)
    assert re.search(match, message)


def test_life_loss_flags_exclusive(tmp_path, capsys):
    argv = ["explore", "--env", PF, "--cells", "pitfall", "--frames", "10", "--out", str(tmp_path)]
    with pytest.raises(SystemExit) as err:
        main(argv + ["--keep-lives", "--end-on-life-loss"])
    assert err.value.code == 2
    assert "not allowed with" in capsys.readouterr().err


def test_pitfall_cells_come_from_the_configuration():
    config = dict(
        SMALL_CONFIG, env=PF, cells="pitfall", pitfall_cells={"x_repeat": 1, "lives": False}
    )
    c = build_collector(config)
    try:
        assert (c.cell_repr.x_repeat, c.cell_repr.lives) == (1, False)
    finally:
        c.close()
    c = build_collector(dict(config, pitfall_cells={"x_repeat": 2, "lives": True}))
    try:
        assert (c.cell_repr.x_repeat, c.cell_repr.lives) == (2, True)
    finally:
        c.close()
