"""Throughput of the robustification loop: collection and optimisation, separately.

Runs a few PPO + SIL iterations from a `goexplore demos` folder and prints one JSON line
with env steps per second spent collecting and optimising (and overall), and, measured in
the same run, the raw simulator: the task's gymnasium env stepped alone with random actions
on one core (a sample before every iteration, averaged), and the ratio of collection to it
(the target of issue 13: >= 0.6), overall and per iteration.

    python benchmarks/robustify_throughput.py --demos runs/mr-key --iterations 4
    python benchmarks/robustify_throughput.py --demos runs/mr-key --iterations 4 \
        --hidden 256 --widths 32,64,64 --grey --conv-dtype bfloat16
    python benchmarks/robustify_throughput.py --demos runs/fetch0-demos10 --iterations 4
    python benchmarks/robustify_throughput.py --demos runs/fetch0-demos10 --iterations 4 \
        --stack serial --plain-policy  # the stack and policy before issue 13's changes
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch
from torchrl.collectors import Collector

from torchrl_goexplore.envs.threads import keep_torch_threads
from torchrl_goexplore.learning import PPOConfig
from torchrl_goexplore.modules.step_policy import StepPolicy
from torchrl_goexplore.robustify import Robustifier, RobustifyConfig, RobustifyTask
from torchrl_goexplore.robustify.demos import load_demos
from torchrl_goexplore.robustify.envs import STACKS, make_robustify_env


class RawEnv:
    """The task's gymnasium env alone, stepped with random actions (resets included)."""

    def __init__(self, task: RobustifyTask, seed: int = 0) -> None:
        self.env = task.gym_env()
        self.env.action_space.seed(seed)
        self.env.reset(seed=seed)
        self.rng = np.random.default_rng(seed)
        self.actions = [self.env.action_space.sample() for _ in range(1000)]

    def frames_per_second(self, steps: int) -> float:
        env, actions = self.env, self.actions
        order = self.rng.integers(len(actions), size=steps).tolist()
        t0 = time.perf_counter()
        for i in order:
            _, _, terminated, truncated, _ = env.step(actions[i])
            if terminated or truncated:
                env.reset()
        return steps / (time.perf_counter() - t0)

    def close(self) -> None:
        self.env.close()


def use_reference(trainer: Robustifier, stack: str | None, plain_policy: bool) -> None:
    """Swaps the trainer's env stack and / or collection policy (for before / after runs)."""
    with keep_torch_threads():  # TorchRL's env close would raise the thread count
        trainer.collector.shutdown()
        trainer.env.close(raise_if_closed=False)
    cfg = trainer.config
    trainer.env = make_robustify_env(
        trainer.task, trainer.demos, trainer.start_points, trainer.virtual_prob, cfg, stack=stack
    )
    policy = trainer.policy
    if plain_policy and isinstance(policy, StepPolicy):
        policy = policy.policy
    trainer.collector = Collector(
        trainer.env,
        policy,
        frames_per_batch=trainer.env.batch_size[0] * cfg.ppo.rollout_len,
        total_frames=-1,
    )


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
    parser.add_argument(
        "--workers", type=int, default=0, help="MultiSyncCollector processes (0: in the driver)"
    )
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument(
        "--stack", choices=STACKS, default=None, help="how the envs are held (make_robustify_env)"
    )
    parser.add_argument(
        "--plain-policy",
        action="store_true",
        help="collect with the TensorDictSequential policy rather than its StepPolicy",
    )
    parser.add_argument(
        "--raw-steps", type=int, default=1000, help="raw env steps per sample (one per iteration)"
    )
    args = parser.parse_args()
    if args.workers and (args.stack is not None or args.plain_policy):
        parser.error("--workers collects with the batched env and StepPolicy only")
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
        env_workers=args.env_workers,
        workers=args.workers,
        ppo=PPOConfig(rollout_len=args.rollout_len),
    )
    trainer = Robustifier(task, demos, config)
    if args.stack is not None or args.plain_policy:
        use_reference(trainer, args.stack, args.plain_policy)
    raw_env = RawEnv(task)
    per_batch = trainer.frames_per_batch
    trainer.train(frames=per_batch)  # warm-up: first resets, allocations
    raw_env.frames_per_second(args.raw_steps // 4)
    # one raw sample beside every iteration: on a shared machine the load changes over a run
    raws, ratios, frames, collect, optim = [], [], 0, 0.0, 0.0
    for _ in range(args.iterations):
        raws.append(raw_env.frames_per_second(args.raw_steps))
        collect0, optim0, frames0 = trainer.collect_seconds, trainer.optim_seconds, trainer.frames
        trainer.train(frames=per_batch)
        n, c = trainer.frames - frames0, trainer.collect_seconds - collect0
        frames, collect, optim = frames + n, collect + c, optim + trainer.optim_seconds - optim0
        ratios.append(n / c / raws[-1])
    trainer.close()
    raw_env.close()
    raw = float(np.mean(raws))
    print(
        json.dumps(
            {
                "task": task.to_dict(),
                "frames": frames,
                "collect_frames_per_second": frames / collect,
                "optim_frames_per_second": frames / optim,
                "frames_per_second": frames / (collect + optim),
                "raw_frames_per_second": raw,
                "raw_samples": raws,
                "collect_over_raw": frames / collect / raw,
                "collect_over_raw_per_iteration": ratios,
                "batch": per_batch,
                "threads": args.threads,
                "env_workers": args.env_workers,
                "workers": args.workers,
                "stack": args.stack or ("parallel" if args.env_workers else "batched"),
                "policy": "plain" if args.plain_policy else type(trainer.policy).__name__,
            }
        )
    )


if __name__ == "__main__":
    main()
