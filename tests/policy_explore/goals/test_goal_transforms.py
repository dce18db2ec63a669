"""GoalRewardTransform: sub-goals, rewards, entropy, mode and the no-progress end."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from tensordict import TensorDict
from torchrl.envs import GymWrapper, TransformedEnv
from torchrl.envs.utils import check_env_specs

from torchrl_goexplore.envs import AtariExploreEnvFactory, BatchedGymEnv
from torchrl_goexplore.envs.toy import CodeCorridorEnv, CorridorCells
from torchrl_goexplore.policy_explore.goals import CellTrajectory, FieldOneHot, GoalRewardTransform
from torchrl_goexplore.tasks.montezuma import MontezumaCells

N = 16


class _Teleport(gym.Env):
    """The action is the next cell: lets a test walk any sequence of cells."""

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(self, rewards: dict[int, float] | None = None) -> None:
        self.observation_space = gym.spaces.Box(0.0, 1.0, (N,), np.float32)
        self.action_space = gym.spaces.Discrete(N)
        self.rewards = rewards or {}

    def _obs(self, cell: int) -> np.ndarray:
        obs = np.zeros(N, dtype=np.float32)
        obs[cell] = 1.0
        return obs

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return self._obs(0), {}

    def step(self, action):
        a = int(action)
        return self._obs(a), float(self.rewards.get(a, 0.0)), False, False, {}


def _env(rewards=None, **kwargs) -> tuple[TransformedEnv, GoalRewardTransform]:
    cells = CorridorCells()
    t = GoalRewardTransform(cells, FieldOneHot(cells, {"position": N}), **kwargs)
    env = TransformedEnv(GymWrapper(_Teleport(rewards), categorical_action_encoding=True), t)
    return env, t


def _walk(env, td, cells):
    """Steps to each cell in turn; returns the states reached (the "next" entries)."""
    out = []
    for c in cells:
        td["action"] = torch.tensor(c)
        td = env.step(td)["next"]
        out.append(td.clone())
    return out


def _line(n):
    return CellTrajectory.from_step_cells(list(range(n)))


# -- specs -------------------------------------------------------------------------------
def test_specs_montezuma_batched():
    cells = MontezumaCells()
    t = GoalRewardTransform(cells)
    base = BatchedGymEnv(AtariExploreEnvFactory("ALE/MontezumaRevenge-v5"), num_envs=2)
    env = TransformedEnv(base, t)
    start = int(cells.cells(base.reset()["observation"])[0])
    t.set_goal_trajectory(0, CellTrajectory.from_step_cells([start, start + 1]))
    t.set_goal_trajectory(1, CellTrajectory.from_step_cells([start + 7]))
    check_env_specs(env)
    td = env.rollout(4)
    assert td["next", "goal"].shape == (2, 4, cells.one_hot_size)
    assert td["goal_cell"][0, 0] == start + 1  # the start is entry 0: goal entry 1
    assert (td["goal_cell"][1] == start + 7).all()
    assert td["next", "entropy_temperature"].shape == (2, 4, 1)
    env.close()


def test_specs_corridor():
    cells = CorridorCells()
    t = GoalRewardTransform(cells, FieldOneHot(cells, {"position": 6}))
    env = TransformedEnv(
        GymWrapper(CodeCorridorEnv(length=5, num_actions=2), categorical_action_encoding=True), t
    )
    t.set_goal_trajectory(0, _line(6))
    check_env_specs(env)
    spec = env.full_reward_spec["reward"]
    assert spec.space.low.item() == -2.0 and spec.space.high.item() == 5.0


# -- sub-goals and rewards ---------------------------------------------------------------
def test_sub_goal_rewards_follow_the_window():
    env, t = _env(window=3)
    t.set_goal_trajectory(0, _line(10))
    td = env.reset()
    assert td["goal_cell"] == 1 and td["entropy_temperature"].item() == 1.0
    assert not td["exploring"]
    steps = _walk(env, td, [3, 7, 4, 0, 6])
    # 3: entry 3 in window 1..3; 7: outside 4..6; 4: the goal; 0: behind; 6: in 5..7
    assert [float(s["reward"]) for s in steps] == [1.0, 0.0, 1.0, 0.0, 1.0]
    assert [float(s["goal_reward"]) for s in steps] == [1.0, 0.0, 1.0, 0.0, 1.0]
    assert [int(s["goal_cell"]) for s in steps] == [4, 4, 5, 5, 7]
    assert steps[-1]["goal"].argmax().item() == 7


def test_final_goal_pays_three_and_switches_to_exploring():
    env, t = _env()
    t.set_goal_trajectory(0, _line(4))
    steps = _walk(env, env.reset(), [1, 3, 2, 3])
    assert [float(s["reward"]) for s in steps] == [1.0, 3.0, 0.0, 0.0]
    assert [bool(s["exploring"]) for s in steps] == [False, True, True, True]
    assert int(steps[-1]["goal_cell"]) == 3  # exploring keeps the final goal
    assert not steps[-1]["done"]


def test_start_on_the_final_goal_explores_at_once():
    env, t = _env()
    t.set_goal_trajectory(0, CellTrajectory.from_step_cells([0]))
    td = env.reset()
    assert td["exploring"] and td["goal_cell"] == 0
    assert float(_walk(env, td, [0])[0]["reward"]) == 0.0


def test_game_reward_is_clipped_then_goal_reward_added():
    env, t = _env(rewards={1: 5.0, 2: -7.0, 5: 1.5})
    t.set_goal_trajectory(0, _line(4))
    steps = _walk(env, env.reset(), [1, 2, 5, 3])
    # 1: 2 + 1; 2: -2 + 1; 5: 1.5 (no goal); 3: final, 0 + 3
    assert [float(s["reward"]) for s in steps] == [3.0, -1.0, 1.5, 3.0]


def test_custom_rewards_and_clip():
    env, t = _env(rewards={1: 5.0}, sub_goal_reward=0.5, final_reward=5.0, reward_clip=(-1, 1))
    t.set_goal_trajectory(0, _line(3))
    steps = _walk(env, env.reset(), [1, 2])
    assert [float(s["reward"]) for s in steps] == [1.5, 5.0]
    assert env.full_reward_spec["reward"].space.high.item() == 6.0


# -- entropy -----------------------------------------------------------------------------
def test_returning_entropy_uses_the_stored_pace():
    env, t = _env()
    # entries 0, 1, 2, 3 spend 3, 2, 4, 0 actions
    t.set_goal_trajectory(0, CellTrajectory.from_step_cells([0, 0, 0, 1, 1, 2, 2, 2, 2, 3]))
    td = env.reset()
    steps = _walk(env, td, [1] + [9] * 105)
    # D: the stored actions from entry 0 to entry 1: 3; t: actions since the sub-goal
    e = [float(s["entropy_temperature"]) for s in steps]
    assert e[0] == 1.0
    assert e[3] == 1.0  # t = 3 = D
    assert e[103] == pytest.approx(2.0)  # t = 103
    assert e[105] == pytest.approx(1 + (0.01 * 102) ** 2)


def test_entropy_before_the_first_sub_goal():
    env, t = _env()
    t.set_goal_trajectory(0, CellTrajectory.from_step_cells([0] * 6 + [1, 2]))
    steps = _walk(env, env.reset(), [9] * 205)
    # only the start reached: D is the stored segment to the first sub-goal, 6 actions
    assert float(steps[205 - 1]["entropy_temperature"]) == pytest.approx(1 + (0.01 * 199) ** 2)


def test_exploring_entropy_counts_steps_since_a_new_cell():
    env, t = _env()
    t.set_goal_trajectory(0, _line(2))
    steps = _walk(env, env.reset(), [1] + [1] * 150 + [7, 1])
    e = [float(s["entropy_temperature"]) for s in steps]
    assert e[0] == 1.0  # the final goal: exploring from here
    assert e[150] == pytest.approx(2.0)  # 150 steps without a new cell, D = 50
    assert e[151] == 1.0  # 7 is new
    assert e[152] == 1.0


# -- no-progress end ---------------------------------------------------------------------
def test_returning_ends_after_segment_plus_patience():
    env, t = _env(return_patience=5)
    # entry 0 spent 3 actions: the segment to the first sub-goal is 3 long
    t.set_goal_trajectory(0, CellTrajectory.from_step_cells([0, 0, 0, 1, 2]))
    steps = _walk(env, env.reset(), [9] * 9)
    done = [bool(s["done"]) for s in steps]
    assert done == [False] * 8 + [True]  # 9 > 3 + 5
    assert steps[-1]["truncated"] and not steps[-1]["terminated"]


def test_sub_goal_restarts_the_patience():
    env, t = _env(return_patience=2)
    t.set_goal_trajectory(0, CellTrajectory.from_step_cells([0, 1, 2, 2, 2, 2, 3]))
    steps = _walk(env, env.reset(), [9, 9, 1, 9, 9, 9, 9, 9, 9, 9])
    # before 1: segment 1 + 2; after 1 (entry 1 spent 1 action to reach 2): 1 + 2
    assert [bool(s["done"]) for s in steps] == [False] * 6 + [True] + [True] * 3
    assert float(steps[7]["reward"]) == 0.0  # nothing is paid after the end


def test_exploring_ends_after_patience_without_new_cells():
    env, t = _env(explore_patience=3, known_cells={5})
    t.set_goal_trajectory(0, _line(2))
    steps = _walk(env, env.reset(), [1, 6, 5, 5, 0, 5])
    # 6 is new; 5 is known (archive); 0 was reached in this episode
    assert [bool(s["done"]) for s in steps] == [False, False, False, False, True, True]
    assert steps[4]["truncated"]


def test_default_patience_is_one_thousand():
    env, t = _env()
    t.set_goal_trajectory(0, CellTrajectory.from_step_cells([0, 1]))  # segment: 1 action
    td = env.reset()
    for _ in range(1001):
        td["action"] = torch.tensor(9)
        td = env.step(td)["next"]
        assert not td["done"]
    td["action"] = torch.tensor(9)
    assert env.step(td)["next", "done"]


# -- batches and resets ------------------------------------------------------------------
def test_batched_env_partial_reset_restarts_one_tracker():
    cells = CorridorCells()
    t = GoalRewardTransform(cells, FieldOneHot(cells, {"position": N}), return_patience=0)
    env = TransformedEnv(BatchedGymEnv(_Teleport, num_envs=2), t)
    t.set_goal_trajectory(0, CellTrajectory.from_step_cells([0, 1, 2]))
    t.set_goal_trajectory(1, _line(6))
    td = env.reset()
    assert td["goal_cell"].tolist() == [1, 1]
    td["action"] = torch.tensor([9, 1])
    td, td_next = env.step_and_maybe_reset(td)
    # env 0: 1 action without the sub-goal (segment 1, patience 0): not yet
    assert td["next", "done"].view(-1).tolist() == [False, False]
    assert td_next["goal_cell"].tolist() == [1, 2]
    td_next["action"] = torch.tensor([9, 2])
    td, td_next = env.step_and_maybe_reset(td_next)
    assert td["next", "done"].view(-1).tolist() == [True, False]
    assert td["next", "goal_reward"].view(-1).tolist() == [0.0, 1.0]
    # env 0 restarted its return; env 1 went on
    assert td_next["goal_cell"].tolist() == [1, 3]
    assert td_next["entropy_temperature"].view(-1).tolist() == [1.0, 1.0]


def test_partial_first_reset_is_an_error():
    cells = CorridorCells()
    t = GoalRewardTransform(cells, FieldOneHot(cells, {"position": N}))
    env = TransformedEnv(BatchedGymEnv(_Teleport, num_envs=2), t)
    t.set_goal_trajectory(0, _line(3))
    t.set_goal_trajectory(1, _line(3))
    td = TensorDict({"_reset": torch.tensor([[True], [False]])}, batch_size=[2])
    with pytest.raises(RuntimeError, match=r"envs \[1\] were never reset"):
        env.reset(td)


def test_new_trajectory_applies_from_the_next_reset():
    env, t = _env()
    t.set_goal_trajectory(0, _line(5))
    td = env.reset()
    t.set_goal_trajectory(0, CellTrajectory.from_step_cells([0, 7, 8]))
    assert int(_walk(env, td, [1])[0]["goal_cell"]) == 2
    assert int(env.reset()["goal_cell"]) == 7


# -- bad input ---------------------------------------------------------------------------
def test_reset_without_trajectory():
    env, _ = _env()
    with pytest.raises(RuntimeError, match="set_goal_trajectory"):
        env.reset()


def test_set_goal_trajectory_checks():
    env, t = _env()
    with pytest.raises(IndexError, match="env_index"):
        t.set_goal_trajectory(1, _line(3))
    with pytest.raises(TypeError, match="CellTrajectory"):
        t.set_goal_trajectory(0, [0, 1, 2])


def test_constructor_checks():
    cells = CorridorCells()
    enc = FieldOneHot(cells, {"position": 4})
    with pytest.raises(TypeError, match="FieldOneHot"):
        GoalRewardTransform(cells)
    with pytest.raises(TypeError, match="CellRepresentation"):
        GoalRewardTransform(object(), enc)
    with pytest.raises(ValueError, match="window"):
        GoalRewardTransform(cells, enc, window=0)
    with pytest.raises(ValueError, match="reward_clip"):
        GoalRewardTransform(cells, enc, reward_clip=(2.0, -2.0))
    with pytest.raises(ValueError, match="explore_patience"):
        GoalRewardTransform(cells, enc, explore_patience=-1)
    with pytest.raises(ValueError, match="distinct"):
        GoalRewardTransform(cells, enc, goal_key="goal")


def test_configurable_keys():
    cells = CorridorCells()
    t = GoalRewardTransform(
        cells,
        FieldOneHot(cells, {"position": N}),
        goal_key="g_cell",
        goal_encoding_key="g",
        entropy_key="temp",
        exploring_key="explore",
        goal_reward_key="r_tau",
    )
    env = TransformedEnv(GymWrapper(_Teleport(), categorical_action_encoding=True), t)
    t.set_goal_trajectory(0, _line(3))
    check_env_specs(env)
    td = env.reset()
    assert {"g_cell", "g", "temp", "explore"} <= set(td.keys())
    assert "goal_cell" not in td.keys()


def test_replaying_the_stored_actions_reaches_the_final_goal():
    # a stored trajectory: the cells of a deterministic Montezuma episode
    cells = MontezumaCells()
    factory = AtariExploreEnvFactory("ALE/MontezumaRevenge-v5")
    game = factory()
    rng = np.random.default_rng(3)
    ram, _ = game.reset(seed=0)
    step_cells, actions = [int(cells.cells(torch.from_numpy(ram)[None])[0])], []
    while len(actions) < 150:
        action = int(rng.integers(game.action_space.n))
        for _ in range(int(rng.integers(1, 8))):
            ram, _, terminated, truncated, _ = game.step(action)
            if terminated or truncated:
                break
            actions.append(action)
            step_cells.append(int(cells.cells(torch.from_numpy(ram)[None])[0]))
        if terminated or truncated:
            break
    traj = CellTrajectory.from_step_cells(step_cells)
    assert len(traj) >= 3

    t = GoalRewardTransform(cells)
    env = TransformedEnv(BatchedGymEnv(factory, num_envs=1, seed=0), t)
    t.set_goal_trajectory(0, traj)
    td = env.reset()
    rewards, goals = [], [int(td["goal_cell"])]
    for action in actions:
        td["action"] = torch.tensor([action])
        td = env.step(td)["next"]
        assert not td["done"].any()
        rewards.append(float(td["goal_reward"]))
        goals.append(int(td["goal_cell"]))
    first_final = step_cells.index(traj.final_cell)
    assert rewards.index(3.0) == first_final - 1 and rewards.count(3.0) == 1
    assert set(rewards[: first_final - 1]) <= {0.0, 1.0} and 1.0 in rewards
    assert set(goals) <= set(traj.cells.tolist())
    env.close()
