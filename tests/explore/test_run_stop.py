"""``goexplore explore`` stopped by SIGTERM: it ends after the iteration in flight with a
checkpoint from which ``--resume`` explores exactly as the unbroken run (two workers)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np

from torchrl_goexplore.cli import main

MR = "ALE/MontezumaRevenge-v5"
ARGS = ["--env", MR, "--cells", "montezuma", "--workers", "2", "--seed", "3"]
SMALL = ["--cells-per-iteration", "10", "--steps", "20", "--checkpoint-every", "1"]


def _frames(out) -> int:
    try:
        return json.loads((out / "summary.json").read_text())["frames"]
    except (OSError, ValueError, KeyError):
        return 0


def _stopped_run(out, after_frames: int) -> dict:
    """A run far longer than the test, sent SIGTERM once a checkpoint passed ``after_frames``."""
    command = [sys.executable, "-m", "torchrl_goexplore.cli", "explore", *ARGS, *SMALL]
    proc = subprocess.Popen([*command, "--frames", "100000000", "--out", str(out)])
    try:
        deadline = time.monotonic() + 240
        while _frames(out) < after_frames:
            assert proc.poll() is None, "the run ended before the signal"
            assert time.monotonic() < deadline, "no checkpoint past the frames in time"
            time.sleep(0.1)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=120) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
    return json.loads((out / "summary.json").read_text())


def test_sigterm_stops_after_the_iteration_and_the_resume_is_bit_exact(tmp_path):
    summary = _stopped_run(tmp_path / "stopped", after_frames=4000)
    assert summary["status"] == "interrupted" and summary["interrupted"] is True
    assert summary["frames"] < 16000
    argv = ["explore", "--resume", str(tmp_path / "stopped"), "--frames", "16000"]
    assert main(argv) == 0
    unbroken_argv = ["explore", *ARGS, *SMALL, "--frames", "16000"]
    assert main([*unbroken_argv, "--out", str(tmp_path / "one")]) == 0
    resumed = np.load(tmp_path / "stopped" / "archive.npz")
    unbroken = np.load(tmp_path / "one" / "archive.npz")
    assert sorted(resumed.files) == sorted(unbroken.files)
    for name in resumed.files:
        if name != "meta":
            np.testing.assert_array_equal(resumed[name], unbroken[name], err_msg=name)
