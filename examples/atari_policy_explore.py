"""Policy-based Go-Explore on Montezuma's Revenge, composed from its TorchRL parts.

Run:  python examples/atari_policy_explore.py [--frames 200000] [--num-envs 8] [--out DIR]
      (``--hidden 8 --widths 2,2,2`` for a quick look with a tiny network)

Nothing is restored (Supplementary Algorithm 3): every episode starts at the game's true
start with sticky actions. A goal-conditioned policy returns along the stored cell
trajectory of a goal cell drawn from the archive (sub-goal rewards, entropy temperature,
no-progress end), then explores from there at random or with exploration goals; SIL actors
replay archive trajectories toward their cells. PPO (+ SIL) trains on the returning steps,
and the archive grows from every step. ``goexplore policy-explore`` runs the same loop
(:class:`~torchrl_goexplore.policy_explore.PolicyExplorer`) with checkpoints and plots.
"""

import argparse
import json
import time
from pathlib import Path

import torch
from torchrl.collectors import Collector
from torchrl.record.loggers import CSVLogger

from torchrl_goexplore.learning.update import (
    collection_policy,
    compute_advantages,
    make_loss,
    ppo_sil_update,
    stale_actor_keys,
)
from torchrl_goexplore.policy_explore import (
    PolicyExploreConfig,
    make_cells,
    make_goal_env,
)
from torchrl_goexplore.policy_explore.checkpoint import ACTION_KEY
from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig
from torchrl_goexplore.policy_explore.goals import PolicyArchive
from torchrl_goexplore.policy_explore.learning import (
    end_returns_at_goal,
    make_policy_networks,
    pack_for_update,
)
from torchrl_goexplore.tasks.atari import count_rooms

# ---- configuration -------------------------------------------------------------------
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--env", default="ALE/MontezumaRevenge-v5")
parser.add_argument("--cells", default="montezuma", choices=("montezuma", "pitfall"))
parser.add_argument("--frames", type=int, default=200_000, help="emulator frames (4 a step)")
parser.add_argument("--num-envs", type=int, default=8)
parser.add_argument("--rollout-len", type=int, default=128)
parser.add_argument("--hidden", type=int, default=800)
parser.add_argument("--widths", default="64,128,128")
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--out", default="runs/example_atari_policy_explore")
args = parser.parse_args()
config = PolicyExploreConfig(
    env_id=args.env,
    cells=args.cells,
    num_envs=args.num_envs,
    num_sil_envs=1,
    hidden=args.hidden,
    widths=tuple(int(w) for w in args.widths.split(",")),
    seed=args.seed,
    ppo=PolicyExplorePPOConfig(rollout_len=args.rollout_len),
)
config.validate()
OUT = Path(args.out)
torch.manual_seed(config.seed)
torch.set_num_threads(1)
# ---------------------------------------------------------------------------------------

# The archive: cells with best score, cell trajectory and the executed actions (for SIL).
cells = make_cells(config.cells, config.env_id)
archive = PolicyArchive(
    frames_per_step=config.frameskip, score_key=("next", "episode_score"), action_key=ACTION_KEY
)

# The network (conv + goal + dense + GRU) and the goal envs: 8 exploring envs, 1 SIL actor.
actor, critic, gru = make_policy_networks(config)
env = make_goal_env(config, archive, [gru.make_tensordict_primer()], num_sil_envs=1)

# Collection runs the actor and the value head; the loss is PPO + SIL (one LossModule).
collector = Collector(
    env,
    collection_policy(actor, critic),
    frames_per_batch=env.batch_size[0] * config.ppo.rollout_len,
    total_frames=-1,
)
loss = make_loss(actor, critic, config.ppo)
optimizer = torch.optim.Adam(loss.parameters(), lr=config.ppo.lr, eps=config.ppo.adam_eps)
logger = CSVLogger("policy_explore", log_dir=str(OUT))

start, best_score = time.perf_counter(), 0.0
for batch in collector:
    # 1. the archive from every step of the exploring envs (not the SIL actors' replays)
    batch["cell"] = cells.cells(batch["ram"])
    batch["next", "cell"] = cells.cells(batch["next", "ram"])
    explore_rows = batch[: config.num_envs]
    archive.update_from_batch(explore_rows)
    best_score = max(best_score, float(explore_rows["next", "episode_score"].max()))

    # 2. PPO on the returning steps only: a return ends at its final goal, and the
    #    exploration after it carries no gradient; the SIL rows train the SIL term.
    end_returns_at_goal(batch)
    mask = ~batch["exploring"]
    mask[config.num_envs :] = False
    batch["loss_mask"] = mask
    if mask.any() or batch["sil_mask"][config.num_envs :].any():
        batch = batch.exclude(*stale_actor_keys(actor))
        compute_advantages(batch, loss, critic)
        # the network runs over the steps the loss reads only (the same loss, less work)
        ppo_rows, sil_rows = pack_for_update(batch, config.num_envs)
        losses = ppo_sil_update(
            loss, optimizer, ppo_rows, config.num_envs, epochs=config.ppo.epochs, sil_rows=sil_rows
        )
        for key, value in losses.items():
            logger.log_scalar(key, value, step=archive.frames)

    # 3. progress
    logger.log_scalar("cells", len(archive), step=archive.frames)
    logger.log_scalar("rooms", count_rooms(cells, archive.cells), step=archive.frames)
    logger.log_scalar("max_score", best_score, step=archive.frames)
    if archive.frames >= args.frames:
        break
collector.shutdown()  # closes the envs too

seconds = time.perf_counter() - start
summary = {
    "frames": archive.frames,
    "seconds": round(seconds, 1),
    "frames_per_second": round(archive.frames / seconds, 1),
    "cells": archive.stats()["cells"],
    "rooms": count_rooms(cells, archive.cells),
    "max_score": best_score,
    "best_cell": archive.best_cell(),
}
OUT.mkdir(parents=True, exist_ok=True)
(OUT / "summary.json").write_text(json.dumps(summary, indent=1))
print(json.dumps(summary))
