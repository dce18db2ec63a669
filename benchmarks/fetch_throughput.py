"""Fetch exploration throughput: GoExploreCollector against the raw gymnasium env.

The raw side steps ``gym.make("FetchPickAndPlace-v4")`` with random actions, resetting at
the end of each episode, in a plain Python loop; the collector explores with the CLI's Fetch
settings (:class:`~torchrl_goexplore.envs.FetchExploreEnvFactory`, 8 cm
:class:`~torchrl_goexplore.cells.FetchCells`, 16 cells of 30 steps an iteration), restoring,
snapshotting and updating its archive. The two alternate ``--repeats`` times in one process
and the medians are compared. Prints one JSON line.

    python benchmarks/fetch_throughput.py --steps 20000 --repeats 3
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

from torchrl_goexplore.cells import FetchCells
from torchrl_goexplore.collectors import GoExploreCollector
from torchrl_goexplore.envs import FetchExploreEnvFactory


def raw_steps_per_second(env_id: str, steps: int, seed: int) -> float:
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)]
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    seconds = time.perf_counter() - start
    env.close()
    return steps / seconds


def collector_steps_per_second(env_id: str, steps: int, seed: int) -> tuple[float, int]:
    collector = GoExploreCollector(
        FetchExploreEnvFactory(env_id, seed=seed),
        cell_repr=FetchCells(grid=0.08),
        frames_per_batch=16 * 30,
        steps=30,
        frames_per_step=1,
        total_frames=steps,
        record_finished_min_score=1.0,
        seed=seed,
    )
    start = time.perf_counter()
    for _ in collector:
        pass
    seconds = time.perf_counter() - start
    cells = len(collector.archive)
    collector.close()
    return collector.env_steps / seconds, cells


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="FetchPickAndPlace-v4")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    raw, explored, cells = [], [], []
    for _ in range(args.repeats):
        raw.append(raw_steps_per_second(args.env, args.steps, args.seed))
        rate, n = collector_steps_per_second(args.env, args.steps, args.seed)
        explored.append(rate)
        cells.append(n)
    raw_median, explored_median = float(np.median(raw)), float(np.median(explored))
    print(
        json.dumps(
            {
                "env": args.env,
                "steps": args.steps,
                "repeats": args.repeats,
                "raw_steps_per_second": [round(x, 1) for x in raw],
                "collector_steps_per_second": [round(x, 1) for x in explored],
                "collector_cells": cells,
                "raw_median": round(raw_median, 1),
                "collector_median": round(explored_median, 1),
                "ratio": round(explored_median / raw_median, 3),
            }
        )
    )


if __name__ == "__main__":
    main()
