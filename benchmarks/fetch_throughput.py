"""Fetch exploration throughput: GoExploreCollector against the raw gymnasium env.

The raw side steps ``gym.make("FetchPickAndPlace-v4")`` in a plain Python loop, resetting
at the end of each episode, twice: with uniform random actions (``action_space.sample()``)
and with the exploration policy's actions (``tanh`` of a Gaussian of std 2, held with
probability 0.9, as the collector draws them). The second is the same physical work: held,
saturated actions push the arm into its limits and the table, and MuJoCo steps them more
slowly. The collector explores with the CLI's Fetch settings
(:class:`~torchrl_goexplore.envs.FetchExploreEnvFactory`, 8 cm
:class:`~torchrl_goexplore.cells.FetchCells`, 16 cells of 30 steps an iteration),
restoring, snapshotting and updating its archive. The three alternate ``--repeats`` times
in one process and the medians are compared. Prints one JSON line.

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


def exploration_actions(steps: int, seed: int, dim: int = 4) -> list[np.ndarray]:
    """Actions as the repeated-random continuous policy draws them (std 2, repeat 0.9)."""
    rng = np.random.default_rng(seed)
    action = np.tanh(rng.normal(size=dim) * 2.0).astype(np.float32)
    actions = []
    for _ in range(steps):
        if rng.random() >= 0.9:
            action = np.tanh(rng.normal(size=dim) * 2.0).astype(np.float32)
        actions.append(action)
    return actions


def raw_steps_per_second(env_id: str, steps: int, seed: int, uniform: bool = True) -> float:
    import gymnasium_robotics

    gym.register_envs(gymnasium_robotics)
    env = gym.make(env_id)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    if uniform:
        actions = [env.action_space.sample() for _ in range(steps)]
    else:
        actions = exploration_actions(steps, seed)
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
    uniform, same, explored, cells = [], [], [], []
    for _ in range(args.repeats):
        uniform.append(raw_steps_per_second(args.env, args.steps, args.seed, uniform=True))
        same.append(raw_steps_per_second(args.env, args.steps, args.seed, uniform=False))
        rate, n = collector_steps_per_second(args.env, args.steps, args.seed)
        explored.append(rate)
        cells.append(n)
    medians = {k: float(np.median(v)) for k, v in (("u", uniform), ("s", same), ("c", explored))}
    print(
        json.dumps(
            {
                "env": args.env,
                "steps": args.steps,
                "repeats": args.repeats,
                "raw_uniform_steps_per_second": [round(x, 1) for x in uniform],
                "raw_exploration_actions_steps_per_second": [round(x, 1) for x in same],
                "collector_steps_per_second": [round(x, 1) for x in explored],
                "collector_cells": cells,
                "raw_uniform_median": round(medians["u"], 1),
                "raw_exploration_actions_median": round(medians["s"], 1),
                "collector_median": round(medians["c"], 1),
                "ratio_to_raw_uniform": round(medians["c"] / medians["u"], 3),
                "ratio_to_raw_exploration_actions": round(medians["c"] / medians["s"], 3),
            }
        )
    )


if __name__ == "__main__":
    main()
