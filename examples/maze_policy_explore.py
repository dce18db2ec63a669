"""Policy-based Go-Explore on a PointMaze, beside plain PPO with the same network and frames.

Run:  python examples/maze_policy_explore.py [--env PointMaze_UMaze-v3] [--frames 60000]
      [--test-episodes 100] [--hidden 256] [--seed 0] [--out DIR]

The maze pays 1 once, at its goal, and ends the episode there; nothing is restored: every
episode starts at the maze's fixed start (the run's seed fixes start and goal) with sticky
actions 0.25. Go-Explore draws a goal cell from the archive at every reset, returns along
its stored cell trajectory with the goal-conditioned MLP-GRU (sub-goal rewards, entropy
temperature, no-progress end), then explores from there (random actions held Geom(1/10)
steps, or the policy toward exploration goals); a SIL actor replays archive trajectories.
PPO (+ SIL) trains on the returning steps and the archive grows from every step.

Plain PPO is the control: the same network, PPO settings and frame budget on the maze's
reward alone, one fixed goal input, no archive goals, exploration phase or SIL actor
(``PolicyExploreConfig.plain_ppo``: its goal env has
:class:`~torchrl_goexplore.policy_explore.plain.FixedGoal` in place of the goal
transforms). Both runs go through the same loop below. At the end, ``--test-episodes``
episodes from the true start return to the archive's best cell (the maze's goal once a
success is found) with sticky actions; plain PPO plays its one policy to the episode's end.

The goal env (the task's maze with the goal transforms, :func:`make_goal_env`), the networks
(:func:`make_policy_networks`), GAE (:func:`compute_advantages`), the PPO + SIL update
(:func:`ppo_sil_update`) and the test (:func:`evaluate_actor`, the loop of ``goexplore
evaluate --goal best``) are the library's: each would be more than a screenful here.
``goexplore policy-explore --cells maze`` runs the same loop
(:class:`~torchrl_goexplore.policy_explore.PolicyExplorer`) with checkpoints and plots, and
``--plain-ppo`` the control.

Measured on UMaze (seed 0, ``--frames 40000``: 40,960 frames each): Go-Explore's test
success 0.64 (the goal's cell 0.99), plain PPO's 0.00; on seed 1 plain PPO solves UMaze too
(docs/policy_explore.rst, "The plain-PPO control").
"""

import argparse
import dataclasses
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
    archive_settings,
    evaluate_actor,
    make_cells,
    make_goal_env,
    run_task,
)
from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig
from torchrl_goexplore.policy_explore.goals import PolicyArchive
from torchrl_goexplore.policy_explore.learning import (
    end_returns_at_goal,
    make_policy_networks,
    pack_for_update,
)

# ---- configuration -------------------------------------------------------------------
parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--env", default="PointMaze_UMaze-v3", help="a PointMaze")
parser.add_argument("--frames", type=int, default=60_000, help="env steps of each method")
parser.add_argument("--num-envs", type=int, default=8)
parser.add_argument("--rollout-len", type=int, default=128)
parser.add_argument("--hidden", type=int, default=256, help="FC and GRU width of both methods")
parser.add_argument("--test-episodes", type=int, default=100)
parser.add_argument("--seed", type=int, default=0)
parser.add_argument("--out", default="runs/example_maze_policy_explore")
args = parser.parse_args()
# the maze's defaults (MazeTask.goal_defaults: MLP-GRU 256, patience for 300-step episodes)
GOEXPLORE = PolicyExploreConfig.for_task(
    "maze",
    args.env,
    num_envs=args.num_envs,
    num_sil_envs=1,
    hidden=args.hidden,
    seed=args.seed,
    ppo=PolicyExplorePPOConfig(rollout_len=args.rollout_len),
)
PLAIN_PPO = dataclasses.replace(
    GOEXPLORE,
    plain_ppo=True,
    num_sil_envs=0,
    ppo=dataclasses.replace(GOEXPLORE.ppo, sil_coef=0.0),
)
GOEXPLORE.validate()
PLAIN_PPO.validate()
TOTAL_FRAMES, TEST_EPISODES, TEST_ENVS = args.frames, args.test_episodes, 25
OUT = Path(args.out)
torch.set_num_threads(1)
# ---------------------------------------------------------------------------------------


