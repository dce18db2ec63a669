"""``goexplore demos``: demonstrations extracted from exploration runs (SI 15.1).

The output is staged (:func:`~torchrl_goexplore.runs.staged_output`): a command that fails
halfway (a run without a reward, a damaged archive) leaves an existing ``--out`` as it
was, and ``--overwrite`` replaces only an earlier ``goexplore demos`` output.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path
from typing import Any

from tqdm import tqdm

from torchrl_goexplore.explore.run import exploration_checkpoint, run_task
from torchrl_goexplore.loggers import LOGGERS, log_demos_report, make_logger
from torchrl_goexplore.options import count, discount, positive
from torchrl_goexplore.runs import check_writable, staged_output


def _disk_bytes(path: Path) -> int:
    """Bytes actually allocated on disk under ``path`` (sparse files count what they use)."""
    return sum(f.stat().st_blocks * 512 for f in path.rglob("*") if f.is_file())


def _write_demos(
    args: argparse.Namespace,
    folder: Path,
    built: list[tuple[Any, str]],
    total: int,
    config: dict[str, Any],
    task: Any,
    env_fn: Any,
) -> dict[str, Any]:
    """Writes the buffer (and the Minari export) into ``folder``; returns the report."""
    from torchrl_goexplore.data import DemoBuffer, reward_multiplier

    buffer = DemoBuffer(total, scratch_dir=folder / "scratch")
    for demo, source in built:
        buffer.add_demo(demo, source)
    buffer.save(folder / "buffer")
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
        "disk_bytes_per_1000_steps": 1000 * _disk_bytes(folder / "buffer") / total,
    }
    if args.minari:
        from torchrl_goexplore.data.minari_export import export_minari

        report["minari"] = export_minari(buffer, args.minari, env_fn, folder / "minari")
    shutil.rmtree(folder / "scratch", ignore_errors=True)
    return report


def demos(args: argparse.Namespace) -> dict[str, Any]:
    """Extracts demonstrations from exploration runs into a demonstration buffer."""
    import torch

    from torchrl_goexplore.archive import Archive
    from torchrl_goexplore.data import DemoReplayError, replay_demonstration

    torch.set_num_threads(1)
    out = Path(args.out)
    check_writable(out, "demos", args.overwrite)  # before the replays, not after
    trajectories, tasks, factories = [], [], []
    for run in args.archive:
        checkpoint, config = exploration_checkpoint(run)
        task = run_task(config)
        archive = Archive.load(checkpoint / "archive.npz")
        try:
            found = task.extract_demos(archive, args.count, str(run))
        except ValueError as err:  # no trajectory to take: say so in one line
            raise SystemExit(f"goexplore demos: --archive {run}: {err}") from None
        trajectories += found
        tasks += [task] * len(found)
        factories += [task.replay_env(config, args.obs_type)] * len(found)
    built = []
    jobs = list(zip(trajectories, tasks, factories))
    for traj, task, env_fn in tqdm(jobs, desc="replaying", unit="demo"):
        every = args.snapshot_every or task.snapshot_every
        try:
            demo = replay_demonstration(
                env_fn,
                traj,
                gamma=args.gamma or task.demo_gamma,
                snapshot_every=every,
                until_score=args.until_score,
            )
        except (DemoReplayError, ValueError) as err:  # too short, or not what was explored
            raise SystemExit(
                f"goexplore demos: --archive {traj.source}: {err} (--snapshot-every {every} now)"
            ) from None
        built.append((demo, traj.source))
    total = sum(d.batch_size[0] for d, _ in built)
    with staged_output(out, "demos", args.overwrite) as staging:
        report = _write_demos(args, staging, built, total, config, task, factories[0])
        if "minari" in report:
            report["minari"]["path"] = str(out.resolve() / "minari")  # where it ends up
        (staging / "report.json").write_text(json.dumps(report, indent=1))
        log_demos_report(make_logger(args.logger, staging, "logs"), report)
    print(json.dumps(report))
    return report


def add_commands(sub: Any) -> None:
    """Adds ``demos`` to the ``goexplore`` sub-parsers."""
    de = sub.add_parser("demos", help="extract demonstrations from exploration runs")
    de.add_argument("--archive", action="append", required=True, help="an exploration run")
    de.add_argument("--out", required=True, help="output folder (buffer/, report.json)")
    de.add_argument(
        "--overwrite", action="store_true", help="replace the demonstrations already in --out"
    )
    de.add_argument("--count", type=count, default=10, help="demos per robotics run")
    de.add_argument("--until-score", type=float, default=None, help="cut demos at this score")
    de.add_argument(
        "--gamma", type=discount, default=None, help="discount of returns (0.999 Atari, 0.99 Fetch)"
    )
    de.add_argument(
        "--snapshot-every", type=count, default=None, help="steps between snapshots (100 / 10)"
    )
    de.add_argument(
        "--obs-type", choices=("rgb", "grayscale", "ram"), default="rgb", help="Atari obs"
    )
    de.add_argument("--reward-c", type=positive, default=10.0, help="C of the reward scaling")
    de.add_argument("--minari", default=None, help="also export a Minari dataset of this id")
    de.add_argument("--logger", choices=LOGGERS, default="csv", help="experiment logger (csv)")
    de.set_defaults(func=demos)
