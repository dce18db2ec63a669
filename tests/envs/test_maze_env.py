"""Maze factory: a fixed route, the sparse success reward, errors naming the parameter."""

from __future__ import annotations

import numpy as np
import pytest

from torchrl_goexplore.envs.maze import (
    MAZE_ROUTES,
    FixedRouteWrapper,
    MazeEnvFactory,
    is_maze,
    maze_family,
)

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")


def _cell(env, xy):
    return tuple(int(v) for v in env.unwrapped.maze.cell_xy_to_rowcol(xy))


def test_is_maze_and_family():
    assert is_maze("PointMaze_Large-v3") and is_maze("AntMaze_UMaze-v5")
    assert not is_maze("FetchPickAndPlace-v4")
    assert maze_family("PointMaze_Medium-v3") == "Medium"
    with pytest.raises(ValueError, match="PointMaze or AntMaze"):
        maze_family("ALE/Pong-v5")
    with pytest.raises(ValueError, match="layouts with a route"):
        maze_family("PointMaze_Open-v3")


@pytest.mark.parametrize("env_id", ["PointMaze_Large-v3", "PointMaze_UMaze-v3", "AntMaze_UMaze-v5"])
def test_every_reset_is_the_route(env_id):
    env = MazeEnvFactory(env_id, seed=3)()
    assert isinstance(env, FixedRouteWrapper)
    a, _ = env.reset(seed=0)
    env.step(env.action_space.sample())
    b, _ = env.reset(seed=99)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    start, goal = MAZE_ROUTES[maze_family(env_id)]
    assert _cell(env, a["achieved_goal"]) == start
    assert _cell(env, a["desired_goal"]) == goal
    other, _ = MazeEnvFactory(env_id, seed=4)().reset()
    assert not np.array_equal(a["desired_goal"], other["desired_goal"])


def test_success_reward_and_termination_at_the_goal():
    env = MazeEnvFactory("PointMaze_UMaze-v3", start=(1, 1), goal=(1, 1))()
    obs, info = env.reset()
    env.unwrapped.goal = obs["achieved_goal"].copy()
    _, reward, terminated, truncated, _ = env.step(np.zeros(2))
    assert (reward, terminated, truncated) == (1.0, True, False)
    far = MazeEnvFactory("PointMaze_Large-v3")()
    far.reset()
    assert far.step(np.zeros(2))[1:4] == (0.0, False, False)


@pytest.mark.parametrize("end", [True, False])
def test_an_ant_off_the_floor_ends_the_episode(end):
    import mujoco

    env = MazeEnvFactory("AntMaze_UMaze-v5", end_when_unhealthy=end)()
    env.reset()
    assert not env.step(np.zeros(8))[2]  # standing: healthy
    ant = env.unwrapped.ant_env
    ant.data.qpos[2] = 2.5  # the torso above the 2 m walls, as held torques throw it
    mujoco.mj_forward(ant.model, ant.data)
    _, reward, terminated, truncated, _ = env.step(np.zeros(8))
    assert (reward, terminated, truncated) == (0.0, end, False)


def test_healthy_end_needs_an_ant():
    inner = MazeEnvFactory("PointMaze_UMaze-v3")().env
    with pytest.raises(ValueError, match="end_when_unhealthy needs an AntMaze"):
        FixedRouteWrapper(inner, (3, 1), (1, 1), seed=0, end_when_unhealthy=True)
    point = MazeEnvFactory("PointMaze_UMaze-v3", end_when_unhealthy=True)()  # ignored there
    point.reset()
    assert not point.step(np.zeros(2))[2]


def test_time_limit_defaults_to_the_env():
    assert MazeEnvFactory("PointMaze_Large-v3").time_limit() == 800
    env = MazeEnvFactory("PointMaze_UMaze-v3", max_episode_steps=5)()
    env.reset()
    assert [env.step(np.zeros(2))[3] for _ in range(5)] == [False] * 4 + [True]


def test_start_seed_varies_the_start_not_the_goal():
    env = MazeEnvFactory("PointMaze_Large-v3", seed=0, start_seed=1)()
    fixed, _ = MazeEnvFactory("PointMaze_Large-v3", seed=0)().reset()
    starts = []
    for _ in range(3):
        obs, _ = env.reset()
        np.testing.assert_array_equal(obs["desired_goal"], fixed["desired_goal"])
        np.testing.assert_array_equal(env.unwrapped.goal, fixed["desired_goal"])
        assert _cell(env, obs["achieved_goal"]) == (7, 1)
        starts.append(tuple(obs["achieved_goal"]))
    assert len(set(starts)) == 3


@pytest.mark.parametrize(
    ("route", "match"),
    [(dict(start=(0, 0)), "start .* wall"), (dict(goal=(1, 40)), "goal .* outside")],
)
def test_bad_route_names_the_cell(route, match):
    with pytest.raises(ValueError, match=match):
        MazeEnvFactory("PointMaze_Large-v3", **route)()
