"""Robot exploration throughput (Fetch, the mazes): GoExploreCollector against the raw
gymnasium env.

The raw side steps ``gym.make(ENV)`` in a plain Python loop, resetting at the end of each
episode, twice: with uniform random actions (``action_space.sample()``) and with the
exploration policy's actions (``tanh`` of a Gaussian of std 2, held with probability 0.9,
as the collector draws them). The second is the same physical work: held, saturated
actions push Fetch's arm into its limits and the table, and MuJoCo steps them more
slowly. The collector explores with the command line's settings of the task (``--cells``:
its env factory, cells and K x L, e.g. Fetch's
:class:`~torchrl_goexplore.envs.FetchExploreEnvFactory` with 8 cm
:class:`~torchrl_goexplore.tasks.fetch.FetchCells`, 16 cells of 30 steps an iteration),
restoring, snapshotting and updating its archive. The three alternate ``--repeats`` times
in one process and the medians are compared.

Each side's time per step is also split into MuJoCo's integration (the time inside
``mujoco.mj_step``, timed by a thin wrapper around it) and everything else (the env's
Python, observations, and on the collector's side restores, snapshots, cells and the
archive): the first depends on the actions taken, the second is each side's own cost.

``--replayed`` also runs the collector on envs whose ``step`` replays the raw env's own
recorded steps (observations, rewards, ends) instead of simulating (resets and restores
still go to the simulator): the time it takes a step, less a plain loop over the same
replay, is the collector's own cost a step, what no faster simulator removes
(``collector_overhead_us_per_step``; ``ratio_bound`` is the raw env's step over the raw
step plus that overhead, the ratio a collector of that overhead reaches at best). Prints
one JSON line.

    python benchmarks/robot_explore_throughput.py --steps 20000 --repeats 3
    python benchmarks/robot_explore_throughput.py --env PointMaze_Large-v3 --cells maze
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import mujoco
import numpy as np

from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.explore.run import run_task


class PhysicsClock:
    """Seconds spent inside ``mujoco.mj_step`` while installed (gymnasium-robotics and
    gymnasium's MuJoCo envs call it through the module, so the wrapper sees every call)."""

    def __init__(self) -> None:
        self.seconds = 0.0
        self._step = mujoco.mj_step

    def _timed_step(self, *args, **kwargs) -> None:
        start = time.perf_counter()
        self._step(*args, **kwargs)
        self.seconds += time.perf_counter() - start

    def __enter__(self) -> PhysicsClock:
        mujoco.mj_step = self._timed_step
        return self

    def __exit__(self, *exc) -> None:
        mujoco.mj_step = self._step


def split(rate: float, physics_seconds: float, steps: int) -> dict[str, float]:
    """Steps per second and the milliseconds per step inside and outside ``mj_step``."""
    physics_ms = 1e3 * physics_seconds / steps
    return {"rate": rate, "physics_ms": physics_ms, "other_ms": 1e3 / rate - physics_ms}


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
        actions = exploration_actions(steps, seed, env.action_space.shape[0])
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    seconds = time.perf_counter() - start
    env.close()
    return steps / seconds


class ReplayedSteps(gym.Wrapper):
    """Steps that return recorded ``(obs, reward, terminated, truncated, info)`` tuples in
    turn (copies of the observations, as a simulator returns fresh arrays) instead of
    simulating; reset and everything else reach the wrapped env."""

    def __init__(self, env: gym.Env, recorded: list[tuple]) -> None:
        super().__init__(env)
        self.recorded, self.index = recorded, 0

    def step(self, action):
        obs, reward, terminated, truncated, info = self.recorded[self.index]
        self.index = (self.index + 1) % len(self.recorded)
        fresh = {k: v.copy() for k, v in obs.items()} if isinstance(obs, dict) else obs.copy()
        return fresh, reward, terminated, truncated, info


def record_steps(factory, steps: int, seed: int) -> list[tuple]:
    """``steps`` steps of the task's env under the exploration policy's actions."""
    env = factory()
    env.reset(seed=seed)
    recorded = []
    for action in exploration_actions(steps, seed, env.action_space.shape[0]):
        out = env.step(action)
        recorded.append(out)
        if out[2] or out[3]:
            env.reset()
    env.close()
    return recorded


def replay_loop_seconds_per_step(factory, recorded: list[tuple], steps: int) -> float:
    """A plain loop over :class:`ReplayedSteps` (the replay's own cost a step)."""
    env = ReplayedSteps(factory(), recorded)
    env.reset(seed=0)
    action = env.action_space.sample()
    start = time.perf_counter()
    for _ in range(steps):
        env.step(action)
    seconds = time.perf_counter() - start
    env.close()
    return seconds / steps


def collector_steps_per_second(
    config: dict, steps: int, seed: int, recorded: list[tuple] | None = None
) -> tuple[float, int, float]:
    """The collector's env steps a second with the task's settings after its first batch,
    its cells, and the seconds of that first batch (which builds the envs: 80 ms each for
    a PointMaze_Large, whose model is compiled from XML, against 70 us a step); with
    ``recorded``, on envs that replay those steps (:class:`ReplayedSteps`)."""
    task = run_task(config)
    batch = task.cells_per_iteration * task.steps
    factory = task.explore_env(config)
    if recorded is not None:
        base = factory

        def factory():
            return ReplayedSteps(base(), recorded)

    collector = GoExploreCollector(
        factory,
        cell_repr=task.explore_cells(config),
        frames_per_batch=batch,
        steps=task.steps,
        frames_per_step=1,
        total_frames=steps + batch,
        record_finished_min_score=1.0,
        seed=seed,
    )
    start = time.perf_counter()
    batches = iter(collector)
    next(batches)
    first, first_steps = time.perf_counter() - start, collector.env_steps
    start = time.perf_counter()
    for _ in batches:
        pass
    seconds = time.perf_counter() - start
    cells = len(collector.archive)
    collector.close()
    return (collector.env_steps - first_steps) / seconds, cells, first


def task_config(env_id: str, cells: str, seed: int) -> dict:
    """The exploration configuration ``goexplore explore`` stores for the task's defaults."""
    from torchrl_goexplore.cli.commands import make_parser

    argv = ["explore", "--env", env_id, "--cells", cells, "--frames", "1", "--out", "x"]
    args = make_parser().parse_args(argv)
    task = run_task({"cells": cells})
    task.check_env(env_id)
    return {"env": env_id, "cells": cells, "seed": seed, **task.explore_options(args)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="FetchPickAndPlace-v4")
    parser.add_argument("--cells", default="fetch", help="the task (fetch, maze)")
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--replayed", action="store_true", help="also the collector on replayed env steps"
    )
    args = parser.parse_args()
    config = task_config(args.env, args.cells, args.seed)
    sides = {"raw_uniform": [], "raw_exploration_actions": [], "collector": []}
    cells, first_batch, overhead = [], [], []
    recorded = None
    if args.replayed:
        factory = run_task(config).explore_env(config)
        recorded = record_steps(factory, 10_000, args.seed)
    for _ in range(args.repeats):
        for side, uniform in (("raw_uniform", True), ("raw_exploration_actions", False)):
            with PhysicsClock() as clock:
                rate = raw_steps_per_second(args.env, args.steps, args.seed, uniform)
            sides[side].append(split(rate, clock.seconds, args.steps))
        with PhysicsClock() as clock:
            rate, n, first = collector_steps_per_second(config, args.steps, args.seed)
            first_batch.append(round(first, 2))
        sides["collector"].append(split(rate, clock.seconds, args.steps))
        cells.append(n)
        if recorded is not None:
            replayed, _, _ = collector_steps_per_second(config, args.steps, args.seed, recorded)
            loop = replay_loop_seconds_per_step(factory, recorded, args.steps)
            overhead.append(1e6 * (1 / replayed - loop))
    result = {"env": args.env, "cells": args.cells, "steps": args.steps, "repeats": args.repeats}
    medians = {}
    for side, runs in sides.items():
        result[f"{side}_steps_per_second"] = [round(r["rate"], 1) for r in runs]
        medians[side] = float(np.median([r["rate"] for r in runs]))
        result[f"{side}_median"] = round(medians[side], 1)
        for part in ("physics_ms", "other_ms"):
            result[f"{side}_{part}_per_step"] = round(float(np.median([r[part] for r in runs])), 3)
    result["collector_cells"] = cells
    result["collector_first_batch_seconds"] = first_batch
    result["ratio_to_raw_uniform"] = round(medians["collector"] / medians["raw_uniform"], 3)
    result["ratio_to_raw_exploration_actions"] = round(
        medians["collector"] / medians["raw_exploration_actions"], 3
    )
    if overhead:
        result["collector_overhead_us_per_step"] = [round(o, 1) for o in overhead]
        raw_us = 1e6 / medians["raw_exploration_actions"]
        result["ratio_bound"] = round(raw_us / (raw_us + float(np.median(overhead))), 3)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
