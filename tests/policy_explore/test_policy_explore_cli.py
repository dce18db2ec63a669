"""`goexplore policy-explore`: a tiny run writes its outputs and resumes; bad input is named."""

from __future__ import annotations

import json

import pytest

from torchrl_goexplore.cli import main
from torchrl_goexplore.policy_explore.checkpoint import load_policy_checkpoint
from torchrl_goexplore.policy_explore.trainer import PolicyExplorer
from torchrl_goexplore.runs import CheckpointError

TINY = ["--num-envs", "2", "--rollout-len", "16", "--hidden", "8", "--widths", "2,2,2"]
NEW = ["policy-explore", "--env", "ALE/MontezumaRevenge-v5", "--cells", "montezuma"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("pe") / "run"
    main([*NEW, "--frames", "1024", "--seed", "0", "--out", str(out), *TINY, "--quiet"])
    return out


def test_tiny_run_writes_summary_archive_logs_and_plot(run):
    summary = json.loads((run / "summary.json").read_text())
    for key in ("frames", "seconds", "frames_per_second", "cells", "rooms", "max_score"):
        assert summary[key] is not None, key
    assert "return_success" in summary
    assert summary["frames"] == 1024  # 8 batches of 2 envs x 16 steps x 4 frames
    assert summary["cells"] >= 2 and summary["rooms"] == 1
    assert summary["config"]["sticky_prob"] == 0.25
    for name in ("policy_archive.npz", "progress.png", "cells.png"):
        assert (run / name).is_file(), name
    scalars = run / "policy_explore" / "scalars"
    assert (scalars / "cells.csv").is_file() and (scalars / "max_score.csv").is_file()
    state = load_policy_checkpoint(run)
    assert state["counters"]["frames"] == 1024


def test_resume_continues_to_the_new_total(run, capsys):
    before = json.loads((run / "summary.json").read_text())
    main(["policy-explore", "--resume", str(run), "--frames", "1280", "--quiet"])
    after = json.loads((run / "summary.json").read_text())
    assert after["frames"] == 1280 and after["cells"] >= before["cells"]
    assert after["iterations"] == before["iterations"] + 2  # batches of 128 frames
    main(["policy-explore", "--resume", str(run), "--frames", "1280", "--quiet"])
    assert "nothing to do" in capsys.readouterr().out
    lines = (run / "policy_explore" / "scalars" / "cells.csv").read_text().splitlines()
    steps = [float(line.split(",")[0]) for line in lines]
    assert steps == sorted(set(steps))  # one row per step, in order
    # a resumed run may collect in worker processes
    main(["policy-explore", "--resume", str(run), "--frames", "1536", "--workers", "2", "--quiet"])
    summary = json.loads((run / "summary.json").read_text())
    assert summary["frames"] == 1536 and summary["config"]["workers"] == 2


def test_ablation_switches_reach_the_config(tmp_path):
    out = tmp_path / "ablation"
    args = [*NEW, "--frames", "128", "--out", str(out), *TINY, "--quiet", "--no-sil"]
    main([*args, "--no-trajectory", "--final-reward", "5", "--random-explore-prob", "0.2"])
    config = json.loads((out / "summary.json").read_text())["config"]
    assert config["ppo"]["sil_coef"] == 0.0 and config["num_sil_envs"] == 0
    assert config["follow_trajectory"] is False
    assert config["final_reward"] == 5.0 and config["random_explore_prob"] == 0.2


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--random-explore-prob", "2"], "argument --random-explore-prob: must be a number in"),
        (["--widths", "2,2"], "argument --widths: must be 3 filter counts"),
        (["--num-envs", "0"], "argument --num-envs: must be an integer >= 1"),
        (["--cells", "pitfall"], "Pitfall"),
        (["--workers", "9"], "--workers must be <= 3"),
        (["--backend", "ray"], "needs workers >= 1"),
    ],
)
def test_bad_options_are_named(tmp_path, extra, message, capsys):
    args = [*NEW, "--frames", "128", "--out", str(tmp_path / "x"), *TINY, *extra, "--quiet"]
    with pytest.raises(SystemExit) as exit_info:
        main(args)
    said = capsys.readouterr().err if exit_info.value.code == 2 else str(exit_info.value)
    assert message in said


def test_resume_refuses_fixed_options_a_missing_run_and_an_existing_out(run, tmp_path):
    with pytest.raises(SystemExit, match="leave out --env"):
        main(["policy-explore", "--resume", str(run), "--env", "ALE/Pitfall-v5", "--frames", "1"])
    with pytest.raises(SystemExit, match="no `goexplore policy-explore` run there"):
        main(["policy-explore", "--resume", str(tmp_path), "--frames", "4096"])
    with pytest.raises(SystemExit, match="policy-explore` output.*--resume.*--overwrite"):
        main([*NEW, "--frames", "128", "--out", str(run), *TINY])
    with pytest.raises(SystemExit, match="leave out --overwrite"):
        main(["policy-explore", "--resume", str(run), "--overwrite", "--frames", "1"])
    with pytest.raises(SystemExit, match="--frames"):
        main([*NEW, "--out", str(tmp_path / "y")])


def test_a_foreign_checkpoint_is_refused(tmp_path):
    import torch

    torch.save({"version": 1, "task": {}}, tmp_path / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="not a policy-explore checkpoint"):
        PolicyExplorer.from_checkpoint(tmp_path)


def test_evaluate_returns_to_the_best_cell(run, tmp_path):
    out = tmp_path / "eval"
    args = ["evaluate", "--checkpoint", str(run), "--goal", "best", "--episodes", "4"]
    main([*args, "--num-envs", "2", "--out", str(out), "--max-steps", "200"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 4 and len(summary["scores"]) == 4
    assert 0.0 <= summary["reached_rate"] <= 1.0 and len(summary["ci95"]) == 2
    assert summary["sticky_prob"] == 0.25 and summary["goal"] == "best"
    assert summary["goal_cell"]["room"] == 1  # the first room of Montezuma's Revenge
    assert max(summary["mean_length"], 1) <= 200


def test_evaluate_of_a_policy_run_needs_a_goal(run, tmp_path, capsys):
    with pytest.raises(SystemExit, match="give --goal"):
        main(["evaluate", "--checkpoint", str(run), "--out", str(tmp_path / "e")])
    with pytest.raises(SystemExit):
        main(["evaluate", "--checkpoint", str(run), "--goal", "best", "--episodes", "0",
              "--out", str(tmp_path / "e")])  # fmt: skip
    assert "argument --episodes: must be an integer >= 1" in capsys.readouterr().err


def test_the_archive_and_the_checkpoint_are_committed_as_one_unit(run, tmp_path):
    import shutil

    current = (run / "checkpoint").resolve()
    manifest = json.loads((current / "manifest.json").read_text())
    assert {"checkpoint.pt", "policy_archive.npz", "summary.json"} <= set(manifest["files"])
    assert (run / "policy_archive.npz").resolve().parent == current
    # a resume whose every archive is damaged is refused, naming the archive
    copy = tmp_path / "copy"
    shutil.copytree(run, copy, symlinks=True)
    for archive in (copy / "checkpoints").glob("*/policy_archive.npz"):
        archive.write_bytes(archive.read_bytes()[:-10])
    with pytest.raises(SystemExit, match="policy_archive.npz has .* bytes"):
        main(["policy-explore", "--resume", str(copy), "--frames", "4096", "--quiet"])
