"""Policy-based Go-Explore returns to PointMaze_UMaze's goal where plain PPO, with the same
network and frames, does not (examples/maze_policy_explore.py, seed 0).

Measured with 40,960 frames: Go-Explore's test success 0.64 (its goal cell 0.99) on seed 0,
0.63 (0.93) on seed 2; plain PPO's 0 on both (on seed 0 it never left its start cell). On
seed 1 plain PPO also solves UMaze (docs/policy_explore.rst). With the loss computing the PPO
and SIL rows in one pass of each network (the same terms and gradients to 1e-6, so another
run of the same seed as far as the learning goes): 0.45 (1.00) on seed 0, 0.65 (0.86) on
seed 2, plain PPO 0 on both. The bounds sit below that range: success 0.45-0.65 and goal
cell 0.86-1.00 over those four runs, against plain PPO's 0."""

import json
import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).parents[2] / "examples" / "maze_policy_explore.py"
FRAMES = 40_000


def test_policy_explore_returns_to_the_maze_goal_plain_ppo_does_not(tmp_path):
    out = tmp_path / "run"
    cmd = [sys.executable, str(EXAMPLE), "--env", "PointMaze_UMaze-v3", "--frames", str(FRAMES)]
    cmd += ["--seed", "0", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text())
    goexplore, ppo = summary["goexplore"], summary["ppo"]
    assert summary["test_episodes"] == 100
    assert goexplore["frames"] == ppo["frames"] >= FRAMES  # the same budget
    assert goexplore["success_found"] and goexplore["test_goal"]["key"] == -1  # the maze's goal
    assert goexplore["test_reached_rate"] >= 0.8  # the goal's maze cell, from the true start
    assert goexplore["test_success_rate"] >= 0.3  # the maze's reward
    assert not ppo["success_found"] and ppo["test_success_rate"] <= 0.1
    assert (out / "policy_explore").is_dir()  # the CSV logger's folder
