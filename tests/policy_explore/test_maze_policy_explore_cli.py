"""`goexplore policy-explore` on PointMaze_UMaze: a small run writes the same outputs as on
Atari, resumes, and `evaluate --goal best` returns toward the maze's goal."""

from __future__ import annotations

import json

import numpy as np
import pytest

from torchrl_goexplore.cli import main
from torchrl_goexplore.policy_explore.checkpoint import load_policy_checkpoint

NEW = ["policy-explore", "--env", "PointMaze_UMaze-v3", "--cells", "maze", "--seed", "0"]
SMALL = ["--num-envs", "4", "--rollout-len", "32", "--hidden", "32", "--quiet"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("pe-maze") / "run"
    main([*NEW, "--frames", "1536", "--out", str(out), *SMALL])
    return out


def test_a_maze_run_writes_summary_archive_plots_and_checkpoint(run):
    summary = json.loads((run / "summary.json").read_text())
    assert summary["frames"] == 1536  # 12 batches of 4 envs x 32 steps, one frame a step
    assert summary["cells"] >= 2 and "rooms" not in summary
    for key in ("success", "goal_cell_found", "success_found_at", "return_success"):
        assert key in summary, key
    config = summary["config"]
    assert config["hidden"] == 32 and config["explore_patience"] == 100  # the maze's defaults
    for name in ("policy_archive.npz", "progress.png", "cells.png"):
        assert (run / name).is_file(), name
    assert (run / "policy_explore" / "scalars" / "success.csv").is_file()
    state = load_policy_checkpoint(run)
    assert state["counters"]["frames"] == 1536


def test_resume_continues_the_maze_run(run):
    before = json.loads((run / "summary.json").read_text())
    main(["policy-explore", "--resume", str(run), "--frames", "2048", "--quiet"])
    after = json.loads((run / "summary.json").read_text())
    assert after["frames"] == 2048 and after["iterations"] == before["iterations"] + 4
    assert after["cells"] >= before["cells"]


def test_evaluate_returns_toward_the_goal(run, tmp_path):
    out = tmp_path / "eval"
    args = ["evaluate", "--checkpoint", str(run), "--goal", "best", "--episodes", "4"]
    main([*args, "--num-envs", "2", "--max-steps", "100", "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 4 and len(summary["reached"]) == 4
    assert 0.0 <= summary["success_rate"] <= 1.0 and len(summary["success_ci95"]) == 2
    goal = summary["goal_cell"]
    if json.loads((run / "summary.json").read_text())["success"]:
        # a success scores best: the goal is the end-of-episode cell, at the goal's maze cell
        assert goal["key"] == -1 and goal["terminal"] and (goal["row"], goal["col"]) == (1, 1)
        # a success reached the terminal goal, whichever cell it came from
        won = [s >= summary["success_score"] for s in summary["scores"]]
        assert all(r for r, w in zip(summary["reached"], won) if w)
        assert summary["reached_rate"] >= summary["goal_cell_entered_rate"]
    else:
        assert goal["key"] >= 0 and {"row", "col"} <= set(goal)
    assert max(summary["mean_length"], 1) <= 100
    assert 0.0 <= summary["saturated_actions"] <= 1.0  # continuous actions: reported


def test_evaluation_repeats_with_its_seed(run):
    import torch

    from torchrl_goexplore.policy_explore.evaluate import evaluate_return

    state = torch.get_rng_state()
    first = evaluate_return(run, episodes=4, num_envs=2, max_steps=60, seed=3)
    assert torch.equal(torch.get_rng_state(), state)
    torch.rand(10)  # the global generator moved on
    again = evaluate_return(run, episodes=4, num_envs=2, max_steps=60, seed=3)
    for key in ("scores", "reached", "mean_length", "saturated_actions"):
        assert first[key] == again[key], key


def test_a_success_from_beside_the_goal_cell_reaches_the_terminal_goal():
    from torchrl_goexplore.policy_explore.evaluate import reached_terminal_goal

    entered = [True, True, False, False]
    scores = [1.0, 0.0, 1.0, 0.0]  # the third succeeded without entering the goal's cell
    assert reached_terminal_goal(entered, scores, 1.0) == [True, True, True, False]
    with pytest.raises(ValueError):
        reached_terminal_goal(entered, scores[:3], 1.0)


def test_saturation_counts_the_policys_actions_at_the_bounds():
    import torch
    from tensordict import TensorDict
    from torchrl.data import Bounded

    from torchrl_goexplore.policy_explore.evaluate import _Saturation

    class Env:
        full_action_spec = {"action": Bounded(-1.0, 1.0, shape=(3, 2))}

    saturation = _Saturation(Env())
    td = TensorDict(
        {
            "action": torch.tensor([[0.995, 0.0], [-1.0, -0.999], [1.0, 1.0]]),
            "random_explore": torch.tensor([[False], [False], [True]]),
        },
        batch_size=[3],
    )
    saturation.add(td, np.array([True, True, True]))
    assert saturation.share == 3 / 4  # the random row is left out; 0.995 is within 0.02
    saturation.add(td, np.array([False, True, False]))
    assert saturation.share == 5 / 6


def test_atari_settings_are_refused_on_a_maze(tmp_path):
    with pytest.raises(SystemExit, match="--widths applies to Atari tasks only"):
        main([*NEW, "--frames", "128", "--out", str(tmp_path / "x"), *SMALL, "--widths", "2,2,2"])
    with pytest.raises(SystemExit, match="--cells 'maze' do not fit env_id 'ALE/Pong-v5'"):
        main(["policy-explore", "--env", "ALE/Pong-v5", "--cells", "maze", "--frames", "128",
              "--out", str(tmp_path / "y")])  # fmt: skip


def test_plot_compares_policy_based_runs(run, tmp_path, capsys):
    import shutil

    other = tmp_path / "copy"
    shutil.copytree(run, other)
    out = tmp_path / "seeds.png"
    main(["plot", str(run), str(other), "--out", str(out)])
    assert out.is_file() and out.stat().st_size > 0
    assert "(2 runs)" in capsys.readouterr().out
