"""``goexplore report``: the page's content (fast) and the page in a headless Chromium."""

from __future__ import annotations

import base64
import json
import os
import re
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("imageio_ffmpeg", reason="the video encoder comes with the report extra")

from torchrl_goexplore.cli import main
from torchrl_goexplore.reporting.report import build_report, report_kind, summary_rows

MR = "ALE/MontezumaRevenge-v5"
SMALL = ["--cells-per-iteration", "10", "--steps", "20"]


@pytest.fixture(scope="module")
def mr_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("report") / "mr"
    argv = ["explore", "--env", MR, "--cells", "montezuma", "--frames", "8000", "--out", str(out)]
    assert main(argv + SMALL) == 0
    return out


def test_summary_rows_flatten_and_count():
    rows = dict(summary_rows({"a": 1.5, "b": {"c": "x"}, "d": [1, 2], "e": list(range(20))}))
    assert rows == {"a": "1.5", "b.c": "x", "d": "1, 2", "e": "20 values"}


def test_exploration_page_content(mr_run):
    page = build_report(mr_run)
    summary = json.loads((mr_run / "summary.json").read_text())
    assert report_kind(mr_run) == "exploration"
    assert page.startswith("<!DOCTYPE html>") and page.endswith("</html>")
    for heading in ("Summary", "Curves", "Rooms found", "Best trajectory"):
        assert f"<h2>{heading}</h2>" in page, heading
    assert f"<th>cells</th><td>{summary['cells']:,}</td>" in page
    # self-contained: no address outside the page, every picture inline
    assert not re.search(r"(src|href)=\"(?!data:)", page)
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert len(images) >= 2
    assert all(base64.b64decode(i)[:8] == b"\x89PNG\r\n\x1a\n" for i in images)
    (video,) = re.findall(r'<video id="best-video"[^>]*src="data:video/webm;base64,([^"]+)"', page)
    assert base64.b64decode(video)[:4] == b"\x1a\x45\xdf\xa3"  # the EBML magic of WebM


def test_report_of_a_demos_folder(fetch_success_archive, tmp_path):
    run = tmp_path / "fetch"
    run.mkdir()
    fetch_success_archive.save(run / "archive.npz")
    config = {
        "env": "FetchPickAndPlace-v4",
        "cells": "fetch",
        "seed": 0,
        "max_episode_steps": 300,
        "end_on_life_loss": False,
    }
    (run / "collector.json").write_text(json.dumps({"config": config}))
    demos = tmp_path / "demos"
    argv = ["demos", "--archive", str(run), "--out", str(demos), "--count", "2"]
    assert main(argv + ["--snapshot-every", "5"]) == 0
    page = build_report(demos)
    assert "<h2>Demonstrations</h2>" in page and "<h2>Demonstration 0</h2>" in page
    report = json.loads((demos / "report.json").read_text())
    for demo in report["demos"]:
        assert f"<td>{demo['length']}</td>" in page
    assert 'src="data:video/webm;base64,' in page


def test_report_refuses_other_folders(tmp_path):
    with pytest.raises(SystemExit, match="not a run folder"):
        main(["report", str(tmp_path)])


