"""What the goal bookkeeping of policy-based Go-Explore costs in collection (issue 12).

Two measurements, printed as one JSON line:

* ``collection``: for each network (the paper's, ``--hidden 800 --widths 64,128,128``, and
  a small one), the trainer's own collection (:class:`~torchrl_goexplore.policy_explore.
  PolicyExplorer`: goal envs, SIL actor, collector, network) runs ``--batches`` batches of
  ``--rollout-len`` steps; the time spent inside the goal transforms (goal selection,
  sub-goals and rewards, entropy temperature, exploration mode, executed actions, SIL
  replay: their resets, steps and action rewrites) is timed around each call, and
  ``bookkeeping_share`` is that time over the collection's wall time. The archive is
  updated after every batch, as in training (outside the timed collection), after
  ``--fill`` untimed batches.
* ``env_only``: the goal envs and the same game without the goal transforms (sticky
  actions, frames at half resolution, frame stack), stepped with uniform random actions
  and no network; ``goal_transforms_share`` is one minus the ratio of their step rates (it
  also counts the TorchRL work of the goal entries in the batch's tensordicts, which the
  timers above do not see).

    python benchmarks/policy_explore_overhead.py --num-envs 8 --batches 4
"""

from __future__ import annotations

import argparse
import functools
import json
import time
from collections.abc import Callable
from typing import Any

import torch
from torchrl.envs import CatFrames, Compose, InitTracker, TransformedEnv

from torchrl_goexplore.envs import (
    BatchedGymEnv,
    DownsampleFrames,
    ExecutedAction,
    StochasticActions,
)
from torchrl_goexplore.envs.atari import PolicyExploreGymFactory
from torchrl_goexplore.policy_explore import (
    ExplorationMode,
    GoalSelector,
    PolicyExploreConfig,
    PolicyExplorer,
    make_cells,
    make_goal_env,
)
from torchrl_goexplore.policy_explore.checkpoint import ACTION_KEY
from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig
from torchrl_goexplore.policy_explore.goals import GoalRewardTransform, PolicyArchive
from torchrl_goexplore.policy_explore.sil import TrajectoryReplay

#: The goal bookkeeping: the transforms a goal env has beyond the bare game's.
GOAL_TRANSFORMS = (
    GoalSelector,
    GoalRewardTransform,
    ExplorationMode,
    ExecutedAction,
    TrajectoryReplay,
)


class Timer:
    """Accumulates the seconds spent in the wrapped methods."""

    def __init__(self) -> None:
        self.seconds = 0.0

    def wrap(self, fn: Callable[..., Any]) -> Callable[..., Any]:
        @functools.wraps(fn)
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.perf_counter()
            try:
                return fn(*args, **kwargs)
            finally:
                self.seconds += time.perf_counter() - start

        return timed


def time_goal_transforms(env: TransformedEnv, timer: Timer) -> int:
    """Wraps the resets, steps and inverses of every goal transform of the batched env."""
    wrapped = 0
    for transform in env.transform:
        if isinstance(transform, GOAL_TRANSFORMS):
            for name in ("_reset", "_step", "_inv_call"):
                setattr(transform, name, timer.wrap(getattr(transform, name)))
            wrapped += 1
    if wrapped != len(GOAL_TRANSFORMS):
        raise RuntimeError(f"found {wrapped} of the {len(GOAL_TRANSFORMS)} goal transforms")
    return wrapped


def collection_share(config: PolicyExploreConfig, batches: int, fill: int) -> dict[str, Any]:
    explorer = PolicyExplorer(config)
    for _ in range(fill):  # fill the archive, so that goals have trajectories to follow
        explorer._bookkeep(explorer.collect())
    timer = Timer()
    time_goal_transforms(explorer.env, timer)
    steps, seconds = 0, 0.0
    for _ in range(batches):
        start = time.perf_counter()
        batch = explorer.collect()
        seconds += time.perf_counter() - start
        steps += batch.numel()
        explorer._bookkeep(batch)
    cells = len(explorer.archive)
    explorer.close()
    return {
        "hidden": config.hidden,
        "widths": list(config.widths),
        "archive_cells": cells,
        "collect_steps_per_second": round(steps / seconds, 1),
        "bookkeeping_seconds": round(timer.seconds, 3),
        "collect_seconds": round(seconds, 3),
        "bookkeeping_share": round(timer.seconds / seconds, 3),
    }


def bare_env(config: PolicyExploreConfig) -> TransformedEnv:
    """The goal env's batch without the goal transforms: the same batched game, sticky
    actions, frames at half resolution, frame stack."""
    game = PolicyExploreGymFactory(config.env_id, config.resolved_end_on_death())
    transforms = [
        StochasticActions(config.sticky_prob, seed=0),
        DownsampleFrames(),
        CatFrames(N=config.frame_stack, dim=-3, in_keys=["pixels"]),
        InitTracker(),
    ]
    return TransformedEnv(BatchedGymEnv(game, config.num_envs, seed=0), Compose(*transforms))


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


def env_only_share(config: PolicyExploreConfig, steps: int, repeats: int) -> dict[str, Any]:
    cells = make_cells(config.cells, config.env_id)
    archive = PolicyArchive(
        frames_per_step=4, score_key=("next", "episode_score"), action_key=ACTION_KEY
    )
    goal = make_goal_env(config, archive, [])
    steps_per_second(goal, steps // 4, archive, cells)  # fill the archive
    bare = bare_env(config)
    # alternated, best of each: the machine may be shared
    goal_sps = bare_sps = 0.0
    for _ in range(repeats):
        goal_sps = max(goal_sps, steps_per_second(goal, steps))
        bare_sps = max(bare_sps, steps_per_second(bare, steps))
    goal.close()
    bare.close()
    return {
        "steps": steps,
        "archive_cells": len(archive),
        "goal_env_steps_per_second": round(goal_sps, 1),
        "bare_env_steps_per_second": round(bare_sps, 1),
        "goal_transforms_share": round(1.0 - goal_sps / bare_sps, 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ALE/MontezumaRevenge-v5")
    parser.add_argument("--cells", default="montezuma")
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--rollout-len", type=int, default=64)
    parser.add_argument("--batches", type=int, default=4, help="timed collector batches")
    parser.add_argument("--fill", type=int, default=2, help="untimed batches first")
    parser.add_argument("--small", default="32:8,8,8", help="the small network, hidden:widths")
    parser.add_argument("--steps", type=int, default=1000, help="env-only steps")
    parser.add_argument("--repeats", type=int, default=3, help="env-only alternated measurements")
    args = parser.parse_args()
    torch.set_num_threads(1)
    hidden, widths = args.small.split(":")
    networks = {
        "paper": {"hidden": 800, "widths": (64, 128, 128)},
        "small": {"hidden": int(hidden), "widths": tuple(int(w) for w in widths.split(","))},
    }
    base = {"env_id": args.env, "cells": args.cells, "num_envs": args.num_envs}
    result: dict[str, Any] = {"env": args.env, "num_envs": args.num_envs}
    for name, net in networks.items():
        config = PolicyExploreConfig(
            **base, **net, ppo=PolicyExplorePPOConfig(rollout_len=args.rollout_len)
        )
        config.validate()
        result[name] = collection_share(config, args.batches, args.fill)
    result["env_only"] = env_only_share(PolicyExploreConfig(**base), args.steps, args.repeats)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
