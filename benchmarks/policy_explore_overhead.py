"""What the goal bookkeeping of policy-based Go-Explore costs in collection (issue 12).

Steps a batch of goal envs (:func:`~torchrl_goexplore.policy_explore.make_goal_env`: cells,
goal selection, sub-goals and rewards, entropy temperature, exploration mode, executed
actions) and the same game without the goal transforms (sticky actions, frames at half
resolution, frame stack), both with uniform random actions and no network, and prints one
JSON line: steps per second of each (the best of ``--repeats`` alternated measurements) and
the goal transforms' share of the goal envs' time.
The archive is filled first by stepping the goal envs, so goals have trajectories to follow.

    python benchmarks/policy_explore_overhead.py --num-envs 8 --steps 2000
"""

from __future__ import annotations

import argparse
import functools
import json
import time

import torch
from torchrl.envs import CatFrames, Compose, GymWrapper, InitTracker, SerialEnv, TransformedEnv

from torchrl_goexplore.goals import PolicyArchive
from torchrl_goexplore.policy_explore import (
    PolicyExploreConfig,
    PolicyExploreGymFactory,
    make_cells,
    make_goal_env,
)
from torchrl_goexplore.policy_explore.trainer import ACTION_KEY
from torchrl_goexplore.robustify import DownsampleFrames, StochasticActions


def bare_env(config: PolicyExploreConfig, seed: int) -> TransformedEnv:
    game = PolicyExploreGymFactory(config.env_id, config.resolved_end_on_death())()
    transforms = [StochasticActions(config.sticky_prob, seed=seed), DownsampleFrames()]
    return TransformedEnv(GymWrapper(game, categorical_action_encoding=True), Compose(*transforms))


def steps_per_second(env, steps: int, archive=None, cells=None) -> float:
    td = env.reset()
    n = env.batch_size[0]
    actions = env.full_action_spec["action"].space.n
    start = time.perf_counter()
    for _ in range(steps):
        td["action"] = torch.randint(actions, (n,))
        out, td = env.step_and_maybe_reset(td)
        if archive is not None:
            batch = out.unsqueeze(1)
            batch["cell"] = cells.cells(batch["ram"])
            batch["next", "cell"] = cells.cells(batch["next", "ram"])
            archive.update_from_batch(batch)
    return n * steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ALE/MontezumaRevenge-v5")
    parser.add_argument("--cells", default="montezuma")
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3, help="alternated measurements")
    args = parser.parse_args()
    torch.set_num_threads(1)
    config = PolicyExploreConfig(env_id=args.env, cells=args.cells, num_envs=args.num_envs)
    config.validate()
    cells = make_cells(config.cells, config.env_id)
    archive = PolicyArchive(
        frames_per_step=4, score_key=("next", "episode_score"), action_key=ACTION_KEY
    )
    goal = make_goal_env(config, archive, [])
    steps_per_second(goal, args.steps // 4, archive, cells)  # fill the archive
    fns = [functools.partial(bare_env, config, i) for i in range(args.num_envs)]
    shared = Compose(CatFrames(N=config.frame_stack, dim=-3, in_keys=["pixels"]), InitTracker())
    bare = TransformedEnv(SerialEnv(args.num_envs, fns), shared)
    # alternated, best of each: the machine may be shared
    goal_sps = bare_sps = 0.0
    for _ in range(args.repeats):
        goal_sps = max(goal_sps, steps_per_second(goal, args.steps))
        bare_sps = max(bare_sps, steps_per_second(bare, args.steps))
    goal.close()
    bare.close()
    print(
        json.dumps(
            {
                "env": args.env,
                "num_envs": args.num_envs,
                "steps": args.steps,
                "archive_cells": len(archive),
                "goal_env_steps_per_second": round(goal_sps, 1),
                "bare_env_steps_per_second": round(bare_sps, 1),
                "goal_transforms_share": round(1.0 - goal_sps / bare_sps, 3),
            }
        )
    )


if __name__ == "__main__":
    main()
