"""What packing the update's steps saves in policy-based Go-Explore's optimisation (issue 12).

The trainer (:class:`~torchrl_goexplore.policy_explore.PolicyExplorer`) trains on the
returning steps only; the exploration after each final goal is masked out of the loss.
With packing (:func:`~torchrl_goexplore.policy_explore.learning.pack_for_update`) the
update runs its network only over the steps it reads. This script trains ``--fill``
batches as the trainer does, then, for each of ``--batches`` collected batches, runs the
trainer's update (``--epochs`` epochs of PPO + SIL) on the whole batch and on the packed
one from the same weights and optimiser state, alternating which goes first, and keeps the
packed update's weights (so training goes on as in a run). It prints one JSON line: the
share of the exploring envs' steps that explore, the packed length against the rollout's,
optimisation steps per second of each (collected agent steps over update seconds), their
ratio, and the largest difference between the two updates' loss terms (the diagnostics,
such as the entropy over every step, differ by design).

    python benchmarks/policy_explore_update.py --fill 8 --batches 4
    python benchmarks/policy_explore_update.py --hidden 800 --widths 64,128,128  # the paper's
"""

from __future__ import annotations

import argparse
import copy
import json
import time

import torch

from torchrl_goexplore.policy_explore import PolicyExploreConfig, PolicyExplorer
from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig


def learner_tensors(explorer: PolicyExplorer) -> list[torch.Tensor]:
    """Every parameter and buffer the update reads or changes."""
    return [*explorer.loss.parameters(), *explorer.loss.buffers()]


def timed_update(explorer: PolicyExplorer, batch, state) -> tuple[float, dict[str, float]]:
    """Seconds and loss terms of one update of ``batch`` from the saved ``state``."""
    with torch.no_grad():
        for tensor, saved in zip(learner_tensors(explorer), state[0]):
            tensor.copy_(saved)
    explorer.optimizer.load_state_dict(copy.deepcopy(state[1]))  # Adam steps its state in place
    start = time.perf_counter()
    losses = explorer.update(*batch)
    return time.perf_counter() - start, losses


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env", default="ALE/MontezumaRevenge-v5")
    parser.add_argument("--cells", default="montezuma")
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--rollout-len", type=int, default=128)
    parser.add_argument("--hidden", type=int, default=256)
    parser.add_argument("--widths", default="32,64,64")
    parser.add_argument("--epochs", type=int, default=4)
    parser.add_argument("--fill", type=int, default=8, help="batches trained before timing")
    parser.add_argument("--batches", type=int, default=4, help="batches timed")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    config = PolicyExploreConfig(
        env_id=args.env,
        cells=args.cells,
        num_envs=args.num_envs,
        hidden=args.hidden,
        widths=tuple(int(w) for w in args.widths.split(",")),
        seed=args.seed,
        ppo=PolicyExplorePPOConfig(rollout_len=args.rollout_len, epochs=args.epochs),
    )
    explorer = PolicyExplorer(config)
    try:
        for _ in range(args.fill):
            explorer.iteration()
        seconds = {"whole": 0.0, "packed": 0.0}
        steps = exploring = lengths = 0
        worst = 0.0
        for i in range(args.batches):
            batch = explorer.collect()
            explorer._bookkeep(batch)
            explorer.mask_returns(batch)
            exploring += float(batch[: args.num_envs].get("exploring").float().mean())
            variants = {"whole": explorer.update_batch(batch, pack=False)}
            variants["packed"] = explorer.update_batch(batch)
            lengths += variants["packed"][0].shape[1]
            state = (
                [t.detach().clone() for t in learner_tensors(explorer)],
                copy.deepcopy(explorer.optimizer.state_dict()),
            )
            order = ["whole", "packed"] if i % 2 == 0 else ["packed", "whole"]
            losses = {}
            for name in order:
                spent, losses[name] = timed_update(explorer, variants[name], state)
                seconds[name] += spent
            terms = [k for k in losses["whole"] if k.startswith("loss_")]  # not diagnostics
            worst = max(worst, *(abs(losses["whole"][k] - losses["packed"][k]) for k in terms))
            if order[-1] == "whole":  # go on from the packed update's weights
                timed_update(explorer, variants["packed"], state)
            steps += batch.numel()
    finally:
        explorer.close()
    rates = {name: steps / s for name, s in seconds.items()}
    print(
        json.dumps(
            {
                "env": args.env,
                "hidden": args.hidden,
                "widths": args.widths,
                "num_envs": args.num_envs,
                "rollout_len": args.rollout_len,
                "epochs": args.epochs,
                "fill_batches": args.fill,
                "batches": args.batches,
                "cells": len(explorer.archive),
                "exploring_share": round(exploring / args.batches, 3),
                "packed_length": round(lengths / args.batches, 1),
                "optim_steps_per_second_whole": round(rates["whole"], 1),
                "optim_steps_per_second_packed": round(rates["packed"], 1),
                "speedup": round(rates["packed"] / rates["whole"], 2),
                "max_loss_difference": worst,
            }
        )
    )


if __name__ == "__main__":
    main()
