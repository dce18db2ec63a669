"""``goexplore video`` and ``goexplore report``: pictures and pages of run folders."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from torchrl_goexplore.cli.args import positive
from torchrl_goexplore.reporting.report import write_report
from torchrl_goexplore.reporting.video import (
    run_kind,
    video_of_archive,
    video_of_checkpoint,
    video_of_demo,
)


def video(args: argparse.Namespace) -> dict[str, Any]:
    """``goexplore video``."""
    import torch

    torch.set_num_threads(1)
    if args.run is None and args.checkpoint is None:
        raise SystemExit("video needs RUN_DIR or --checkpoint DIR")
    try:
        kind = "robustify" if args.checkpoint else run_kind(args.run)
        if kind == "robustify":
            result = video_of_checkpoint(
                args.checkpoint or args.run,
                args.out,
                args.episodes,
                args.max_steps,
                args.seed,
                args.deterministic,
                args.fps,
            )
        elif kind == "demos":
            result = video_of_demo(args.run, args.out, args.demo or 0, args.fps)
        else:
            if args.demo is not None:
                raise ValueError("--demo needs a `goexplore demos` folder, got an exploration run")
            result = video_of_archive(args.run, args.out, args.cell, args.fps)
    except ValueError as err:
        raise SystemExit(str(err)) from None
    print(json.dumps(result))
    return result


def _add_video(sub: Any) -> None:
    """Adds ``video`` to the ``goexplore`` sub-parsers."""
    vi = sub.add_parser("video", help="a video of a trajectory, a demonstration or a policy")
    vi.add_argument("run", nargs="?", help="an exploration, demos or robustify folder")
    vi.add_argument("--cell", default="BEST", help="exploration: BEST or a cell id")
    vi.add_argument("--demo", type=int, default=None, help="demos: the demonstration (0)")
    vi.add_argument("--checkpoint", default=None, help="a robustify folder: play its policy")
    vi.add_argument("--episodes", type=int, default=1, help="policy episodes")
    vi.add_argument("--max-steps", type=int, default=5000, help="policy: steps per episode")
    vi.add_argument("--deterministic", action="store_true", help="policy: act with its mode")
    vi.add_argument("--seed", type=int, default=12345, help="policy: env seed")
    vi.add_argument("--fps", type=positive, default=None, help="frames a second (real time)")
    vi.add_argument("--out", required=True, help="FILE.mp4, FILE.webm or FILE.gif")
    vi.set_defaults(func=video)


def report(args: argparse.Namespace) -> Path:
    """``goexplore report``."""
    import torch

    torch.set_num_threads(1)
    try:
        out = write_report(args.run, args.out, not args.no_video, args.video_file)
    except ValueError as err:
        raise SystemExit(str(err)) from None
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB)")
    return out


def _add_report(sub: Any) -> None:
    """Adds ``report`` to the ``goexplore`` sub-parsers."""
    re = sub.add_parser("report", help="one self-contained HTML page about a run folder")
    re.add_argument("run", help="an exploration, demos, robustify or evaluate folder")
    re.add_argument("--out", default=None, help="the page (default RUN/report.html)")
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
