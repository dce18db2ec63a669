"""Policy-based Go-Explore on FetchPickAndPlace: the goal env's specs and inputs, the
terminal goal, SIL replays of a stored trajectory that moves the object, and the command
line's run, resume and `evaluate --goal best`."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs.utils import check_env_specs

from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.cli import main
from torchrl_goexplore.envs.robotics import FetchExploreEnvFactory
from torchrl_goexplore.policy_explore import (
    PolicyExploreConfig,
    archive_settings,
    make_cells,
    make_goal_env,
    make_one_goal_env,
    make_policy_networks,
)
from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig
from torchrl_goexplore.policy_explore.goals import PolicyArchive
from torchrl_goexplore.policy_explore.sil import step_cells
from torchrl_goexplore.tasks import get_task

FETCH = "FetchPickAndPlace-v4"
NEW = ["policy-explore", "--env", FETCH, "--cells", "fetch", "--seed", "0"]
SMALL = ["--num-envs", "2", "--rollout-len", "32", "--hidden", "16", "--quiet"]


def fetch_config(**values) -> PolicyExploreConfig:
    values = {"num_envs": 2, "hidden": 16, "ppo": PolicyExplorePPOConfig(rollout_len=32), **values}
    return PolicyExploreConfig.for_task("fetch", FETCH, **values)


def test_fetch_goal_envs_pass_check_env_specs():
    config = fetch_config()
    archive = PolicyArchive(**archive_settings(config))
    assert archive.action_dim == 4 and archive.frames_per_step == 1
    for role in ("explore", "sil"):
        env = make_one_goal_env(config, archive, role=role)
        check_env_specs(env, seed=0)
        td = env.reset()
        assert td["observation_vector"].shape == (28,)  # observation 25, target 3
        assert td["observation_vector"].dtype == torch.float32
        assert td["goal"].shape == (41,)  # the workspace's one-hot cells
        assert td["demo_action"].shape == td["executed_action"].shape == (4,)
    _, _, gru = make_policy_networks(config)
    env = make_goal_env(config, archive, [gru.make_tensordict_primer()], num_sil_envs=1)
    try:
        check_env_specs(env, seed=0)
    finally:
        env.close()


def test_the_terminal_goal_is_the_object_held_at_the_runs_target():
    task, cells = get_task("fetch"), make_cells("fetch", FETCH)
    for seed in (0, 3):
        config = fetch_config(seed=seed)
        env = FetchExploreEnvFactory(FETCH, seed=seed)()
        target = env.reset()[0]["desired_goal"]
        env.close()
        goal = task.goal_terminal_cell(config)
        assert goal != DONE_CELL and goal == cells.cell_of_goal(target)
        fields = cells.decode(np.int64(goal))
        assert int(fields["at_target"]) == 1 and int(fields["goal_bin"]) == 0
    assert task.goal_success_score() == 1.0


def _pushing_trajectory(steps: int = 60) -> tuple[np.ndarray, list[int]]:
    """Actions that lower the open gripper beside the object and sweep it along y, and the
    cells of the states they reach (the object moves: more than one cell)."""
    env = FetchExploreEnvFactory(FETCH, seed=0)()
    obs, _ = env.reset()
    cells = make_cells("fetch", FETCH)
    cell = lambda o: int(  # noqa: E731
        cells.cells_from(torch.as_tensor(o["observation"])[None],
                         torch.as_tensor(o["desired_goal"])[None])[0]
    )  # fmt: skip
    seen, actions = [cell(obs)], []
    for t in range(steps):
        grip, obj = obs["observation"][:3], obs["observation"][3:6]
        if t < 25:  # above the object's far side in y, then down to its height
            aim = obj + np.array([0.0, 0.06, 0.0 if t >= 12 else 0.08])
        else:  # sweep through it
            aim = obj + np.array([0.0, -0.10, 0.0])
        action = np.zeros(4, dtype=np.float32)
        action[:3] = np.clip((aim - grip) * 10.0, -1, 1)
        action[3] = 1.0
        obs, _, terminated, truncated, _ = env.step(action)
        actions.append(action)
        seen.append(cell(obs))
        if terminated or truncated:
            break
    env.close()
    return np.stack(actions), seen


def test_sil_replays_a_trajectory_that_moves_the_object():
    actions, seen = _pushing_trajectory()
    assert len(set(seen)) > 1  # the sweep pushes the object into new cells
    config = fetch_config()
    archive = PolicyArchive(**archive_settings(config))
    n = len(actions)
    done = torch.zeros(1, n, 1, dtype=torch.bool)
    done[0, -1] = True  # the stored episode ends at its last step (its own time limit)
    archive.update_from_batch(
        TensorDict(
            {
                "cell": torch.tensor([seen[:-1]]),
                "next": {
                    "cell": torch.tensor([seen[1:]]),
                    "executed_action": torch.as_tensor(actions)[None],
                    "reward": torch.zeros(1, n, 1),
                    "done": done,
                    "terminated": torch.zeros(1, n, 1, dtype=torch.bool),
                    "episode_score": torch.zeros(1, n, 1),
                },
            },
            [1, n],
        )
    )
    env = make_one_goal_env(config, archive, seed=5, role="sil")
    cells = make_cells("fetch", FETCH)
    for _ in range(3):
        td = env.reset()
        goal = env.transform[3].final_goals[0]  # the GoalSelector
        stored = archive.actions(goal)
        expected = step_cells(archive.trajectory(goal)).tolist()
        got = [int(cells(td))]
        while True:
            td["action"] = torch.zeros(4)
            td = env.step(td)["next"]
            got.append(int(cells(td)))
            if bool(td["done"]):
                break
        assert len(got) == len(stored) + 1 and got == expected


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("pe-fetch") / "run"
    main([*NEW, "--frames", "768", "--out", str(out), *SMALL])
    return out


def test_a_fetch_run_writes_summary_archive_plots_and_checkpoint(run):
    summary = json.loads((run / "summary.json").read_text())
    assert summary["frames"] == 768  # 12 batches of 2 envs x 32 steps, one frame a step
    assert summary["cells"] >= 1 and "rooms" not in summary and "goal_cell_found" not in summary
    assert summary["success"] in (True, False) and "success_found_at" in summary
    assert summary["config"]["hidden"] == 16 and summary["config"]["explore_patience"] == 100
    for name in ("policy_archive.npz", "progress.png", "cells.png"):
        assert (run / name).is_file(), name


def test_resume_and_evaluate_the_fetch_run(run, tmp_path):
    main(["policy-explore", "--resume", str(run), "--frames", "1024", "--quiet"])
    assert json.loads((run / "summary.json").read_text())["frames"] == 1024
    out = tmp_path / "eval"
    args = ["evaluate", "--checkpoint", str(run), "--goal", "best", "--episodes", "2"]
    main([*args, "--num-envs", "2", "--max-steps", "50", "--out", str(out)])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["episodes"] == 2 and 0.0 <= summary["success_rate"] <= 1.0
    assert {"ox", "oy", "oz", "near"} <= set(summary["goal_cell"])  # the cell, decoded


def test_atari_settings_are_refused_on_fetch(tmp_path):
    with pytest.raises(SystemExit, match="--widths applies to Atari tasks only"):
        main([*NEW, "--frames", "64", "--out", str(tmp_path / "x"), *SMALL, "--widths", "2,2,2"])
