"""``goexplore robustify`` / ``goexplore evaluate`` on a corridor demonstration folder."""

import json

import pytest

from torchrl_goexplore.cli import main
from torchrl_goexplore.robustify.demos import load_demos


def test_robustify_resume_and_evaluate(demos_dir, tmp_path, capsys):
    out = tmp_path / "rob"
    argv = ["robustify", "--demos", str(demos_dir), "--out", str(out), "--frames", "96"]
    ppo = ["--num-envs", "2", "--sil-envs", "1", "--rollout-len", "16"]
    assert main(argv + ppo + ["--epochs", "2", "--minibatches", "2", "--device", "cpu"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["ppo"]["epochs"] == 2 and summary["config"]["ppo"]["minibatches"] == 2
    assert summary["config"]["device"] == "cpu"
    assert summary["frames"] == 96 and summary["task"]["task"] == "corridor"
    assert (out / "checkpoint.pt").exists() and (out / "curriculum.png").exists()
    assert summary["config"]["ppo"]["lr"] == 1e-4
    assert summary["config"]["ppo"]["bootstrap_truncated"] is False
    assert main(["robustify", "--resume", str(out), "--frames", "48", "--lr", "3e-5"]) == 0
    resumed = json.loads((out / "summary.json").read_text())
    assert resumed["frames"] == 144 and resumed["config"]["ppo"]["lr"] == 3e-5
    ev = tmp_path / "eval"
    argv = ["evaluate", "--checkpoint", str(out), "--episodes", "6", "--out", str(ev)]
    assert main(argv + ["--num-envs", "3"]) == 0
    result = json.loads((ev / "summary.json").read_text())
    assert len(result["scores"]) == 6 and len(result["ci95"]) == 2
    assert 0.0 <= result["success_rate"] <= 1.0 and result["frames_trained"] == 144
    assert result["sticky_prob"] == 0.25 and result["deterministic"] is False
    assert main(argv + ["--num-envs", "3", "--deterministic", "--overwrite"]) == 0
    assert json.loads((ev / "summary.json").read_text())["deterministic"] is True


def test_robustify_needs_demos_and_a_budget(demos_dir, tmp_path):
    with pytest.raises(SystemExit, match="minutes"):
        main(["robustify", "--demos", str(demos_dir), "--out", str(tmp_path)])
    with pytest.raises(SystemExit, match="demos"):
        main(["robustify", "--frames", "10"])
    with pytest.raises(SystemExit, match="buffer"):
        main(["robustify", "--demos", str(tmp_path), "--out", str(tmp_path), "--frames", "1"])
    with pytest.raises(SystemExit, match="checkpoint"):
        main(["evaluate", "--checkpoint", str(tmp_path), "--out", str(tmp_path / "ev")])


def test_load_demos_reads_the_buffer(demos_dir):
    demos, report = load_demos(demos_dir)
    assert len(demos) == 1 and demos[0].batch_size[0] == 5
    assert report["exploration"]["env"] == "corridor"


def test_bootstrap_truncated_flag_reaches_the_loss(demos_dir, tmp_path):
    out = tmp_path / "rob"
    argv = ["robustify", "--demos", str(demos_dir), "--out", str(out), "--frames", "32"]
    ppo = ["--num-envs", "2", "--sil-envs", "1", "--rollout-len", "16"]
    assert main(argv + ppo + ["--bootstrap-truncated"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["ppo"]["bootstrap_truncated"] is True
    # a resumed run keeps it: the option is part of the saved configuration
    assert main(["robustify", "--resume", str(out), "--frames", "16"]) == 0
    assert json.loads((out / "summary.json").read_text())["config"]["ppo"]["bootstrap_truncated"]


def test_robustify_collects_in_worker_processes(demos_dir, tmp_path, capsys):
    out = tmp_path / "rob"
    argv = ["robustify", "--demos", str(demos_dir), "--out", str(out), "--frames", "48"]
    ppo = ["--num-envs", "2", "--sil-envs", "1", "--rollout-len", "16", "--workers", "1"]
    assert main(argv + ppo) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["workers"] == 1 and summary["frames"] == 48
    with pytest.raises(SystemExit):
        main(argv + ["--workers", "0"])
    assert "argument --workers: must be an integer >= 1" in capsys.readouterr().err
