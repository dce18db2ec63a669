"""Demonstration checks on a real exploration run: replay score, RESTOREDEMO, size.

Extracts the run's demonstration(s), replays them in a fresh env with pixel observations
(Atari) or vectors (Fetch), restores ``--samples`` random steps and compares the returned
observation with the stored one bit for bit, and measures memory and disk per 1,000 steps.
Prints one JSON line.

    python benchmarks/demo_restore.py --run runs/mr0 --samples 100
"""

from __future__ import annotations

import argparse
import json
import shutil
import tempfile
from pathlib import Path

import numpy as np
import torch

import torchrl_goexplore.tasks  # noqa: F401 - the tasks' selection rules, named in archive files
from torchrl_goexplore.archive import Archive
from torchrl_goexplore.data import (
    DemoBuffer,
    action_difference,
    extract_atari_demo,
    extract_robotics_demos,
    replay_demonstration,
    restore_demo,
)
from torchrl_goexplore.envs import AtariExploreEnvFactory, FetchExploreEnvFactory


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", required=True)
    parser.add_argument("--samples", type=int, default=100)
    parser.add_argument("--count", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    run = Path(args.run)
    config = json.loads((run / "collector.json").read_text())["config"]
    archive = Archive.load(run / "archive.npz")
    if config["cells"] == "fetch":
        env_fn = FetchExploreEnvFactory(
            config["env"], seed=config["seed"], max_episode_steps=config["max_episode_steps"]
        )
        trajectories = extract_robotics_demos(archive, args.count, source=str(run))
        every, gamma = 10, 0.99
    else:
        env_fn = AtariExploreEnvFactory(
            config["env"], obs_type="rgb", end_on_life_loss=config["end_on_life_loss"]
        )
        trajectories = [extract_atari_demo(archive, source=str(run))]
        every, gamma = 100, 0.999
    demos = [
        replay_demonstration(env_fn, t, gamma=gamma, snapshot_every=every) for t in trajectories
    ]
    rng = np.random.default_rng(args.seed)
    env = env_fn()
    env.reset(seed=0)
    matches = 0
    for _ in range(args.samples):
        d = int(rng.integers(len(demos)))
        i = int(rng.integers(demos[d].batch_size[0]))
        obs = restore_demo(env, demos[d], i)
        stored = demos[d]["observation"][i].numpy()
        got = obs["observation"] if isinstance(obs, dict) else obs
        matches += int(np.array_equal(got, stored))
    steps = sum(d.batch_size[0] for d in demos)
    tmp = Path(tempfile.mkdtemp())
    buffer = DemoBuffer(steps, scratch_dir=tmp / "scratch")
    for demo in demos:
        buffer.add_demo(demo, str(run))
    buffer.save(tmp / "saved")
    disk = sum(f.stat().st_blocks * 512 for f in (tmp / "saved").rglob("*") if f.is_file())
    memory = sum(v.numel() * v.element_size() for v in demos[0].values(True, True))
    result = {
        "run": str(run),
        "demos": [
            {"length": len(t), "archive_score": t.score, "replayed_score": float(d["score"][-1])}
            for t, d in zip(trajectories, demos)
        ],
        "replay_matches_archive": all(
            float(d["score"][-1]) == t.score for t, d in zip(trajectories, demos)
        ),
        "restore_samples": args.samples,
        "restore_bitwise_matches": matches,
        "memory_bytes_per_1000_steps": 1000 * memory / demos[0].batch_size[0],
        "disk_bytes_per_1000_steps": 1000 * disk / steps,
        "observation_shape": list(demos[0]["observation"].shape[1:]),
    }
    if len(trajectories) > 1:
        diffs = [
            action_difference(a.actions, b.actions)
            for i, a in enumerate(trajectories)
            for b in trajectories[i + 1 :]
        ]
        result["mean_pairwise_action_difference"] = float(np.mean(diffs))
    shutil.rmtree(tmp, ignore_errors=True)
    print(json.dumps(result))


if __name__ == "__main__":
    main()
