"""End-to-end check on the toy corridor: explore, extract one demo, robustify, evaluate.

Prints one JSON line: success rate from the true start under sticky actions (0.25) of the
robustified policy and of plain PPO trained for the same number of frames.

    python benchmarks/robustify_corridor.py --length 20 --frames 60000
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from torchrl_goexplore.data import extract_atari_demo, replay_demonstration
from torchrl_goexplore.envs.toy import CorridorCells
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.learning import PPOConfig
from torchrl_goexplore.robustify import Robustifier, RobustifyConfig, RobustifyTask


def explore_demo(task: RobustifyTask, seed: int) -> tuple[torch.Tensor, int]:
    collector = GoExploreCollector(
        task.gym_env,
        cell_repr=CorridorCells(),
        frames_per_batch=480,
        steps=30,
        frames_per_step=1,
        seed=seed,
    )
    for _ in collector:
        if (collector.archive.stats().get("max_score") or 0) >= 1:
            break
    trajectory = extract_atari_demo(collector.archive, source="corridor")
    steps = collector.env_steps
    collector.close()
    return replay_demonstration(task.gym_env, trajectory, gamma=0.99, snapshot_every=1), steps


def run(args: argparse.Namespace) -> dict:
    torch.set_num_threads(1)
    task = RobustifyTask("corridor", "corridor", corridor={"length": args.length})
    t0 = time.monotonic()
    demo, explore_steps = explore_demo(task, args.seed)
    results = {"length": args.length, "explore_steps": explore_steps, "demo_length": len(demo)}
    for name, curriculum in (("robustified", True), ("plain_ppo", False)):
        config = RobustifyConfig(
            num_envs=8, num_sil_envs=1, curriculum=curriculum, seed=args.seed, warmup=0,
            ppo=PPOConfig(rollout_len=32, lr=args.lr, entropy_coeff=1e-3),
        )  # fmt: skip
        trainer = Robustifier(task, [demo], config)
        t = time.monotonic()
        trainer.train(frames=args.frames)
        train_s = time.monotonic() - t
        ev = trainer.evaluate(args.episodes, num_envs=10)
        results[name] = {
            "success_rate": ev["success_rate"],
            "success_ci95": ev["success_ci95"],
            "frames": trainer.frames,
            "train_seconds": train_s,
            "start_points": trainer.curriculum.start_points.tolist(),
        }
        trainer.close()
    results["seconds"] = time.monotonic() - t0
    return results


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--length", type=int, default=20)
    parser.add_argument("--frames", type=int, default=60000)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--lr", type=float, default=1e-3)
    parser.add_argument("--seed", type=int, default=0)
    print(json.dumps(run(parser.parse_args())))
