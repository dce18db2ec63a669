"""The robot exploration benchmark's replayed steps: the recorded steps come back in turn,
as fresh arrays, and the collector explores on them."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

BENCHMARK = Path(__file__).parents[2] / "benchmarks" / "robot_explore_throughput.py"
UMAZE = "PointMaze_UMaze-v3"


def _benchmark():
    spec = importlib.util.spec_from_file_location("robot_explore_throughput", BENCHMARK)
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("robot_explore_throughput", module)
    spec.loader.exec_module(module)
    return module


def test_replayed_steps_return_the_recording_in_turn_as_fresh_arrays():
    bench = _benchmark()
    config = bench.task_config(UMAZE, "maze", 0)
    factory = bench.run_task(config).explore_env(config)
    recorded = bench.record_steps(factory, 5, seed=0)
    env = bench.ReplayedSteps(factory(), recorded)
    env.reset(seed=0)
    for i in [*range(5), 0]:  # the sixth step is the first again
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        want = recorded[i][0]
        assert all(np.array_equal(obs[k], want[k]) and obs[k] is not want[k] for k in want)
        assert (reward, terminated, truncated) == recorded[i][1:4]
    env.close()


def test_the_collector_explores_replayed_steps():
    bench = _benchmark()
    config = bench.task_config(UMAZE, "maze", 0)
    factory = bench.run_task(config).explore_env(config)
    recorded = bench.record_steps(factory, 2000, seed=0)
    rate, cells, _ = bench.collector_steps_per_second(config, 2000, 0, recorded)
    assert rate > 0 and cells >= 2  # the recorded positions cross maze cells
