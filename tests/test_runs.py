"""Run folders: creation rules, the lock, atomic checkpoints, verification, log trimming."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import time

import pytest

from torchrl_goexplore.runs import (
    CheckpointError,
    RunFolder,
    RunFolderError,
    atomic_write_text,
    read_json,
    trim_csv_logs,
)


def _write_state(value):
    def write(folder):
        (folder / "state.json").write_text(json.dumps({"value": value}))
        (folder / "blob.bin").write_bytes(bytes(range(256)) * 4)

    return write


def _state(path):
    return json.loads((path / "state.json").read_text())["value"]


@pytest.fixture
def run(tmp_path):
    folder = RunFolder(tmp_path / "run", "explore")
    folder.create(overwrite=False)
    return folder


# -- creation ----------------------------------------------------------------------------
def test_create_refuses_a_non_empty_folder(tmp_path):
    (tmp_path / "mine.txt").write_text("my notes")
    with pytest.raises(RunFolderError, match="not empty.*mine.txt.*another folder"):
        RunFolder(tmp_path, "explore").create(overwrite=False)
    with pytest.raises(RunFolderError, match="goexplore did not write.*refusing to delete"):
        RunFolder(tmp_path, "explore").create(overwrite=True)
    assert (tmp_path / "mine.txt").read_text() == "my notes"


def test_overwrite_clears_a_run(run):
    with run.lock():
        run.write_config({"frames": 1})
        run.commit(_write_state(1))
        (run.child("logs") / "x.csv").parent.mkdir()
    with pytest.raises(RunFolderError, match="explore` output.*--resume.*--overwrite"):
        run.create(overwrite=False)
    run.create(overwrite=True)
    with run.lock():
        run.clear()
        assert sorted(p.name for p in run.path.iterdir()) == [".goexplore.json", ".lock"]


@pytest.mark.parametrize(
    "foreign",
    [
        {"checkpoints/epoch=1.ckpt": b"lightning", "data.csv": b"1,2"},
        {"run.json": b'{"frames": 3}', "thesis.tex": b"\\section{}"},
        {"checkpoints/000001/manifest.json": b"{}"},
    ],
)
def test_overwrite_never_deletes_another_tools_files(tmp_path, foreign):
    for name, data in foreign.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(data)
    with pytest.raises(RunFolderError, match="did not write.*refusing to delete"):
        RunFolder(tmp_path, "explore").create(overwrite=True)
    assert {n: (tmp_path / n).read_bytes() for n in foreign} == foreign


def test_overwrite_keeps_to_its_own_command_and_its_own_entries(run):
    with run.lock():
        run.write_config({"frames": 1})
    with pytest.raises(RunFolderError, match="explore` output, not one of `goexplore robustify`"):
        RunFolder(run.path, "robustify").create(overwrite=True)
    (run.path / "notes.txt").write_text("mine")
    with pytest.raises(RunFolderError, match="1 entries the run did not write.*notes.txt"):
        run.create(overwrite=True)
    assert (run.path / "notes.txt").read_text() == "mine"


def test_create_refuses_a_file(tmp_path):
    (tmp_path / "f").write_text("x")
    with pytest.raises(RunFolderError, match="is a file"):
        RunFolder(tmp_path / "f", "explore").create(overwrite=False)


def test_keep_must_be_positive(tmp_path):
    with pytest.raises(ValueError, match="keep must be >= 1"):
        RunFolder(tmp_path, "explore", keep=0)


# -- lock --------------------------------------------------------------------------------
def test_second_process_fails_at_once_naming_the_holder(run):
    holder = textwrap.dedent(
        f"""
        import sys, time
        from torchrl_goexplore.runs import RunFolder
        with RunFolder({str(run.path)!r}, "explore").lock():
            print("locked", flush=True)
            time.sleep(30)
        """
    )
    proc = subprocess.Popen([sys.executable, "-c", holder], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        start = time.monotonic()
        with pytest.raises(RunFolderError) as err:
            with run.lock():
                pass
        assert time.monotonic() - start < 1.0
        assert str(run.path) in str(err.value) and f"process {proc.pid}" in str(err.value)
    finally:
        proc.kill()
        proc.wait()
    with run.lock():  # released by the holder's death
        pass


def test_writes_need_the_lock(run):
    with pytest.raises(RuntimeError, match="lock"):
        run.commit(_write_state(1))
    with pytest.raises(RuntimeError, match="lock"):
        run.write_config({})


# -- checkpoints -------------------------------------------------------------------------
def test_commit_switches_the_current_checkpoint_and_links_files(run):
    with run.lock():
        first = run.commit(_write_state(1))
        second = run.commit(_write_state(2))
    assert (first.name, second.name) == ("000001", "000002")
    assert os.readlink(run.path / "checkpoint") == "checkpoints/000002"
    assert _state(run.path) == 2  # run/state.json follows the current checkpoint
    manifest = read_json(second / "manifest.json")
    assert sorted(manifest["files"]) == ["blob.bin", "state.json"]
    assert run.load_checkpoint() == second


def test_old_checkpoints_are_pruned_to_keep(tmp_path):
    run = RunFolder(tmp_path / "r", "explore", keep=2)
    run.create(overwrite=False)
    with run.lock():
        for i in range(5):
            run.commit(_write_state(i))
    assert sorted(p.name for p in (run.path / "checkpoints").iterdir()) == ["000004", "000005"]


def test_a_failed_write_leaves_the_previous_checkpoint_current(run):
    def broken(folder):
        (folder / "state.json").write_text("{half")
        raise OSError("disk full")

    with run.lock():
        run.commit(_write_state(1))
        with pytest.raises(OSError, match="disk full"):
            run.commit(broken)
    assert _state(run.load_checkpoint()) == 1
    assert [p.name for p in (run.path / "checkpoints").iterdir()] == ["000001"]


@pytest.mark.parametrize("kind", ["enospc", "torch-zip-writer"])
def test_a_full_disk_is_one_error_naming_the_intact_checkpoint(run, kind, monkeypatch):
    import errno
    import shutil
    from collections import namedtuple

    def full(folder):
        (folder / "state.json").write_text("{half")
        if kind == "enospc":
            raise OSError(errno.ENOSPC, "No space left on device")
        # torch.save's zip writer drops the errno; the free space tells
        usage = namedtuple("usage", "total used free")(2**20, 2**20, 0)
        monkeypatch.setattr(shutil, "disk_usage", lambda path: usage)
        raise RuntimeError("[enforce fail at inline_container.cc:672] . unexpected pos")

    with run.lock():
        run.commit(_write_state(1))
        with pytest.raises(RunFolderError, match="no space left on device") as err:
            run.commit(full)
    assert "checkpoints/000001, is intact" in str(err.value)
    assert _state(run.load_checkpoint()) == 1
    assert [p.name for p in (run.path / "checkpoints").iterdir()] == ["000001"]


def test_stale_staging_and_temporary_files_are_removed_by_the_next_lock(run):
    with run.lock():
        run.commit(_write_state(1))
    stale = run.path / "checkpoints" / ".staging-999-abcd"
    stale.mkdir()
    (stale / "archive.npz").write_bytes(b"partial")
    (run.path / "run.json.999.abcd.tmp").write_text("{")
    (run.path / ".checkpoint.abcd").symlink_to("checkpoints/000001")
    with run.lock():
        pass
    assert not stale.exists()
    assert not list(run.path.glob("*.tmp")) and not list(run.path.glob(".checkpoint.*"))


@pytest.mark.parametrize("damage", ["truncated", "flipped", "missing", "manifest_garbage"])
def test_a_damaged_checkpoint_falls_back_to_the_previous_one(run, damage, capsys):
    with run.lock():
        run.commit(_write_state(1))
        current = run.commit(_write_state(2))
    blob = current / "blob.bin"
    if damage == "truncated":
        blob.write_bytes(blob.read_bytes()[:100])
    elif damage == "flipped":
        data = bytearray(blob.read_bytes())
        data[500] ^= 0x01
        blob.write_bytes(bytes(data))
    elif damage == "missing":
        blob.unlink()
    else:
        (current / "manifest.json").write_text("not json")
    chosen = run.load_checkpoint()
    assert _state(chosen) == 1
    err = capsys.readouterr().err
    assert "resuming from the previous checkpoint" in err and str(current) in err


def test_no_intact_checkpoint_is_refused_by_name(run):
    with run.lock():
        only = run.commit(_write_state(1))
    (only / "blob.bin").write_bytes(b"")
    with pytest.raises(CheckpointError, match="blob.bin has 0 bytes.*--overwrite"):
        run.load_checkpoint()


def test_no_checkpoint_at_all(run):
    assert not run.has_checkpoint()
    with pytest.raises(CheckpointError, match="has no checkpoint"):
        run.load_checkpoint()


def test_a_copy_that_followed_the_links_still_commits(run, tmp_path):
    import shutil

    with run.lock():
        run.commit(_write_state(1))
    copy = RunFolder(tmp_path / "copy", "explore")
    shutil.copytree(run.path, copy.path)  # the links become files and a directory
    assert not (copy.path / "checkpoint").is_symlink()
    with copy.lock():
        assert _state(copy.load_checkpoint()) == 1
        copy.commit(_write_state(2))
    assert os.readlink(copy.path / "checkpoint") == "checkpoints/000002"
    assert _state(copy.path) == 2


# -- small files -------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("content", "match"),
    [
        (None, "is missing"),
        ("", "not valid JSON"),
        ('{"config": {"env": ', "not valid JSON"),
        ("[1, 2]", "does not hold a JSON object"),
        ('{"other": 1}', r"lacks \['config'\]"),
        (b"\xff\xfe\x00garbage", "not a text file"),
    ],
)
def test_read_json_refuses_by_name(tmp_path, content, match):
    path = tmp_path / "collector.json"
    if isinstance(content, bytes):
        path.write_bytes(content)
    elif content is not None:
        path.write_text(content)
    with pytest.raises(CheckpointError, match=match) as err:
        read_json(path, required=("config",))
    assert str(path) in str(err.value)


def test_atomic_write_leaves_no_temporary_file(tmp_path):
    atomic_write_text(tmp_path / "a.txt", "one")
    atomic_write_text(tmp_path / "a.txt", "two")
    assert (tmp_path / "a.txt").read_text() == "two"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]


def test_trim_csv_logs_drops_rows_after_the_checkpoint_and_repeats(tmp_path):
    scalars = tmp_path / "scalars"
    scalars.mkdir()
    (scalars / "cells.csv").write_text("100,1.0\n200,2.0\n300,3.0\n200,2.0\n400,4")
    (scalars / "rooms.csv").write_text("100,1.0\n")
    assert trim_csv_logs(tmp_path, 200) == 3
    assert (scalars / "cells.csv").read_text() == "100,1.0\n200,2.0\n"
    assert (scalars / "rooms.csv").read_text() == "100,1.0\n"


# -- staged outputs ----------------------------------------------------------------------
def test_a_staged_output_replaces_its_own_only_when_complete(tmp_path):
    from torchrl_goexplore.runs import staged_output

    out = tmp_path / "eval"
    with staged_output(out, "evaluate", overwrite=False) as staging:
        (staging / "summary.json").write_text('{"n": 1}')
    with pytest.raises(RuntimeError, match="halfway"):
        with staged_output(out, "evaluate", overwrite=True) as staging:
            (staging / "summary.json").write_text('{"n": 2}')
            raise RuntimeError("failed halfway")
    assert (out / "summary.json").read_text() == '{"n": 1}'
    assert sorted(p.name for p in tmp_path.iterdir()) == [".eval.lock", "eval"]
    with staged_output(out, "evaluate", overwrite=True) as staging:
        (staging / "summary.json").write_text('{"n": 3}')
    assert (out / "summary.json").read_text() == '{"n": 3}'


def test_a_staged_output_refuses_other_folders_before_writing(tmp_path):
    from torchrl_goexplore.runs import staged_output

    user = tmp_path / "u2"
    (user / "scratch").mkdir(parents=True)
    (user / "scratch" / "my.txt").write_text("mine")
    (user / "report.json").write_text('{"mine": 1}')
    for overwrite in (False, True):
        with pytest.raises(RunFolderError, match="not empty|did not write"):
            with staged_output(user, "demos", overwrite=overwrite):
                raise AssertionError("never reached")
    assert (user / "scratch" / "my.txt").read_text() == "mine"
    assert (user / "report.json").read_text() == '{"mine": 1}'
    run = RunFolder(tmp_path / "run", "robustify")
    run.create(overwrite=False)
    with run.lock():
        run.write_config({})
    with pytest.raises(RunFolderError, match="robustify` output, not one of `goexplore evaluate`"):
        with staged_output(run.path, "evaluate", overwrite=True):
            raise AssertionError("never reached")


def test_a_report_page_inside_a_run_goes_with_it_on_overwrite(run):
    from torchrl_goexplore.runs import adopt

    with run.lock():
        run.write_config({"frames": 1})
    page = run.path / "report.html"
    page.write_text("<html></html>")
    assert adopt(page)
    run.create(overwrite=True)  # refused if the page were not the run's own
    with run.lock():
        assert not adopt(page)  # the run is in use: left as it is
    assert not adopt(run.path.parent / "elsewhere.html")


def test_a_staged_file_leaves_nothing_beside_it_and_keeps_the_old_one_on_failure(tmp_path):
    from torchrl_goexplore.runs import staged_file

    out = tmp_path / "page.html"
    with staged_file(out, overwrite=False) as staging:
        staging.write_text("first")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["page.html"]  # no lock, no temp
    with pytest.raises(RuntimeError), staged_file(out, overwrite=True) as staging:
        staging.write_text("half")
        raise RuntimeError("the report failed halfway")
    assert out.read_text() == "first" and sorted(p.name for p in tmp_path.iterdir()) == [
        "page.html"
    ]
    with staged_file(out, overwrite=True) as staging:
        staging.write_text("second")
    assert out.read_text() == "second"
