"""The fault-injection benchmark, short: SIGKILL three times (one kill per moment), resume."""

from __future__ import annotations

import importlib.util
from pathlib import Path

BENCHMARK = Path(__file__).parents[2] / "benchmarks" / "kill_resume.py"


def _load():
    spec = importlib.util.spec_from_file_location("kill_resume", BENCHMARK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_kill_resumes_and_loses_no_committed_cell(tmp_path):
    result = _load().main(
        ["--runs", "3", "--max-wait", "1.0", "--checkpoint-seconds", "1.0", "--out", str(tmp_path)]
    )
    assert result["resumes_attempted"] == 3
    assert result["resumes_succeeded"] == 3
    assert result["cells_lost_beyond_interval"] == 0
    assert result["final_exit_code"] == 0 and result["final_frames"] > 0
    # each kill loses at most what was explored since the last commit: one interval plus
    # the iteration in flight (20 cells x 50 steps x 4 frames)
    assert result["max_frames_lost"] <= 2 * result["interval_frames"] + 4000