def train(config: PolicyExploreConfig, logger: CSVLogger, name: str) -> dict:
    """One run of ``TOTAL_FRAMES`` frames: collect, update the archive, PPO (+ SIL)."""
    torch.manual_seed(config.seed)
    # the archive: cells with best score, cell trajectory and the executed actions (SIL)
    cells = make_cells(config.cells, config.env_id)
    archive = PolicyArchive(**archive_settings(config))
    # the goal-conditioned MLP-GRU with a tanh-Gaussian policy, and the goal envs
    actor, critic, gru = make_policy_networks(config)
    num_sil = config.num_sil_envs if config.ppo.sil_coef > 0 else 0
    env = make_goal_env(config, archive, [gru.make_tensordict_primer()], num_sil_envs=num_sil)
    # collection runs the actor and the value head; the loss is PPO + SIL (one LossModule)
    collector = Collector(
        env,
        collection_policy(actor, critic),
        frames_per_batch=env.batch_size[0] * config.ppo.rollout_len,
        total_frames=-1,
    )
    loss = make_loss(actor, critic, config.ppo)
    optimizer = torch.optim.Adam(loss.parameters(), lr=config.ppo.lr, eps=config.ppo.adam_eps)
    start = time.perf_counter()
    for batch in collector:
        # 1. the archive from every step of the exploring envs (not the SIL actor's replays)
        batch["cell"] = cells.cells(batch[cells.in_key])
        batch["next", "cell"] = cells.cells(batch["next", cells.in_key])
        archive.update_from_batch(batch[: config.num_envs])

        # 2. PPO on the returning steps only (plain PPO: on every step, none explores): a
        #    return ends at its final goal; the SIL actor's rows train the SIL term.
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
                loss, optimizer, ppo_rows, config.num_envs, epochs=config.ppo.epochs,
                minibatches=config.ppo.minibatches, max_grad_norm=config.ppo.max_grad_norm,
                sil_rows=sil_rows,
            )  # fmt: skip
            for key, value in losses.items():
                logger.log_scalar(f"{name}/{key}", value, step=archive.frames)
        collector.update_policy_weights_()

        # 3. progress: cells, and the maze's success (the end-of-episode cell scores 1)
        logger.log_scalar(f"{name}/cells", len(archive), step=archive.frames)
        if archive.frames >= TOTAL_FRAMES:
            break
    collector.shutdown()  # closes the envs too
    seconds = time.perf_counter() - start
    progress = run_task(config).goal_progress(config, cells, archive)

    # 4. the test: from the true start to the archive's best cell, sticky actions 0.25
    test = evaluate_actor(
        config, archive, actor, [gru.make_tensordict_primer()], TEST_EPISODES, num_envs=TEST_ENVS
    )
    return {
        "frames": archive.frames,
        "train_seconds": round(seconds, 1),
        "cells": len(archive),
        "success_found": progress["success"],
        "first_success_at_frame": progress["success_found_at"],
        "test_goal": test["goal_cell"],
        "test_success_rate": test["success_rate"],
        "test_success_ci95": test["success_ci95"],
        "test_reached_rate": test["reached_rate"],
        "test_mean_length": test["mean_length"],
    }


# ---- the two runs and their tests ------------------------------------------------------
logger = CSVLogger("policy_explore", log_dir=str(OUT))
start = time.perf_counter()
goexplore = train(GOEXPLORE, logger, "goexplore")
ppo = train(PLAIN_PPO, logger, "ppo")
summary = {
    "env": args.env,
    "seed": args.seed,
    "sticky_actions": GOEXPLORE.sticky_prob,
    "test_episodes": TEST_EPISODES,
    "goexplore": goexplore,
    "ppo": ppo,
    "seconds": round(time.perf_counter() - start, 1),
}
OUT.mkdir(parents=True, exist_ok=True)
(OUT / "summary.json").write_text(json.dumps(summary, indent=1))
print(json.dumps(summary))