def _chromium() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.skipif(
    _chromium() is None or shutil.which("chromedriver") is None,
    reason="no Chromium here: apt-get install chromium chromium-driver (.ci/run does)",
)
def test_page_in_headless_chromium(mr_run, tmp_path):
    """GOEXPLORE_REPORT_RUN=runs/demo opens the page of that exploration run instead."""
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium (the dev extra)")
    from selenium.webdriver.chrome.service import Service

    page = tmp_path / "report.html"
    run = os.environ.get("GOEXPLORE_REPORT_RUN") or str(mr_run)
    assert main(["report", run, "--out", str(page)]) == 0
    options = webdriver.ChromeOptions()
    options.binary_location = _chromium()
    profile = tempfile.mkdtemp(prefix="chromium-profile-")
    for flag in (
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--window-size=1200,2000",
        "--autoplay-policy=no-user-gesture-required",
        f"--user-data-dir={profile}",
    ):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(options=options, service=Service(shutil.which("chromedriver")))
    try:
        driver.get(page.resolve().as_uri())
        assert driver.title.startswith("exploration run")
        deadline = time.monotonic() + 20
        state = {}
        while time.monotonic() < deadline:
            state = driver.execute_script(
                "const v = document.getElementById('best-video');"
                "return {t: v.currentTime, paused: v.paused, error: v.error && v.error.code,"
                " ready: v.readyState, w: v.videoWidth};"
            )
            if state["t"] > 0.3:
                break
            time.sleep(0.2)
        assert state["error"] is None, state
        assert not state["paused"] and state["t"] > 0.3 and state["w"] == 320, state
        images = driver.execute_script(
            "return [...document.images].map(i => i.complete && i.naturalWidth > 0);"
        )
        assert images and all(images)
        errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        assert errors == []
        shot = tmp_path / "report.png"
        driver.save_screenshot(str(shot))
        assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 10_000
        keep = Path(tempfile.gettempdir()) / "goexplore-report-screenshot.png"
        shutil.copy(shot, keep)
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def test_fetch_exploration_page_has_the_archive_map(tmp_path):
    run = tmp_path / "fetch"
    argv = ["explore", "--env", "FetchPickAndPlace-v4", "--cells", "fetch", "--frames", "400"]
    assert main(argv + ["--out", str(run), "--cells-per-iteration", "4", "--steps", "10"]) == 0
    page = build_report(run, video=False)
    assert "<h2>Archive map</h2>" in page and "Best trajectory" not in page
    map_html = page.split("<h2>Archive map</h2>")[1]
    assert map_html.lstrip().startswith('<img alt="" src="data:image/png;base64,')
    assert "<th>success</th><td>False</td>" in page


def test_robustify_and_evaluate_pages(tmp_path):
    from torchrl_goexplore.data import ArchiveTrajectory, DemoBuffer, replay_demonstration
    from torchrl_goexplore.envs.toy import CodeCorridorEnv

    demos = tmp_path / "demos"
    env_fn = lambda: CodeCorridorEnv(length=5)  # noqa: E731
    code = env_fn().code.copy()
    demo = replay_demonstration(
        env_fn, ArchiveTrajectory(code, np.array([0, 0, 0, 0, 1.0]), 1.0), snapshot_every=1
    )
    buffer = DemoBuffer(len(demo), scratch_dir=demos / "scratch")
    buffer.add_demo(demo, "corridor")
    buffer.save(demos / "buffer")
    (demos / "report.json").write_text(
        json.dumps(
            {
                "exploration": {"env": "corridor", "cells": "corridor", "corridor": {"length": 5}},
                "demos": [],
            }
        )
    )
    rob = tmp_path / "rob"
    argv = ["robustify", "--demos", str(demos), "--out", str(rob), "--frames", "64"]
    argv += ["--num-envs", "2", "--rollout-len", "16", "--eval-every", "32"]
    assert main(argv + ["--eval-episodes", "2"]) == 0
    assert report_kind(rob) == "robustify"
    page = build_report(rob)
    for heading in ("Summary", "Curriculum", "Evaluation"):
        assert f"<h2>{heading}</h2>" in page, heading
    assert "<details><summary>task and config</summary>" in page
    # the corridor has no screen: the page says so instead of a video
    assert "no video: no frames for CodeCorridorEnv" in page
    ev = tmp_path / "eval"
    assert main(["evaluate", "--checkpoint", str(rob), "--episodes", "4", "--out", str(ev)]) == 0
    assert report_kind(ev) == "evaluation"
    page = build_report(ev)
    assert "<h2>Scores</h2>" in page and "<th>mean_score</th>" in page
    mean_score = (ev / "logs" / "scalars" / "mean_score.csv").read_text()
    assert mean_score.startswith(f"{json.loads((rob / 'summary.json').read_text())['frames']},")


def test_a_policy_explore_run_is_titled_as_one(tmp_path):
    from torchrl_goexplore.reporting.report import _title_kind
    from torchrl_goexplore.runs import RunFolder

    run = RunFolder(tmp_path / "pe", "policy-explore")
    run.create(overwrite=False)
    with run.lock():
        run.write_config({})
    assert _title_kind(run.path, "robustify") == "policy-explore"
    assert _title_kind(tmp_path, "robustify") == "robustify"
