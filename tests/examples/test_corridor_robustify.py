"""The script-shaped robustification example, run on the corridor."""

import json
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).parents[2] / "examples" / "corridor_robustify.py"


def test_corridor_script_explores_then_moves_the_start_back(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, str(EXAMPLE), "--length", "12", "--frames", "12000", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["frames"] >= 12000 and summary["explore_steps"] > 0
    # the curriculum hook moved the start point back from the demonstration's end
    assert summary["start_points"][0] < summary["demo_length"] - 1
    assert summary["episodes"] == 100 and 0.0 <= summary["success_rate"] <= 1.0
    assert (out / "robustify").is_dir()  # the CSV logger's folder
