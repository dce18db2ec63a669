"""The learning runs' fault injection, short: SIGKILL robustify three times, resume."""

from __future__ import annotations

import importlib.util
from pathlib import Path

BENCHMARK = Path(__file__).parents[2] / "benchmarks" / "kill_resume_learning.py"


def _load():
    spec = importlib.util.spec_from_file_location("kill_resume_learning", BENCHMARK)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_every_robustify_kill_resumes_and_loses_at_most_an_interval(tmp_path):
    result = _load().main(["--command", "robustify", "--runs", "3", "--out", str(tmp_path)])
    assert result["resumes_attempted"] == 3
    assert result["resumes_succeeded"] == 3  # the two resumes killed later and the final one
    assert result["final_exit_code"] == 0 and result["final_frames"] > 0
    assert result["duplicate_log_rows"] == 0
    # a kill loses what was trained since the last commit: one interval and the batch in
    # flight (5 envs x 32 steps). The interval's frames are the run's mean rate times the
    # interval, and on a busy machine the rate within one interval is up to about twice
    # that mean (1,600 frames lost against a mean-rate interval of 1,233 beside a 50M
    # exploration run); a checkpoint that stopped coming would lose many intervals
    assert result["max_frames_lost"] <= 2 * result["interval_frames"] + 2 * 160
