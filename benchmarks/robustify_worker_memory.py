"""Memory of the robustification env workers holding a real Atari demonstration.

Replays ``--steps`` random actions of Montezuma's Revenge into a demonstration (RGB
frames, snapshots every ``--snapshot-every`` steps), builds a ``Robustifier`` whose envs run
in ``ParallelEnv`` workers, collects one batch and prints one JSON line: the pickled size of
one worker's env factory, the demonstration's size in the driver, and the resident memory
(``VmRSS`` and its anonymous part ``RssAnon``, from ``/proc``) of every worker process.

    python benchmarks/robustify_worker_memory.py --steps 800 --num-envs 2
"""

from __future__ import annotations

import argparse
import json
import pickle

import numpy as np
import torch

from torchrl_goexplore.data import ArchiveTrajectory, replay_demonstration
from torchrl_goexplore.learning import PPOConfig
from torchrl_goexplore.robustify import Robustifier, RobustifyConfig, RobustifyTask


def _status_kib(pid: int, field: str) -> int:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    raise KeyError(field)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ALE/MontezumaRevenge-v5")
    parser.add_argument("--steps", type=int, default=800)
    parser.add_argument("--snapshot-every", type=int, default=20)
    parser.add_argument("--num-envs", type=int, default=2)
    parser.add_argument("--sil-envs", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    task = RobustifyTask("downscaled", args.env, hidden=32, widths=(8, 8, 8))  # any ALE game
    actions = np.random.default_rng(args.seed).integers(0, 18, size=args.steps)
    probe = replay_demonstration(
        task.gym_env,
        ArchiveTrajectory(actions, np.zeros(args.steps), 0.0),
        snapshot_every=args.snapshot_every,
        tolerance=float("inf"),
    )
    rewards = probe["reward"].reshape(-1).double().numpy()
    demo = replay_demonstration(
        task.gym_env,
        ArchiveTrajectory(actions, rewards, float(rewards.sum())),
        snapshot_every=args.snapshot_every,
    )
    config = RobustifyConfig(
        num_envs=args.num_envs,
        num_sil_envs=args.sil_envs,
        env_workers=1,
        ppo=PPOConfig(rollout_len=16),
    )
    trainer = Robustifier(task, [demo], config)
    trainer.collect()  # the workers are running and have built their envs
    batched = trainer.env.base_env
    factory = batched.create_env_fn[0]
    workers = [w.pid for w in batched._workers]
    result = {
        "env": args.env,
        "demo_steps": args.steps,
        "demo_bytes": sum(v.numel() * v.element_size() for v in demo.values(True, True)),
        "demo_entries_in_factory": sorted(factory.demos[0].keys()),
        "factory_pickle_bytes": len(pickle.dumps(factory)),
        "workers": len(workers),
        "worker_rss_mib": [round(_status_kib(p, "VmRSS") / 1024, 1) for p in workers],
        "worker_rss_anon_mib": [round(_status_kib(p, "RssAnon") / 1024, 1) for p in workers],
    }
    trainer.close()
    print(json.dumps(result))


if __name__ == "__main__":
    main()
