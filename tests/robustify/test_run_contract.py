"""``goexplore robustify`` / ``evaluate`` keep the run-folder contract: no data loss, one
lock, resume keeps or refuses, logs without repeated rows, checkpoints on a set interval."""

import hashlib
import json
import shutil

import pytest

from torchrl_goexplore.cli import main
from torchrl_goexplore.runs import RunFolder

SMALL = ["--num-envs", "2", "--sil-envs", "1", "--rollout-len", "16"]


def _robustify(demos, out, frames=32, *extra):
    argv = ["robustify", "--demos", str(demos), "--out", str(out), "--frames", str(frames)]
    return main([*argv, *SMALL, *extra])


@pytest.fixture(scope="module")
def base_run(demos_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("contract") / "rob"
    assert _robustify(demos_dir, out) == 0
    return out


@pytest.fixture
def run(base_run, tmp_path):
    out = tmp_path / "rob"
    shutil.copytree(base_run, out, symlinks=True)
    return out


def _digests(folder):
    return {
        p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.is_symlink() and p.name != ".lock"
    }


def test_a_run_commits_its_checkpoint_summary_and_plots_as_one_unit(base_run):
    current = (base_run / "checkpoint").resolve()
    manifest = json.loads((current / "manifest.json").read_text())
    assert {"checkpoint.pt", "summary.json", "curriculum.png"} <= set(manifest["files"])
    for name in ("checkpoint.pt", "summary.json"):
        assert (base_run / name).is_symlink() and (base_run / name).resolve().parent == current
    stored = json.loads((base_run / "run.json").read_text())
    assert stored["demos"].startswith("/")  # absolute: a resume may run from elsewhere
    summary = json.loads((base_run / "summary.json").read_text())
    assert summary["config"]["checkpoint_every_s"] == 60.0


def test_out_on_an_existing_run_is_refused_then_replaced_with_overwrite(run, demos_dir):
    before = _digests(run)
    with pytest.raises(SystemExit, match="robustify` output.*--resume.*--overwrite"):
        _robustify(demos_dir, run)
    assert _digests(run) == before
    assert _robustify(demos_dir, run, 16, "--overwrite") == 0
    assert json.loads((run / "summary.json").read_text())["frames"] == 48  # one batch


@pytest.mark.parametrize("names", [["summary.json"], ["progress.png", "notes.txt"]])
def test_out_on_a_folder_of_user_files_is_refused_unchanged(tmp_path, demos_dir, names):
    for name in names:
        (tmp_path / name).write_text(f"the user's {name}")
    before = _digests(tmp_path)
    for extra in ([], ["--overwrite"]):
        with pytest.raises(SystemExit, match="not empty|goexplore did not write"):
            _robustify(demos_dir, tmp_path, 16, *extra)
    assert _digests(tmp_path) == before


def test_overwrite_leaves_files_the_run_did_not_write(run, demos_dir):
    (run / "notes.txt").write_text("mine")
    with pytest.raises(SystemExit, match="entries the run did not write.*notes.txt"):
        _robustify(demos_dir, run, 16, "--overwrite")
    assert (run / "notes.txt").read_text() == "mine"


def test_evaluate_never_writes_into_the_run_it_reads(run):
    before = _digests(run)
    argv = ["evaluate", "--checkpoint", str(run), "--episodes", "2", "--out", str(run)]
    for extra in ([], ["--overwrite"]):
        with pytest.raises(SystemExit, match="not empty|robustify` output, not one of"):
            main(argv + extra)
    assert _digests(run) == before


def test_a_second_process_on_the_run_is_refused(run):
    with RunFolder(run, "robustify").lock():
        with pytest.raises(SystemExit, match="in use by process"):
            main(["robustify", "--resume", str(run), "--frames", "16"])


@pytest.mark.parametrize(
    "extra, option",
    [
        (["--num-envs", "4"], "--num-envs"),
        (["--no-sil"], "--no-sil"),
        (["--env", "ALE/Pong-v5"], "--env"),
        (["--epochs", "1"], "--epochs"),
        (["--seed", "3"], "--seed"),
        (["--out", "elsewhere"], "--out"),
        (["--overwrite"], "--overwrite"),
    ],
)
def test_resume_refuses_an_option_that_differs_from_the_run(run, extra, option):
    before = _digests(run)
    with pytest.raises(SystemExit, match=f"{option}"):
        main(["robustify", "--resume", str(run), "--frames", "16", *extra])
    assert _digests(run) == before


def test_resume_takes_the_stored_values_repeated_and_runs_from_another_directory(
    run, demos_dir, tmp_path, monkeypatch
):
    other = tmp_path / "elsewhere"
    other.mkdir()
    monkeypatch.chdir(other)
    argv = ["robustify", "--resume", str(run), "--frames", "16", "--num-envs", "2"]
    assert main([*argv, "--demos", str(demos_dir), "--checkpoint-seconds", "30"]) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["frames"] == 96 and summary["config"]["checkpoint_every_s"] == 30.0


def test_resume_drops_the_log_rows_after_its_checkpoint(run):
    scalars = sorted((run / "robustify").rglob("*.csv"))
    assert scalars
    with open(scalars[0], "a") as fh:  # rows a killed run logged after its checkpoint
        fh.write("999999,1.0\n")
    assert main(["robustify", "--resume", str(run), "--frames", "32"]) == 0
    for csv in scalars:
        steps = [float(line.split(",")[0]) for line in csv.read_text().splitlines()]
        assert steps == sorted(set(steps)) and max(steps) <= 96, csv


def test_video_refuses_a_damaged_checkpoint(run, tmp_path):
    current = (run / "checkpoint.pt").resolve()
    data = bytearray(current.read_bytes())
    for i in range(len(data) // 2, len(data) // 2 + 64):
        data[i] ^= 0xFF
    current.write_bytes(bytes(data))
    with pytest.raises(SystemExit, match="checkpoint.pt is corrupt"):
        main(["video", "--checkpoint", str(run), "--out", str(tmp_path / "v.gif")])
    assert not (tmp_path / "v.gif").exists()


def test_nothing_is_written_to_out_before_the_demonstrations_are_checked(tmp_path):
    out = tmp_path / "rob"
    with pytest.raises(SystemExit, match="buffer"):
        _robustify(tmp_path / "no-demos", out, 16)
    assert not out.exists()
