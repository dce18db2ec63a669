"""``goexplore video``: replays of archives and demonstrations, and policy episodes."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("imageio_ffmpeg", reason="the video encoder comes with the report extra")
import imageio.v2 as iio  # noqa: E402

from torchrl_goexplore.cli import main
from torchrl_goexplore.reporting.frames import overlay, write_video
from torchrl_goexplore.reporting.video import best_trajectory

FETCH_CONFIG = {
    "env": "FetchPickAndPlace-v4",
    "cells": "fetch",
    "seed": 0,
    "max_episode_steps": 300,
    "end_on_life_loss": False,
}


@pytest.fixture(scope="module")
def fetch_run(fetch_success_archive, tmp_path_factory):
    run = tmp_path_factory.mktemp("video") / "fetch"
    run.mkdir()
    fetch_success_archive.save(run / "archive.npz")
    (run / "collector.json").write_text(json.dumps({"config": FETCH_CONFIG}))
    return run


def _frames(path):
    reader = iio.get_reader(path)
    try:
        return [np.asarray(f) for f in reader]
    finally:
        reader.close()


def test_fetch_success_replayed_from_the_archive(fetch_run, fetch_success_archive, tmp_path):
    out = tmp_path / "best.mp4"
    assert main(["video", str(fetch_run), "--out", str(out)]) == 0
    frames = _frames(out)
    _, actions, score = best_trajectory(fetch_success_archive)
    assert score == 1.0 and len(actions) == fetch_success_archive.finished["length"].min()
    assert len(frames) == len(actions) + 1
    # the MuJoCo render: a scene, not a blank frame, and the score band on top
    body = frames[-1][20:].astype(np.float64)
    assert body.std() > 10 and frames[-1][:20].mean() < 60


def test_video_reports_the_replayed_score(fetch_run, tmp_path, capsys):
    assert main(["video", str(fetch_run), "--out", str(tmp_path / "best.webm")]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["score"] == result["expected"] == 1.0
    assert (tmp_path / "best.webm").read_bytes()[:4] == b"\x1a\x45\xdf\xa3"


def test_atari_frames_and_demo_video(tmp_path, capsys):
    run = tmp_path / "mr"
    argv = ["explore", "--env", "ALE/MontezumaRevenge-v5", "--cells", "montezuma"]
    argv += ["--frames", "6000", "--out", str(run), "--cells-per-iteration", "10", "--steps", "20"]
    assert main(argv) == 0
    capsys.readouterr()
    assert main(["video", str(run), "--cell", "BEST", "--out", str(tmp_path / "a.gif")]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    frames = _frames(tmp_path / "a.gif")
    assert len(frames) == result["steps"] + 1 and frames[0].shape[:2] == (440, 320)
    assert result["score"] == result["expected"]
    with pytest.raises(SystemExit, match="--cell 12345: no such cell"):
        main(["video", str(run), "--cell", "12345", "--out", str(tmp_path / "b.mp4")])
    with pytest.raises(SystemExit, match="--out must end with one of"):
        main(["video", str(run), "--out", str(tmp_path / "b.avi")])


def test_demo_and_policy_videos(fetch_run, tmp_path, capsys):
    demos = tmp_path / "demos"
    argv = ["demos", "--archive", str(fetch_run), "--out", str(demos), "--count", "2"]
    assert main(argv + ["--snapshot-every", "5"]) == 0
    capsys.readouterr()
    assert main(["video", str(demos), "--demo", "1", "--out", str(tmp_path / "d.mp4")]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["score"] == result["expected"] == 1.0
    assert len(_frames(tmp_path / "d.mp4")) == result["steps"] + 1
    rob = tmp_path / "rob"
    argv = ["robustify", "--demos", str(demos), "--out", str(rob), "--frames", "32"]
    assert main(argv + ["--num-envs", "2", "--rollout-len", "16", "--epochs", "1"]) == 0
    capsys.readouterr()
    argv = ["video", "--checkpoint", str(rob), "--episodes", "2", "--max-steps", "10"]
    assert main(argv + ["--out", str(tmp_path / "p.webm")]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert len(result["scores"]) == 2 and result["frames"] == 2 * 11
    assert len(_frames(tmp_path / "p.webm")) == 22


def test_overlay_and_writer_checks(tmp_path):
    frame = overlay(np.zeros((10, 16, 3), dtype=np.uint8), "score 1")
    assert frame.shape == (30, 16, 3)
    with pytest.raises(ValueError, match="no frames"):
        write_video([], tmp_path / "x.mp4")
