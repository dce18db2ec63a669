"""Policy-based Go-Explore's learning loop against pure compute: collection and optimisation
as fractions of the ceilings that the simulator and the networks alone set.

The counterpart of ``learning_ceiling.py`` (robustification) for
:class:`~torchrl_goexplore.policy_explore.PolicyExplorer`. It builds the trainer of
``goexplore policy-explore --env ENV --cells CELLS`` (the task's defaults, ``--num-envs``
exploring envs and ``--sil-envs`` SIL actors), lets it fill its archive for ``--fill``
iterations, then measures, in one process, one after the other:

* the raw env: the task's gymnasium goal env stepped alone with random actions (one core);
* the collection policy's forward alone at the collection batch size, no grad;
* forward + backward + Adam alone on the update's rows (the rows the update reads, the same
  epochs and minibatches, the recurrent modules over whole rows): a policy-gradient term
  and a squared value error, nothing else;
* the trainer's collection, archive update and optimisation over ``--iterations`` batches,
  each batch's optimisation followed by the pure update on the same batch (the weights put
  back after it; the optimisation fraction is the median of the per-batch ratios).

Rates are env steps a second of every env of the batch (exploring envs and SIL actors),
``1 / (1 / raw + 1 / forward)`` the collection ceiling; ``*_in_situ`` puts the gymnasium
steps timed inside the measured collection in place of the raw env's (what the simulator
costs in the states the run visits: on Fetch the object knocked about by the arm). Batches
in which every step explored (nothing to optimise) are left out of the optimisation
figures and counted. Prints one JSON line.

    python benchmarks/policy_explore_ceiling.py --env PointMaze_Medium-v3 --cells maze
    python benchmarks/policy_explore_ceiling.py --env FetchPickAndPlace-v4 --cells fetch \
        --fill 6 --iterations 4
"""

from __future__ import annotations

import argparse
import contextlib
import json
import time

import numpy as np
import torch
from learning_ceiling import (
    BatchTap,
    SimulatorClock,
    ceiling_fields,
    forward_steps_per_second,
    weights_put_back,
)
from tensordict import TensorDictBase
from torchrl.modules import set_recurrent_mode

from torchrl_goexplore.learning.trainer import frozen_heap
from torchrl_goexplore.learning.update import join_row_groups
from torchrl_goexplore.policy_explore import PolicyExploreConfig, PolicyExplorer
from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig


def raw_env_steps_per_second(trainer: PolicyExplorer, steps: int, seed: int = 0) -> float:
    """The task's gymnasium goal env alone, stepped with random actions (resets included)."""
    env = trainer.task.goal_env(trainer.config)()
    env.action_space.seed(seed)
    env.reset(seed=seed)
    actions = [env.action_space.sample() for _ in range(1000)]
    order = np.random.default_rng(seed).integers(len(actions), size=steps).tolist()
    start = time.perf_counter()
    for i in order:
        _, _, terminated, truncated, _ = env.step(actions[i])
        if terminated or truncated:
            env.reset()
    rate = steps / (time.perf_counter() - start)
    env.close()
    return rate


