"""``goexplore demos``: demonstrations extracted from exploration runs (SI 15.1)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from tqdm import tqdm

from torchrl_goexplore.cli.args import count
from torchrl_goexplore.explore.run import exploration_checkpoint, run_task
from torchrl_goexplore.loggers import LOGGERS, log_demos_report, make_logger


def _disk_bytes(path: Path) -> int:
    """Bytes actually allocated on disk under ``path`` (sparse files count what they use)."""
    return sum(f.stat().st_blocks * 512 for f in path.rglob("*") if f.is_file())


def demos(args: argparse.Namespace) -> dict[str, Any]:
    """Extracts demonstrations from exploration runs into a demonstration buffer."""
    import torch

    from torchrl_goexplore.archive import Archive
    from torchrl_goexplore.data import DemoBuffer, replay_demonstration, reward_multiplier

    torch.set_num_threads(1)
    out = Path(args.out)
    trajectories, tasks, factories = [], [], []
    for run in args.archive:
        checkpoint, config = exploration_checkpoint(run)
        task = run_task(config)
        archive = Archive.load(checkpoint / "archive.npz")
        found = task.extract_demos(archive, args.count, str(run))
        trajectories += found
        tasks += [task] * len(found)
        factories += [task.replay_env(config, args.obs_type)] * len(found)
    built = []
    jobs = list(zip(trajectories, tasks, factories))
    for traj, task, env_fn in tqdm(jobs, desc="replaying", unit="demo"):
        demo = replay_demonstration(
            env_fn,
            traj,
            gamma=args.gamma or task.demo_gamma,
            snapshot_every=args.snapshot_every or task.snapshot_every,
            until_score=args.until_score,
        )
        built.append((demo, traj.source))
    total = sum(d.batch_size[0] for d, _ in built)
    out.mkdir(parents=True, exist_ok=True)
    buffer = DemoBuffer(total, scratch_dir=out / "scratch")
    for demo, source in built:
        buffer.add_demo(demo, source)
    buffer.save(out / "buffer")
    lengths = buffer.lengths()
    report = {
        "demos": [
            {"length": n, "score": float(d["score"][-1]), "source": src}
            for n, (d, src) in zip(lengths, built)
        ],
        "reward_multiplier": reward_multiplier(buffer, c=args.reward_c),
        "gamma": args.gamma or task.demo_gamma,
        "obs_type": args.obs_type,
        "exploration": config,
        "steps": total,
        "disk_bytes_per_1000_steps": 1000 * _disk_bytes(out / "buffer") / total,
    }
    if args.minari:
        from torchrl_goexplore.data.minari_export import export_minari

        report["minari"] = export_minari(buffer, args.minari, factories[0], out / "minari")
    (out / "report.json").write_text(json.dumps(report, indent=1))
    log_demos_report(make_logger(args.logger, out, "logs"), report)
    import shutil

    shutil.rmtree(out / "scratch", ignore_errors=True)
    print(json.dumps(report))
    return report


def add_commands(sub: Any) -> None:
    """Adds ``demos`` to the ``goexplore`` sub-parsers."""
    de = sub.add_parser("demos", help="extract demonstrations from exploration runs")
    de.add_argument("--archive", action="append", required=True, help="an exploration run")
    de.add_argument("--out", required=True, help="output folder (buffer/, report.json)")
    de.add_argument("--count", type=int, default=10, help="demos per robotics run")
    de.add_argument("--until-score", type=float, default=None, help="cut demos at this score")
    de.add_argument(
        "--gamma", type=float, default=None, help="discount of returns (0.999 Atari, 0.99 Fetch)"
    )
    de.add_argument(
        "--snapshot-every", type=count, default=None, help="steps between snapshots (100 / 10)"
    )
    de.add_argument(
        "--obs-type", choices=("rgb", "grayscale", "ram"), default="rgb", help="Atari obs"
    )
    de.add_argument("--reward-c", type=float, default=10.0, help="C of the reward scaling")
    de.add_argument("--minari", default=None, help="also export a Minari dataset of this id")
    de.add_argument("--logger", choices=LOGGERS, default="csv", help="experiment logger (csv)")
    de.set_defaults(func=demos)
