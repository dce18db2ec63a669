"""The plain-PPO control of policy-based Go-Explore (`--plain-ppo`): one fixed goal, the game
reward alone, no exploration, SIL or no-progress cut; the run's outputs, resume and test."""

from __future__ import annotations

import json

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.cli import main
from torchrl_goexplore.policy_explore import (
    FixedGoal,
    PolicyExploreConfig,
    make_cells,
    make_goal_env,
    make_policy_networks,
)
from torchrl_goexplore.policy_explore.checkpoint import load_policy_checkpoint
from torchrl_goexplore.policy_explore.goals import PolicyArchive

ENV = "PointMaze_UMaze-v3"
NEW = ["policy-explore", "--env", ENV, "--cells", "maze", "--seed", "0"]
SMALL = ["--num-envs", "4", "--rollout-len", "32", "--hidden", "32", "--quiet"]


def plain_config(**values) -> PolicyExploreConfig:
    return PolicyExploreConfig.for_task(
        "maze", ENV, plain_ppo=True, num_sil_envs=0, num_envs=2, hidden=16, **values
    )


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("plain") / "run"
    main([*NEW, "--frames", "1024", "--plain-ppo", "--out", str(out), *SMALL])
    return out


def test_the_plain_goal_env_fixes_the_goal_and_pays_the_game_reward_only():
    config = plain_config()
    archive = PolicyArchive()
    _, _, gru = make_policy_networks(config)
    env = make_goal_env(config, archive, [gru.make_tensordict_primer()], seed=3)
    check_env_specs(env, seed=0)
    done_goal = make_cells("maze", ENV).one_hot(torch.tensor([DONE_CELL]))[0]
    td = env.reset()
    for _ in range(60):  # past the maze's no-progress limit of 50 actions
        td = env.rand_step(td)
        nxt = td["next"]
        assert (nxt["goal"] == done_goal).all() and (nxt["goal_cell"] == DONE_CELL).all()
        assert not nxt["exploring"].any() and not nxt["return_attempt"].any()
        assert not nxt["sil_mask"].any() and not nxt["truncated"].any()  # no cut
        assert (nxt["entropy_temperature"] == 1).all() and (nxt["goal_reward"] == 0).all()
        assert (nxt["reward"] == 0).all()  # the maze's sparse reward: nothing before the goal
        td = nxt


def test_fixed_goal_refuses_an_encoder_that_encodes_no_goal():
    with pytest.raises(TypeError, match="encoder must encode goals"):
        FixedGoal(object())


def test_plain_ppo_refuses_sil_actors_and_a_goal_of_its_own():
    with pytest.raises(ValueError, match="num_sil_envs must be 0 with plain_ppo"):
        PolicyExploreConfig.for_task("maze", ENV, plain_ppo=True).validate()
    with pytest.raises(ValueError, match="fixed_goal must be None with plain_ppo"):
        make_goal_env(plain_config(), PolicyArchive(), [], fixed_goal=3)
    with pytest.raises(ValueError, match="role must be 'explore' with plain_ppo"):
        make_goal_env(plain_config(), PolicyArchive(), [], num_sil_envs=1)


def test_a_plain_run_trains_every_step_and_writes_the_outputs(run):
    summary = json.loads((run / "summary.json").read_text())
    assert summary["frames"] == 1024 and summary["ppo_steps"] == 1024  # every step trains
    assert summary["sil_steps"] == 0 and summary["return_attempts"] == 0
    assert summary["cells"] >= 1 and summary["success"] in (True, False)
    assert "success_found_at" in summary
    config = summary["config"]
    assert config["plain_ppo"] and config["num_sil_envs"] == 0 and config["ppo"]["sil_coef"] == 0
    for name in ("policy_archive.npz", "progress.png", "cells.png", "checkpoint.pt"):
        assert (run / name).is_file(), name
    assert load_policy_checkpoint(run)["config"]["plain_ppo"]


def test_resume_keeps_plain_ppo_and_refuses_to_change_it(run):
    main(["policy-explore", "--resume", str(run), "--frames", "1536", "--quiet"])
    summary = json.loads((run / "summary.json").read_text())
    assert summary["frames"] == 1536 and summary["config"]["plain_ppo"]
    with pytest.raises(SystemExit, match="leave out --plain-ppo"):
        main(["policy-explore", "--resume", str(run), "--frames", "2048", "--plain-ppo"])


def test_evaluate_plays_the_plain_policy_from_the_start_to_the_episode_end(run, tmp_path):
    out = tmp_path / "eval"
    args = ["evaluate", "--checkpoint", str(run), "--goal", "best", "--episodes", "4"]
    main([*args, "--num-envs", "2", "--max-steps", "40", "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plain_ppo"] and summary["episodes"] == 4
    assert summary["goal_cell"]["key"] == DONE_CELL and summary["goal_cell"]["terminal"]
    assert summary["reached_rate"] == summary["success_rate"]  # its goal: the success
    assert summary["mean_length"] == 40  # never cut at a goal cell: played to max_steps


@pytest.mark.parametrize(
    "option", [["--no-trajectory"], ["--final-reward", "2"], ["--random-explore-prob", "0.1"],
               ["--sil-envs", "2"]],
)  # fmt: skip
def test_goal_options_are_refused_with_plain_ppo(option, tmp_path):
    with pytest.raises(SystemExit, match=f"--plain-ppo trains without .*leave out {option[0]}"):
        main([*NEW, "--frames", "128", "--plain-ppo", "--out", str(tmp_path / "x"), *option])
