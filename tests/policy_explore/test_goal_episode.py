"""GoalSelector, ExplorationMode and ExecutedAction on a teleporting toy env."""

from __future__ import annotations

import functools
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import Compose, GymWrapper, SerialEnv, TransformedEnv
from torchrl.envs.utils import check_env_specs

from torchrl_goexplore.envs import ExecutedAction, StochasticActions
from torchrl_goexplore.envs.batched import BatchedGymEnv
from torchrl_goexplore.envs.toy import CorridorCells
from torchrl_goexplore.policy_explore import ExplorationMode, GoalSelector
from torchrl_goexplore.policy_explore.goals import FieldOneHot, GoalRewardTransform, PolicyArchive

N = 16


class _Teleport(gym.Env):
    """The action is the next cell: a test walks any sequence of cells."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self) -> None:
        self.observation_space = gym.spaces.Box(0.0, 1.0, (N,), np.float32)
        self.action_space = gym.spaces.Discrete(N)

    def _obs(self, cell: int) -> np.ndarray:
        obs = np.zeros(N, dtype=np.float32)
        obs[cell] = 1.0
        return obs

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._obs(0), {}

    def step(self, action):
        return self._obs(int(action)), 0.0, False, False, {}


def _line(keys: np.ndarray) -> np.ndarray:
    keys = np.asarray(keys)
    left = np.where(keys > 0, keys - 1, -2)
    right = np.where(keys < N - 1, keys + 1, -2)
    return np.stack([left, right, keys * 0 - 2, keys * 0 - 2], 1)


def _archive(cells_walked: list[int]) -> PolicyArchive:
    """An archive that saw one episode walk ``0 -> cells_walked``."""
    archive = PolicyArchive()
    cells = [0, *cells_walked[:-1]]
    t = len(cells)
    flag = lambda v: torch.tensor([v]).unsqueeze(-1)  # noqa: E731
    archive.update_from_batch(
        TensorDict(
            {
                "cell": torch.tensor([cells]),
                "next": {
                    "cell": torch.tensor([cells_walked]),
                    "reward": flag([0.0] * t).float(),
                    "done": flag([False] * t),
                    "terminated": flag([False] * t),
                },
            },
            [1, t],
        )
    )
    return archive


def _env(archive, *, random_prob=0.0, follow=True, fixed_goal=None, sticky=0.0, seed=0):
    cells = CorridorCells()
    goals = GoalRewardTransform(cells, FieldOneHot(cells, {"position": N}), known_cells=archive)
    selector = GoalSelector(goals, archive, follow_trajectory=follow, fixed_goal=fixed_goal)
    mode = ExplorationMode(goals, _line, archive, random_prob=random_prob, seed=seed)
    transforms = [ExecutedAction(), StochasticActions(sticky, seed=seed), selector, goals, mode]
    env = TransformedEnv(
        GymWrapper(_Teleport(), categorical_action_encoding=True), Compose(*transforms)
    )
    return env, goals, mode


def _step(env, td, action):
    td["action"] = torch.tensor(action)
    return env.step(td)["next"]


def test_specs_hold():
    env, _, _ = _env(_archive([1, 2, 3]), random_prob=0.5)
    check_env_specs(env, seed=0)


def test_selector_draws_archive_cells_and_follows_their_trajectory():
    archive = _archive([1, 2, 3, 4])
    env, goals, _ = _env(archive)
    drawn = {int(env.reset()["final_goal"]) for _ in range(60)}
    assert drawn <= {0, 1, 2, 3, 4} and len(drawn) >= 3
    env, goals, _ = _env(archive, fixed_goal=4)
    td = env.reset()
    assert int(td["final_goal"]) == 4 and bool(td["return_attempt"])
    assert int(td["goal_cell"]) == 1  # the first sub-goal of 0 -> 1 -> 2 -> 3 -> 4
    rewards = []
    for c in (1, 2, 3, 4):
        td = _step(env, td, c)
        rewards.append(float(td["goal_reward"]))
    assert rewards == [1.0, 1.0, 1.0, 3.0] and bool(td["exploring"])


def test_without_trajectory_only_the_final_goal_pays():
    env, _, _ = _env(_archive([1, 2, 3, 4]), follow=False, fixed_goal=4)
    td = env.reset()
    assert int(td["goal_cell"]) == 4
    rewards = []
    for c in (1, 2, 3, 4):
        td = _step(env, td, c)
        rewards.append(float(td["goal_reward"]))
    assert rewards == [0.0, 0.0, 0.0, 3.0]


def test_empty_archive_explores_from_the_start():
    env, _, _ = _env(PolicyArchive())
    td = env.reset()
    assert bool(td["exploring"]) and not bool(td["return_attempt"])
    assert int(td["final_goal"]) == 0


def test_random_mode_replaces_actions_with_held_random_ones():
    archive = _archive([1, 2])
    env, _, mode = _env(archive, random_prob=1.0, fixed_goal=2)
    td = env.reset()
    td = _step(env, td, 1)
    td = _step(env, td, 2)  # the final goal: the mode is drawn
    assert bool(td["random_explore"]) and mode.modes[0] == 1
    executed = []
    for _ in range(200):
        td = _step(env, td, 5)  # the policy asks for cell 5; random actions go elsewhere
        executed.append(int(td["executed_action"]))
    assert len(set(executed)) > 3  # uniform over the 16 actions, held a while
    runs = 1 + sum(a != b for a, b in zip(executed, executed[1:]))
    assert runs < 100  # held Geom(1/20) steps: far fewer changes than steps


def test_policy_mode_sets_exploration_goals_and_pays_on_reaching_them():
    archive = _archive([1, 2])
    env, goals, mode = _env(archive, random_prob=0.0, fixed_goal=2)
    td = env.reset()
    td = _step(env, td, 1)
    td = _step(env, td, 2)
    assert not bool(td["random_explore"]) and mode.modes[0] == 0
    paid = 0
    for _ in range(50):
        goal = int(td["goal_cell"])
        assert goal == mode.explore_goals[0].goal
        assert torch.equal(td["goal"], goals.encoder.one_hot(torch.tensor([goal]))[0])
        td = _step(env, td, goal)  # teleport onto the exploration goal
        assert float(td["goal_reward"]) == 3.0
        assert float(td["reward"]) == 3.0
        paid += 1
        assert int(td["executed_action"]) == goal  # the policy's own action
    assert paid == 50


def test_executed_action_records_sticky_actions():
    env, _, _ = _env(_archive([1, 2]), random_prob=0.0, fixed_goal=2, sticky=1.0)
    td = env.reset()
    td = _step(env, td, 1)
    td = _step(env, td, 2)  # sticky_prob 1: action 1 again
    assert int(td["executed_action"]) == 1
    assert int(CorridorCells().cells(td["observation"])) == 1


def test_best_cell_skips_the_end_of_episode_cell():
    with pytest.raises(ValueError, match="no cell"):
        PolicyArchive().best_cell()
    assert _archive([1, 2, 3]).best_cell() == 3  # all score 0: the furthest


def test_bad_parameters_are_named():
    cells = CorridorCells()
    goals = GoalRewardTransform(cells, FieldOneHot(cells, {"position": N}))
    with pytest.raises(ValueError, match="random_prob"):
        ExplorationMode(goals, _line, PolicyArchive(), random_prob=2.0)
    with pytest.raises(ValueError, match="hold_mean"):
        ExplorationMode(goals, _line, PolicyArchive(), hold_mean=0.5)
    with pytest.raises(ValueError, match="random_prob"):
        ExplorationMode(goals, _line, PolicyArchive(), random_prob=[0.5, 1.5])
    with pytest.raises(TypeError, match="goals"):
        GoalSelector(object(), PolicyArchive())  # type: ignore[arg-type]


def test_a_setting_per_env_must_give_one_value_per_env():
    archive = _archive([1, 2])
    transforms = _episode_transforms(archive, [0.5, 0.5], 0.0, [0, 1, 2])
    env = TransformedEnv(BatchedGymEnv(_Teleport, 3), Compose(*transforms))
    with pytest.raises(ValueError, match="random_prob gives 2 values for 3 envs"):
        env.reset()


def _episode_transforms(archive, random_prob, sticky, seed):
    """The goal transforms of one env (scalars) or of a batch (one value per env)."""
    cells = CorridorCells()
    goals = GoalRewardTransform(
        cells,
        FieldOneHot(cells, {"position": N}),
        known_cells=archive,
        return_patience=3,
        explore_patience=4,
    )
    seeds = np.asarray(seed)
    selector = GoalSelector(goals, archive, seed=(seeds + 1).tolist())
    mode = ExplorationMode(goals, _line, archive, random_prob=random_prob, seed=seed, horizon=3)
    return [ExecutedAction(), StochasticActions(sticky, seed=seed), selector, goals, mode]


def test_a_batch_steps_as_lone_envs_with_the_same_seeds():
    # env i of the batch draws from its own generators, so the batch's outputs are those
    # of a SerialEnv of lone envs, partial resets (the no-progress end) included
    archive = _archive([1, 2, 3, 4, 3, 5])
    probs, stickies, seeds = [0.0, 1.0, 0.5], [0.25, 0.0, 0.5], [3, 8, 21]

    def lone(i):
        transforms = _episode_transforms(archive, probs[i], stickies[i], seeds[i])
        return TransformedEnv(
            GymWrapper(_Teleport(), categorical_action_encoding=True), Compose(*transforms)
        )

    def batch():
        transforms = _episode_transforms(archive, probs, stickies, seeds)
        return TransformedEnv(BatchedGymEnv(_Teleport, 3), Compose(*transforms))

    check_env_specs(batch(), seed=0)
    serial = SerialEnv(3, [functools.partial(lone, i) for i in range(3)])
    batched = batch()
    keys = ["goal_cell", "goal", "reward", "done", "truncated", "exploring", "random_explore"]
    keys += ["entropy_temperature", "executed_action", "final_goal", "return_attempt"]
    gen = torch.Generator().manual_seed(0)
    tds = [serial.reset(), batched.reset()]
    resets = 0
    for _ in range(60):
        action = torch.randint(N, (3,), generator=gen)
        steps = []
        for k, env in enumerate((serial, batched)):
            tds[k]["action"] = action.clone()
            step, tds[k] = env.step_and_maybe_reset(tds[k])
            steps.append(step)
        for key in keys:
            torch.testing.assert_close(steps[1]["next", key], steps[0]["next", key])
        assert set(tds[1].keys()) == set(tds[0].keys())
        for key in tds[0].keys():
            torch.testing.assert_close(tds[1][key], tds[0][key])
        resets += int(steps[0]["next", "done"].sum())
    assert resets >= 3  # partial resets happened
    serial.close()


def test_the_end_of_episode_cell_is_a_goal_only_with_a_terminal_goal():
    from torchrl_goexplore.cells import DONE_CELL
    from torchrl_goexplore.policy_explore.transforms import goal_trajectory

    archive = PolicyArchive()
    flag = lambda x: torch.tensor([x]).unsqueeze(-1)  # noqa: E731
    archive.update_from_batch(
        TensorDict(
            {
                "cell": torch.tensor([[0, 1]]),
                "next": {
                    "cell": torch.tensor([[1, 2]]),
                    "reward": flag([0.0, 1.0]),
                    "done": flag([False, True]),
                    "terminated": flag([False, True]),
                },
            },
            batch_size=[1, 2],
        )  # fmt: skip
    )
    assert DONE_CELL in archive
    with pytest.raises(ValueError, match="terminal_goal"):
        goal_trajectory(archive, DONE_CELL)
    trajectory = goal_trajectory(archive, DONE_CELL, terminal_goal=2)
    assert trajectory.cells.tolist() == [0, 1, 2]  # ends in the terminal state's cell
    assert goal_trajectory(archive, DONE_CELL, False, 2).cells.tolist() == [2]
