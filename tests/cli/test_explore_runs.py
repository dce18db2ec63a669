"""``goexplore explore`` run folders: refusals, the lock, resume rules, damaged files, resources."""

from __future__ import annotations

import argparse
import hashlib
import json
import shutil
import subprocess
import sys
import textwrap

import pytest

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cli import main
from torchrl_goexplore.cli.explore import _warn_resources
from torchrl_goexplore.envs import AtariExploreEnvFactory
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.explore.checkpoint import save_collector
from torchrl_goexplore.explore.run import RESUMABLE, exploration_checkpoint
from torchrl_goexplore.tasks.montezuma import MontezumaCells
from torchrl_goexplore.tasks.pitfall import PitfallCells

MR = "ALE/MontezumaRevenge-v5"
SMALL = ["--cells-per-iteration", "10", "--steps", "20"]


def _explore(out, frames=8000, *extra):
    argv = ["explore", "--env", MR, "--cells", "montezuma", "--frames", str(frames)]
    return main([*argv, "--out", str(out), *SMALL, *extra])


@pytest.fixture(scope="module")
def base_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "mr"
    assert _explore(out, 8000, "--checkpoint-every", "3") == 0
    return out


@pytest.fixture
def run_copy(base_run, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(base_run, out, symlinks=True)
    return out


def _digests(folder):
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.is_symlink() and p.name != ".lock"
    }


def _summary(folder):
    return json.loads((folder / "summary.json").read_text())


def test_a_run_is_committed_as_checkpoints(base_run):
    current = (base_run / "checkpoint").resolve()
    manifest = json.loads((current / "manifest.json").read_text())
    assert {"archive.npz", "collector.json", "history.json", "summary.json"} <= set(
        manifest["files"]
    )
    assert len(list((base_run / "checkpoints").iterdir())) == 2  # current + previous
    config = json.loads((base_run / "run.json").read_text())
    assert config["checkpoint_every"] == 3 and config["checkpoint_seconds"] == 60.0
    s = _summary(base_run)
    assert s["status"] == "finished" and s["interrupted"] is False
    assert s["refused_cells"] == 0


# -- --out -------------------------------------------------------------------------------
def test_out_on_an_existing_run_refuses_without_resume_or_overwrite(run_copy):
    before = _digests(run_copy)
    with pytest.raises(SystemExit, match="not empty.*explore. output.*--resume.*--overwrite"):
        _explore(run_copy, 4000)
    assert _digests(run_copy) == before


def test_overwrite_replaces_the_run(run_copy):
    frames_before = _summary(run_copy)["frames"]
    assert _explore(run_copy, 2000, "--overwrite") == 0
    s = _summary(run_copy)
    assert 2000 <= s["frames"] < frames_before
    assert [p.name for p in (run_copy / "checkpoints").iterdir()]  # a fresh checkpoint series


def test_out_on_a_folder_of_user_files_is_refused(tmp_path):
    (tmp_path / "summary.json").write_text('{"mine": true}')
    for extra in ([], ["--overwrite"]):
        with pytest.raises(SystemExit, match="not empty|goexplore did not write"):
            _explore(tmp_path, 2000, *extra)
    assert json.loads((tmp_path / "summary.json").read_text()) == {"mine": True}


