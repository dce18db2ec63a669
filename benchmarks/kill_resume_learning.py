"""Fault injection for the learning runs: SIGKILL robustify or policy-explore, resume, count.

``python benchmarks/kill_resume_learning.py --command robustify --runs 20`` trains on a
corridor demonstration (``--command policy-explore``: a tiny policy-based run on
Montezuma's Revenge) with a checkpoint every ``--checkpoint-seconds`` and kills it
``--runs`` times with SIGKILL, cycling through three moments as
``benchmarks/kill_resume.py`` does for exploration: a random time while it trains, while a
checkpoint is being written (the staging directory exists), and shortly after a resume
starts. After each kill it reads the verified current checkpoint (what a resume reads),
compares its frames with the frames the logs reached, and resumes. The last resume trains
to a real target.

Printed (one JSON line): ``resumes_attempted``, ``resumes_succeeded``, ``frames_lost``
(summed, beyond each checkpoint), ``max_frames_lost``, ``interval_frames`` (frames one
checkpoint interval holds), ``max_lost_intervals``, the kills during a checkpoint write,
``duplicate_log_rows`` (rows of the final logs whose step is not above the one before: must
be 0) and the final run's exit code and frames.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from torchrl_goexplore.data import ArchiveTrajectory, DemoBuffer, replay_demonstration
from torchrl_goexplore.envs.toy import CodeCorridorEnv
from torchrl_goexplore.runs import RunFolder

# the process handling of the exploration benchmark beside this file
sys.path.insert(0, str(Path(__file__).parent))
from kill_resume import _current_number, _kill, _start, _wait_for, _writing  # noqa: E402

MODES = ("random", "during_write", "startup")
LOGS = {"robustify": "robustify", "policy-explore": "policy_explore"}


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--command", choices=sorted(LOGS), default="robustify")
    p.add_argument("--runs", type=int, default=20, help="kills (each followed by a resume)")
    p.add_argument("--checkpoint-seconds", type=float, default=1.0)
    p.add_argument("--max-wait", type=float, default=3.0, help="longest random wait (s)")
    p.add_argument("--timeout", type=float, default=180.0, help="per wait for a process (s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="working folder (a temporary one if not given)")
    args = p.parse_args(argv)
    if args.runs < 1:
        p.error(f"--runs must be >= 1, got {args.runs}")
    return args


def corridor_demos(folder: Path) -> Path:
    """A demonstrations folder of the corridor's code (what ``goexplore demos`` writes)."""
    env_fn = lambda: CodeCorridorEnv(length=8)  # noqa: E731
    code = env_fn().code.copy()
    rewards = np.zeros(len(code))
    rewards[-1] = 1.0
    demo = replay_demonstration(env_fn, ArchiveTrajectory(code, rewards, 1.0), snapshot_every=1)
    buffer = DemoBuffer(len(demo), scratch_dir=folder / "scratch")
    buffer.add_demo(demo, "corridor")
    buffer.save(folder / "buffer")
    report = {"exploration": {"env": "corridor", "cells": "corridor", "corridor": {"length": 8}}}
    (folder / "report.json").write_text(json.dumps(report))
    return folder


def _command(args: argparse.Namespace, out: Path, demos: Path | None, frames: int | None):
    base = [sys.executable, "-m", "torchrl_goexplore.cli", args.command]
    budget = ["--frames", str(frames)] if frames else ["--minutes", "600"]
    if _current_number(RunFolder(out, args.command)) > 0:
        return [*base, "--resume", str(out), *budget]
    interval = ["--checkpoint-seconds", str(args.checkpoint_seconds)]
    if args.command == "robustify":
        small = ["--num-envs", "4", "--sil-envs", "1", "--rollout-len", "32"]
        return [*base, "--demos", str(demos), "--out", str(out), *budget, *interval, *small]
    game = ["--env", "ALE/MontezumaRevenge-v5", "--cells", "montezuma", "--quiet"]
    tiny = ["--num-envs", "2", "--rollout-len", "16", "--hidden", "8", "--widths", "2,2,2"]
    return [*base, *game, "--out", str(out), *budget, *interval, *tiny]


def _checkpoint_frames(run: RunFolder) -> int:
    state = torch.load(run.load_checkpoint() / "checkpoint.pt", weights_only=True)
    return int(state["counters"]["frames"])


def _log_rows(run: RunFolder, command: str) -> list[list[float]]:
    return [
        [float(line.split(",", 1)[0]) for line in csv.read_text().splitlines() if "," in line]
        for csv in sorted((run.path / LOGS[command]).rglob("*.csv"))
    ]


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    rng = random.Random(args.seed)
    work = Path(args.out or tempfile.mkdtemp(prefix="kill_resume_learning_"))
    work.mkdir(parents=True, exist_ok=True)
    demos = corridor_demos(work / "demos") if args.command == "robustify" else None
    out = work / "run"
    run = RunFolder(out, args.command)
    log = work / "train.log"
    proc = _start(_command(args, out, demos, None), log)
    before = 0
    attempted = succeeded = during_write = frames_lost = max_lost = 0
    last_reached = -1
    rates: list[float] = []
    try:
        for i in range(args.runs):
            mode = MODES[i % len(MODES)]
            started = time.monotonic()
            if mode == "startup":
                time.sleep(rng.uniform(0.05, 2.0))
                ok = proc.poll() in (None, 0)
            else:
                ok = _wait_for(lambda b=before: _current_number(run) > b, proc, args.timeout)
                if mode == "random":
                    time.sleep(rng.uniform(0.0, args.max_wait))
            if i > 0:
                succeeded += int(ok)
            if mode == "during_write":
                during_write += int(_wait_for(lambda: _writing(run), proc, args.timeout))
            _kill(proc)
            reached = max((max(rows) for rows in _log_rows(run, args.command) if rows), default=0)
            restored = _checkpoint_frames(run)
            # a process killed before it logged a row trained nothing: the rows are the
            # previous process's, counted at the previous kill
            lost = max(0, int(reached) - restored) if reached != last_reached else 0
            last_reached = reached
            frames_lost += lost
            max_lost = max(max_lost, lost)
            summary = json.loads((out / "summary.json").read_text())
            if summary.get("seconds"):
                rates.append(summary["frames"] / summary["seconds"])
            attempted += 1
            print(
                f"kill {i + 1}/{args.runs} ({mode}, after {time.monotonic() - started:.2f} s): "
                f"logged {int(reached)} frames, the checkpoint holds {restored}, lost {lost}",
                file=sys.stderr,
            )
            final = i == args.runs - 1
            target = restored + 2_000 if final else None
            proc = _start(_command(args, out, demos, target), log)
            before = _current_number(run)
    except BaseException:
        _kill(proc)
        raise
    code = proc.wait(timeout=args.timeout * 5)
    succeeded += int(code == 0)
    rows = _log_rows(run, args.command)
    duplicates = sum(sum(1 for a, b in zip(r, r[1:]) if b <= a) for r in rows)
    interval = float(np.mean(rates)) * args.checkpoint_seconds if rates else 0.0
    result = {
        "benchmark": "kill_resume_learning",
        "command": args.command,
        "resumes_attempted": attempted,
        "resumes_succeeded": succeeded,
        "frames_lost": frames_lost,
        "max_frames_lost": max_lost,
        "interval_frames": round(interval),
        "max_lost_intervals": round(max_lost / interval, 2) if interval else None,
        "kills_during_checkpoint_write": during_write,
        "duplicate_log_rows": duplicates,
        "final_exit_code": code,
        "final_frames": _checkpoint_frames(run),
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