def pure_update_steps_per_second(
    trainer: PolicyExplorer, batch: TensorDictBase, steps: int
) -> float:
    """Collected env steps a second of bare forward + backward + Adam passes on the rows
    the update reads (``steps``: the env steps of the batch they came from)."""
    cfg = trainer.config
    ppo_rows, sil_rows = trainer.update_batch(trainer.mask_returns(batch))
    actor, critic, optimizer = trainer.actor, trainer.critic, trainer.optimizer
    action = trainer.loss.tensor_keys.action
    n = ppo_rows.shape[0]
    groups = np.array_split(np.arange(n), cfg.ppo.minibatches)
    if sil_rows is not None:  # the two packed to their own lengths: joined as the update does
        ppo_rows = join_row_groups(ppo_rows, sil_rows, ("loss_mask", "sil_mask"))
    sil_index = torch.arange(n, ppo_rows.shape[0])
    start = time.perf_counter()
    with set_recurrent_mode(True):
        for _ in range(cfg.ppo.epochs):
            for rows in groups:
                td = ppo_rows[torch.cat([torch.as_tensor(rows), sil_index])].clone()
                log_prob = actor.get_dist(td).log_prob(td.get(action))
                value = critic(td).get("state_value")
                advantage = td.get("advantage").squeeze(-1)
                loss = -(log_prob * advantage).mean()
                loss = loss + (value - td.get("value_target")).pow(2).mean()
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="PointMaze_Medium-v3")
    parser.add_argument("--cells", default="maze")
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--sil-envs", type=int, default=1)
    parser.add_argument("--rollout-len", type=int, default=None, help="the task's default")
    parser.add_argument("--fill", type=int, default=3, help="iterations before measuring")
    parser.add_argument("--iterations", type=int, default=3)
    parser.add_argument("--raw-steps", type=int, default=3000)
    parser.add_argument("--forward-repeats", type=int, default=200)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    ppo = {} if args.rollout_len is None else {"rollout_len": args.rollout_len}
    config = PolicyExploreConfig.for_task(
        args.cells,
        args.env,
        num_envs=args.num_envs,
        num_sil_envs=args.sil_envs,
        seed=args.seed,
        ppo=PolicyExplorePPOConfig(**ppo),
    )
    trainer = PolicyExplorer(config)
    for _ in range(args.fill):  # goals in the archive, first resets, allocations
        trainer.iteration()
    # the setup's objects out of the garbage collector's walks, as the command line has them
    heap = contextlib.ExitStack()
    heap.enter_context(frozen_heap())

    raw = raw_env_steps_per_second(trainer, args.raw_steps, args.seed)
    batch = trainer.collect()
    step = batch[:, 0].select(*trainer.policy.in_keys, strict=False)
    forward = forward_steps_per_second(trainer.policy, step, args.forward_repeats)

    clock = SimulatorClock(trainer)
    tap = BatchTap(trainer)
    steps0, collect0 = trainer.steps, trainer.collect_seconds
    archive0 = trainer.archive_seconds
    pure, optim, skipped = [], [], 0
    for _ in range(args.iterations):
        optim0 = trainer.optim_seconds
        stats = trainer.iteration()
        if not stats["ppo_steps"] and not stats["sil_replayed"]:
            skipped += 1  # every step explored: the library had nothing to optimise
            continue
        optim.append(tap.last.numel() / (trainer.optim_seconds - optim0))
        with weights_put_back(trainer):
            pure.append(pure_update_steps_per_second(trainer, tap.last, tap.last.numel()))
    steps = trainer.steps - steps0
    collect = steps / (trainer.collect_seconds - collect0)
    archive = steps / (trainer.archive_seconds - archive0)
    trainer.close()
    heap.close()
    in_collection = {}
    if clock.steps:  # the simulator in the states the run visits (the object knocked about)
        situ = 1.0 / (clock.seconds / clock.steps + 1.0 / forward)
        in_collection = {
            "simulator_steps_per_second_in_collection": round(clock.steps / clock.seconds, 1),
            "collection_ceiling_in_situ": round(situ, 1),
            "collection_fraction_in_situ": round(collect / situ, 3),
        }
    result = {
        "env": args.env,
        "cells": args.cells,
        "envs": args.num_envs + (args.sil_envs if config.ppo.sil_coef > 0 else 0),
        "rollout_len": config.ppo.rollout_len,
        "epochs": config.ppo.epochs,
        "minibatches": config.ppo.minibatches,
        "threads": args.threads,
        **ceiling_fields(raw, forward, collect, pure, optim, "steps"),
        **in_collection,
        "archive_update_steps_per_second": round(archive, 1),
        "batches_without_update": skipped,
        "steps": steps,
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
