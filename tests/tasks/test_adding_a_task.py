"""A task defined in this file alone runs through explore, demos and robustify.

This is the worked example of the docs' "Adding a task" page: one ``Task`` subclass with a
name, nothing registered anywhere else.
"""

from __future__ import annotations

import functools
import json
from typing import Any, ClassVar

import gymnasium as gym
import pytest
from torch import nn
from torchrl.envs import Transform

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cli import main
from torchrl_goexplore.data.extract import ArchiveTrajectory, extract_atari_demo
from torchrl_goexplore.envs.toy import CodeCorridorEnv, CorridorCells
from torchrl_goexplore.modules.policies import make_mlp_actor_critic
from torchrl_goexplore.tasks import Task, TaskError, get_task, task_names


class ShortCorridorTask(Task):
    """A 5-step corridor with 3 actions: exploration with restore, its best episode as the
    demonstration, robustification with a small MLP."""

    name: ClassVar[str] = "short-corridor"
    description: ClassVar[str] = "a 5-step code corridor with 3 actions"
    systems: ClassVar[tuple[str, ...]] = ("explore", "robustify")
    cells_per_iteration: ClassVar[int] = 8
    steps: ClassVar[int] = 10
    demo_gamma: ClassVar[float] = 0.99
    snapshot_every: ClassVar[int] = 1

    def check_env(self, env_id: str) -> None:
        if env_id != "short-corridor":
            raise TaskError(f"--cells {self.name} needs --env short-corridor, got {env_id}")

    def explore_env(self, config: dict[str, Any]) -> functools.partial:
        return functools.partial(CodeCorridorEnv, length=5, num_actions=3)

    def explore_cells(self, config: dict[str, Any]) -> CorridorCells:
        return CorridorCells()

    def extract_demos(self, archive: Archive, count: int, source: str) -> list[ArchiveTrajectory]:
        return [extract_atari_demo(archive, source=source)]

    def robustify_env(self, settings: Any, evaluation: bool = False) -> gym.Env:
        return CodeCorridorEnv(length=5, num_actions=3)

    def robustify_defaults(self) -> dict[str, Any]:
        return dict(
            gamma=0.99, lag_window=10, extra_coef=3.0, spread=3, sticky_prob=0.25,
            noise_std=0.0, noop_max=0, reward_c=None, success_score=1.0,
        )  # fmt: skip

    def robustify_networks(self, settings: Any) -> tuple[nn.Module, nn.Module, list[Transform]]:
        actor, critic = make_mlp_actor_critic(6, 3, settings.hidden or 16)
        return actor, critic, []


def test_the_task_is_known_by_its_name():
    assert "short-corridor" in task_names()
    assert isinstance(get_task("short-corridor"), ShortCorridorTask)


def test_a_name_used_twice_is_refused():
    class Twin(Task):
        name: ClassVar[str] = "short-corridor"

    try:
        with pytest.raises(TaskError, match="used by both"):
            get_task("short-corridor")
    finally:
        Twin.name = ""  # the class lives on until collected: unname it


def test_explore_demos_and_robustify_run_on_the_task(tmp_path):
    run, demos, rob = tmp_path / "explore", tmp_path / "demos", tmp_path / "rob"
    explore = ["explore", "--env", "short-corridor", "--cells", "short-corridor"]
    assert main([*explore, "--frames", "3000", "--out", str(run), "--stop-score", "1"]) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["max_score"] == 1.0  # the end of the corridor was found
    assert main(["demos", "--archive", str(run), "--out", str(demos)]) == 0
    report = json.loads((demos / "report.json").read_text())
    assert report["demos"][0]["score"] == 1.0 and report["demos"][0]["length"] >= 5
    argv = ["robustify", "--demos", str(demos), "--out", str(rob), "--frames", "96"]
    assert main([*argv, "--num-envs", "2", "--sil-envs", "1", "--rollout-len", "16"]) == 0
    trained = json.loads((rob / "summary.json").read_text())
    assert trained["task"]["task"] == "short-corridor" and trained["frames"] == 96
