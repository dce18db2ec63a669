"""Policy-based Go-Explore without restore on the corridor (issue 12's CI target)."""

import json
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).parents[2] / "examples" / "corridor_policy_explore.py"


def test_policy_explore_finds_and_returns_to_the_far_end_plain_ppo_never_reaches_it(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, str(EXAMPLE), "--length", "14", "--frames", "150000"]
    cmd += ["--seed", "0", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    goexplore, ppo = summary["goexplore"], summary["ppo"]
    assert goexplore["frames"] == ppo["frames"] >= 150_000  # the same budget
    assert goexplore["far_end_found"] and goexplore["cells"] == 14  # positions 0..13
    assert goexplore["test_goal"] == -1  # the far end (terminal: the end-of-episode cell)
    assert goexplore["reached_rate"] >= 0.9  # 100 test episodes from the start
    assert ppo["far_end_found_at_frame"] is None and ppo["reached_rate"] == 0.0
    assert (out / "policy_explore").is_dir()  # the CSV logger's folder