def test_a_second_process_on_the_same_folder_fails_at_once(run_copy):
    holder = textwrap.dedent(
        f"""
        import time
        from torchrl_goexplore.runs import RunFolder
        with RunFolder({str(run_copy)!r}, "explore").lock():
            print("locked", flush=True)
            time.sleep(60)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", holder], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(SystemExit, match=f"in use by process {proc.pid}"):
            main(["explore", "--resume", str(run_copy), "--frames", "20000"])
        with pytest.raises(SystemExit, match="in use by process"):
            _explore(run_copy, 2000, "--overwrite")
    finally:
        proc.kill()
        proc.wait()


# -- resume ------------------------------------------------------------------------------
def test_resume_keeps_every_option(run_copy):
    assert main(["explore", "--resume", str(run_copy), "--frames", "12000"]) == 0
    config = json.loads((run_copy / "run.json").read_text())
    assert config["checkpoint_every"] == 3 and config["frames"] == 12000
    state = json.loads((run_copy / "collector.json").read_text())
    assert state["config"]["checkpoint_every"] == 3
    # checkpoints every 3 iterations while resumed too: the numbering went on by > 1
    numbers = sorted(int(p.name) for p in (run_copy / "checkpoints").iterdir())
    assert numbers[-1] >= 5


@pytest.mark.parametrize(
    ("flag", "value"),
    [
        ("--cells", "pitfall"),
        ("--env", "ALE/Pitfall-v5"),
        ("--seed", "3"),
        ("--steps", "50"),
        ("--edge-neighbours", "same-room"),
        ("--counter-reset", "store"),
    ],
)
def test_fixed_options_cannot_change_on_resume(run_copy, flag, value):
    before = _digests(run_copy)
    argv = ["explore", "--resume", str(run_copy), "--frames", "20000", flag, value]
    with pytest.raises(SystemExit, match=f"{flag} cannot change on resume"):
        main(argv)
    assert _digests(run_copy) == before


def test_the_selection_rule_variants_reach_the_archive(tmp_path):
    out = tmp_path / "variants"
    assert _explore(out, 2000, "--edge-neighbours", "same-room", "--counter-reset", "store") == 0
    weights = Archive.load(out / "archive.npz").weights
    assert weights.wrap_neighbours is False and weights.reset_after_iteration is False
    assert weights.reset_on_improve is True
    config = json.loads((out / "run.json").read_text())
    assert config["edge_neighbours"] == "same-room" and config["counter_reset"] == "store"


def test_same_value_of_a_fixed_option_is_accepted_on_resume(run_copy):
    argv = ["explore", "--resume", str(run_copy), "--frames", "9000", "--cells", "montezuma"]
    assert main(argv) == 0


def test_frames_already_done_leave_the_run_untouched(run_copy, capsys):
    before = _digests(run_copy)
    done = _summary(run_copy)["frames"]
    for frames in (done, done - 1000):
        assert main(["explore", "--resume", str(run_copy), "--frames", str(frames)]) == 0
        assert "nothing to do" in capsys.readouterr().out
    assert _digests(run_copy) == before
    assert json.loads((run_copy / "run.json").read_text())["frames"] == 8000


def test_resume_cleans_stale_temporary_files_and_deduplicates_logs(run_copy):
    (run_copy / "archive.npz.4242.deadbeef.tmp").write_bytes(b"partial")
    staging = run_copy / "checkpoints" / ".staging-4242-deadbeef"
    staging.mkdir()
    done = _summary(run_copy)["frames"]
    # rows that a killed process logged after its last checkpoint
    cells_log = run_copy / "logs" / "scalars" / "cells.csv"
    with open(cells_log, "a") as fh:
        fh.write(f"{done + 800},99.0\n{done + 1600},99.0\n")
    assert main(["explore", "--resume", str(run_copy), "--frames", str(done + 3000)]) == 0
    assert not list(run_copy.glob("*.tmp")) and not staging.exists()
    steps = [float(line.split(",")[0]) for line in cells_log.read_text().splitlines()]
    assert steps == sorted(set(steps))
    assert 99.0 not in [float(line.split(",")[1]) for line in cells_log.read_text().splitlines()]


def test_resume_after_a_kill_before_the_first_checkpoint(tmp_path):
    out = tmp_path / "early"
    out.mkdir()
    config = {
        "env": MR,
        "cells": "montezuma",
        "frames": 3000,
        "seed": 0,
        "workers": 1,
        "cells_per_iteration": 10,
        "steps": 20,
        "end_on_life_loss": True,
        "generic_weights": False,
        "max_episode_steps": 300,
        "max_cells": None,
        "fetch_grid": None,
        "recompute_first": None,
        "recompute_every": None,
        "recompute_cells": None,
        "log_every": 5,
        "checkpoint_every": 100,
        "checkpoint_seconds": 60.0,
        "stop_score": None,
        "montezuma_cells": {"x_repeat": 2, "lives": False},
    }
    (out / "run.json").write_text(json.dumps(config))  # what a run writes before it builds
    assert main(["explore", "--resume", str(out)]) == 0
    assert _summary(out)["frames"] >= 3000


# -- damaged files -----------------------------------------------------------------------
def _damage(path, kind):
    data = path.read_bytes()
    if kind == "truncated":
        path.write_bytes(data[: len(data) // 2])
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "flipped":
        at = len(data) // 2
        path.write_bytes(data[:at] + bytes([data[at] ^ 0xFF]) + data[at + 1 :])
    elif kind == "garbage":
        path.write_bytes(b"\x00garbage{")
    elif kind == "missing":
        path.unlink()


FILES = ("archive.npz", "collector.json", "history.json", "summary.json", "manifest.json")
KINDS = ("truncated", "empty", "flipped", "garbage", "missing")


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", FILES)
def test_a_damaged_current_checkpoint_falls_back_to_the_previous(run_copy, name, kind, capsys):
    current = (run_copy / "checkpoint").resolve()
    previous = sorted((run_copy / "checkpoints").iterdir())[0]
    _damage(current / name, kind)
    checkpoint, config = exploration_checkpoint(run_copy)  # what resume and demos read
    assert checkpoint == previous and config["env"] == MR
    err = capsys.readouterr().err
    assert "resuming from the previous checkpoint" in err and name in err


@pytest.mark.parametrize(
    ("name", "kind"), [("archive.npz", "flipped"), ("collector.json", "garbage")]
)
def test_resume_goes_on_from_the_previous_checkpoint(run_copy, name, kind, capsys):
    previous = sorted((run_copy / "checkpoints").iterdir())[0]
    previous_frames = json.loads((previous / "summary.json").read_text())["frames"]
    _damage((run_copy / "checkpoint").resolve() / name, kind)
    assert main(["explore", "--resume", str(run_copy), "--frames", "9000"]) == 0
    assert "resuming from the previous checkpoint" in capsys.readouterr().err
    assert _summary(run_copy)["frames"] >= 9000 > previous_frames


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", FILES)
@pytest.mark.parametrize("command", ["explore", "demos"])
def test_no_intact_checkpoint_gives_one_line_naming_the_file(
    run_copy, tmp_path, name, kind, command
):
    for checkpoint in (run_copy / "checkpoints").iterdir():
        _damage(checkpoint / name, kind)
    if command == "explore":
        argv = ["explore", "--resume", str(run_copy), "--frames", "9000"]
    else:
        argv = ["demos", "--archive", str(run_copy), "--out", str(tmp_path / "demos")]
    with pytest.raises(SystemExit) as err:
        main(argv)
    message = str(err.value)
    assert "\n" not in message and name in message and f"goexplore {command}:" in message
    assert "--overwrite" in message


@pytest.mark.parametrize(("name", "kind"), [("run.json", "garbage"), ("run.json", "empty")])
def test_a_damaged_run_config_is_refused_by_name(run_copy, name, kind):
    _damage(run_copy / name, kind)
    with pytest.raises(SystemExit, match=f"goexplore explore: .*{name}"):
        main(["explore", "--resume", str(run_copy), "--frames", "9000"])


def test_demos_from_a_folder_that_is_no_run(tmp_path):
    with pytest.raises(SystemExit, match="not an exploration run"):
        main(["demos", "--archive", str(tmp_path), "--out", str(tmp_path / "d")])


# -- resources and caps ------------------------------------------------------------------
def test_workers_above_the_cores_warn_with_a_memory_estimate(capsys, monkeypatch):
    monkeypatch.setattr("os.sched_getaffinity", lambda pid: {0, 1})
    _warn_resources({"workers": 64, "cells_per_iteration": 100, "backend": "process"})
    err = capsys.readouterr().err
    assert "--workers 64 is more than the 2 cores" in err and "GB of memory" in err
    assert "starting 64 process workers" in err  # not minutes of silence while they start
    _warn_resources({"workers": 2, "cells_per_iteration": 100, "backend": "process"})
    assert capsys.readouterr().err == "starting 2 process workers ...\n"
    _warn_resources({"workers": 1, "cells_per_iteration": 100, "backend": "process"})
    assert capsys.readouterr().err == ""


def test_max_cells_counts_cells_and_summary_reports_refusals(tmp_path):
    out = tmp_path / "capped"
    with pytest.warns(UserWarning, match="archive cap"):
        assert _explore(out, 8000, "--max-cells", "5") == 0
    s = _summary(out)
    assert s["cells"] == 5 and s["refused_cells"] > 0
    archive = Archive.load(out / "archive.npz")
    assert len(archive) == 6  # five cells and the end-of-episode row


# -- domain cells know their games -------------------------------------------------------
@pytest.mark.parametrize(
    ("env", "cells", "games"),
    [(MR, "pitfall", "Pitfall"), ("ALE/Pong-v5", "montezuma", "MontezumaRevenge")],
)
def test_domain_cells_refuse_other_games(tmp_path, env, cells, games):
    argv = ["explore", "--env", env, "--cells", cells, "--frames", "10", "--out", str(tmp_path)]
    with pytest.raises(SystemExit, match=f"memory layout of {games}"):
        main(argv)
    assert not any(tmp_path.iterdir())  # refused before the folder is written


def test_collector_refuses_domain_cells_of_another_game():
    with pytest.raises(ValueError, match="memory layout of Pitfall"):
        GoExploreCollector(
            AtariExploreEnvFactory(MR), cell_repr=PitfallCells(), frames_per_batch=4, steps=2
        )
    MontezumaCells.check_env(MR)  # its own game is fine


def test_help_lists_what_a_resume_may_change(capsys):
    with pytest.raises(SystemExit):
        main(["explore", "--help"])
    out = "".join(capsys.readouterr().out.split())  # argparse wraps lines at hyphens too
    flags = ",".join("--" + k.replace("_", "-") for k in RESUMABLE)
    assert f"only{flags}maychange" in out
    assert {"frames", "workers", "checkpoint_every", "checkpoint_seconds"} <= set(RESUMABLE)


def test_resume_rejects_out_and_overwrite(run_copy, tmp_path):
    with pytest.raises(SystemExit, match="drop --out / --overwrite"):
        main(["explore", "--resume", str(run_copy), "--out", str(tmp_path / "x")])


def test_namespace_of_a_new_run_has_no_hidden_defaults():
    # every option stored in run.json is given explicitly or by its documented default
    from torchrl_goexplore.cli.commands import make_parser
    from torchrl_goexplore.cli.explore import new_run_config

    args = make_parser().parse_args(
        ["explore", "--env", MR, "--cells", "montezuma", "--frames", "10", "--out", "x"]
    )
    assert isinstance(args, argparse.Namespace)
    config = new_run_config(args)
    assert config["seed"] == 0 and config["checkpoint_every"] == 100
    assert config["log_every"] == 5 and config["montezuma_cells"] == {"x_repeat": 2, "lives": False}
    assert "max_episode_steps" not in config  # a Fetch option: the task's own


# -- workers on Ray ----------------------------------------------------------------------
# slow: Ray's exploration workers are tested in tests/collectors/test_workers.py, the
# command's worker option with processes here; this joins the two (make test-slow)
@pytest.mark.slow
def test_explore_on_ray_with_two_workers(tmp_path):
    pytest.importorskip("ray", reason="the Ray backend needs the 'ray' extra")
    import ray

    out = tmp_path / "ray"
    assert _explore(out, 4000, "--workers", "2", "--backend", "ray") == 0
    s = _summary(out)
    assert s["frames"] >= 4000 and s["workers"] == 2 and s["cells"] > 1
    assert json.loads((out / "run.json").read_text())["backend"] == "ray"
    assert not ray.is_initialized()  # the local instance it started is shut down


def test_address_needs_the_ray_backend(tmp_path):
    with pytest.raises(SystemExit, match="--address needs --backend ray"):
        _explore(tmp_path / "x", 100, "--address", "auto")


def test_a_folder_saved_by_the_collector_is_read_as_it_is(tmp_path):
    c = GoExploreCollector(
        AtariExploreEnvFactory(MR), cell_repr=MontezumaCells(), frames_per_batch=120, steps=30
    )
    try:
        c.step()
        save_collector(c, tmp_path / "saved", {"env": MR, "cells": "montezuma"})
    finally:
        c.shutdown()
    checkpoint, config = exploration_checkpoint(tmp_path / "saved")  # what demos and plot read
    assert checkpoint == tmp_path / "saved" and config == {"env": MR, "cells": "montezuma"}
    (tmp_path / "saved" / "collector.json").write_text("{broken")
    with pytest.raises(SystemExit, match="collector.json is not valid JSON"):
        main(["demos", "--archive", str(tmp_path / "saved"), "--out", str(tmp_path / "d")])
