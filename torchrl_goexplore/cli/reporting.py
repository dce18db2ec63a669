"""``goexplore video`` and ``goexplore report``: pictures and pages of run folders."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from torchrl_goexplore.options import count, count_or_zero, positive
from torchrl_goexplore.reporting.report import write_report
from torchrl_goexplore.reporting.video import (
    run_kind,
    video_of_archive,
    video_of_checkpoint,
    video_of_demo,
)
from torchrl_goexplore.runs import staged_file


def video(args: argparse.Namespace) -> dict[str, Any]:
    """``goexplore video``."""
    import torch

    torch.set_num_threads(1)
    if args.run is None and args.checkpoint is None:
        raise SystemExit("video needs RUN_DIR or --checkpoint DIR")
    try:
        kind = "robustify" if args.checkpoint else run_kind(args.run)
        if kind != "demos" and args.demo is not None:
            raise ValueError(f"--demo needs a `goexplore demos` folder, got a {kind} run")
        with staged_file(args.out, args.overwrite) as staging:
            if kind == "robustify":
                result = video_of_checkpoint(
                    args.checkpoint or args.run,
                    staging,
                    args.episodes,
                    args.max_steps,
                    args.seed,
                    args.deterministic,
                    args.fps,
                )
            elif kind == "demos":
                result = video_of_demo(args.run, staging, args.demo or 0, args.fps)
            else:
                result = video_of_archive(args.run, staging, args.cell, args.fps)
    except ValueError as err:
        raise SystemExit(f"goexplore video: {err}") from None
    result["out"] = str(args.out)
    print(json.dumps(result))
    return result


def _add_video(sub: Any) -> None:
    """Adds ``video`` to the ``goexplore`` sub-parsers."""
    vi = sub.add_parser("video", help="a video of a trajectory, a demonstration or a policy")
    vi.add_argument("run", nargs="?", help="an exploration, demos or robustify folder")
    vi.add_argument("--cell", default="BEST", help="exploration: BEST or a cell id")
    vi.add_argument("--demo", type=count_or_zero, default=None, help="demos: the demonstration (0)")
    vi.add_argument("--checkpoint", default=None, help="a robustify folder: play its policy")
    vi.add_argument("--episodes", type=count, default=1, help="policy episodes")
    vi.add_argument("--max-steps", type=count, default=5000, help="policy: steps per episode")
    vi.add_argument("--deterministic", action="store_true", help="policy: act with its mode")
    vi.add_argument("--seed", type=count_or_zero, default=12345, help="policy: env seed")
    vi.add_argument("--fps", type=positive, default=None, help="frames a second (real time)")
    vi.add_argument("--out", required=True, help="FILE.mp4, FILE.webm or FILE.gif")
    vi.add_argument("--overwrite", action="store_true", help="replace an existing --out file")
    vi.set_defaults(func=video)


def report(args: argparse.Namespace) -> Path:
    """``goexplore report``."""
    import torch

    torch.set_num_threads(1)
    try:
        out = write_report(
            args.run, args.out, not args.no_video, args.video_file, overwrite=args.overwrite
        )
    except ValueError as err:
        raise SystemExit(f"goexplore report: {err}") from None
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB)")
    return out


def _add_report(sub: Any) -> None:
    """Adds ``report`` to the ``goexplore`` sub-parsers."""
    re = sub.add_parser("report", help="one self-contained HTML page about a run folder")
    re.add_argument("run", help="an exploration, demos, robustify or evaluate folder")
    re.add_argument("--out", default=None, help="the page (default RUN/report.html)")
    re.add_argument("--overwrite", action="store_true", help="replace an existing page")
    re.add_argument("--no-video", action="store_true", help="leave the video out")
    re.add_argument(
        "--video-file",
        action="store_true",
        help="write the video next to the page (OUT.webm) instead of inside it",
    )
    re.set_defaults(func=report)


def add_commands(sub: Any) -> None:
    """Adds ``video`` and ``report`` to the ``goexplore`` sub-parsers."""
    _add_video(sub)
    _add_report(sub)
