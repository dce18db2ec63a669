"""Throughput of the robustification loop: collection and optimisation, separately.

Runs a few PPO + SIL iterations from a `goexplore demos` folder and prints one JSON line
with env steps per second spent collecting and optimising (and overall), and, measured in
the same run, the raw simulator: the task's gymnasium env stepped alone with random actions
on one core (before and after the training iterations, averaged), and the ratio of
collection to it (the target of issue 13: >= 0.6).

    python benchmarks/robustify_throughput.py --demos runs/mr-key --iterations 4
    python benchmarks/robustify_throughput.py --demos runs/mr-key --iterations 4 \
        --hidden 256 --widths 32,64,64 --grey --conv-dtype bfloat16
    python benchmarks/robustify_throughput.py --demos runs/fetch0-demos10 --iterations 4
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from torchrl_goexplore.robustify import Robustifier, RobustifyConfig, RobustifyTask
from torchrl_goexplore.robustify.commands import load_demos


def raw_frames_per_second(task: RobustifyTask, steps: int, seed: int = 0) -> float:
    """Steps per second of the task's gymnasium env alone, random actions, resets included."""
    env = task.gym_env()
    try:
        env.action_space.seed(seed)
        env.reset(seed=seed)
        rng = np.random.default_rng(seed)
        actions = [env.action_space.sample() for _ in range(min(steps, 1000))]
        t0 = time.perf_counter()
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(actions[rng.integers(len(actions))])
            if terminated or truncated:
                env.reset()
        return steps / (time.perf_counter() - t0)
    finally:
        env.close()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demos", required=True)
    parser.add_argument("--iterations", type=int, default=4)
    parser.add_argument("--num-envs", type=int, default=8)
    parser.add_argument("--sil-envs", type=int, default=1)
    parser.add_argument("--rollout-len", type=int, default=128)
    parser.add_argument("--hidden", type=int, default=None)
    parser.add_argument("--widths", default="64,128,128")
    parser.add_argument("--grey", action="store_true")
    parser.add_argument("--conv-dtype", choices=("float32", "bfloat16"), default="float32")
    parser.add_argument("--env-workers", type=int, default=0, help="ParallelEnv (0: SerialEnv)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--raw-steps", type=int, default=3000, help="raw env steps, per sample")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    demos, report = load_demos(args.demos)
    task = RobustifyTask.from_exploration_config(
        report["exploration"],
        hidden=args.hidden,
        widths=tuple(int(w) for w in args.widths.split(",")),
        grey=args.grey,
        conv_dtype=args.conv_dtype,
    )
    config = RobustifyConfig(
        num_envs=args.num_envs,
        num_sil_envs=args.sil_envs,
        rollout_len=args.rollout_len,
        env_workers=args.env_workers,
    )
    raw_before = raw_frames_per_second(task, args.raw_steps)
    trainer = Robustifier(task, demos, config)
    per_batch = trainer.env.batch_size[0] * args.rollout_len
    trainer.train(frames=per_batch)  # warm-up: first resets, allocations
    collect0, optim0, frames0 = trainer.collect_seconds, trainer.optim_seconds, trainer.frames
    trainer.train(frames=per_batch * args.iterations)
    frames = trainer.frames - frames0
    collect = trainer.collect_seconds - collect0
    optim = trainer.optim_seconds - optim0
    trainer.close()
    raw_after = raw_frames_per_second(task, args.raw_steps, seed=1)
    raw = (raw_before + raw_after) / 2
    print(
        json.dumps(
            {
                "task": task.to_dict(),
                "frames": frames,
                "collect_frames_per_second": frames / collect,
                "optim_frames_per_second": frames / optim,
                "frames_per_second": frames / (collect + optim),
                "raw_frames_per_second": raw,
                "raw_samples": [raw_before, raw_after],
                "collect_over_raw": frames / collect / raw,
                "batch": per_batch,
                "threads": args.threads,
                "env_workers": args.env_workers,
            }
        )
    )


if __name__ == "__main__":
    main()
