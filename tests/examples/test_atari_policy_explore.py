"""The Atari policy-explore example runs top to bottom with a tiny network."""

import json
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).parents[2] / "examples" / "atari_policy_explore.py"


def test_atari_policy_explore_example_runs(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, str(EXAMPLE), "--frames", "1024", "--num-envs", "2"]
    cmd += ["--rollout-len", "16", "--hidden", "8", "--widths", "2,2,2", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] >= 1024 and summary["cells"] >= 2 and summary["rooms"] == 1
    assert (out / "policy_explore" / "scalars" / "cells.csv").is_file()
