"""Fault injection: SIGKILL an exploration at random moments, resume it, count what was lost.

``python benchmarks/kill_resume.py --runs 20`` starts ``goexplore explore`` with frequent
wall-clock checkpoints and kills it ``--runs`` times with SIGKILL, cycling through three
moments: at a random time while it explores, while it writes a checkpoint (the staging
directory exists), and at a random time shortly after a resume starts (while it builds the
envs and loads the checkpoint). After each kill it checks what a resume will read (the
verified current checkpoint, its archive and state) and starts the resume; a resume counts as
succeeded when it goes on to commit a newer checkpoint (or, when the next kill comes during
its start, when it had not failed by then). The last resume runs to the end.

Printed (one JSON line): ``resumes_attempted``, ``resumes_succeeded``,
``cells_lost_beyond_interval`` (cells of a checkpoint committed before a kill that the
resumed state lacks: must be 0), ``frames_lost`` (frames logged before each kill beyond the
checkpoint the resume reads, summed), ``max_frames_lost``, the interval in frames, the kills
that came during a checkpoint write and the final run's frames.
"""

from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import torchrl_goexplore.tasks  # noqa: F401 - the tasks' selection rules, named in archive files
from torchrl_goexplore.archive import Archive
from torchrl_goexplore.runs import CheckpointError, RunFolder, read_json

MODES = ("random", "during_write", "startup")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=20, help="kills (each followed by a resume)")
    p.add_argument("--env", default="ALE/MontezumaRevenge-v5")
    p.add_argument("--cells", default="montezuma")
    p.add_argument("--checkpoint-seconds", type=float, default=1.5)
    p.add_argument("--cells-per-iteration", type=int, default=20)
    p.add_argument("--steps", type=int, default=50)
    p.add_argument("--max-wait", type=float, default=4.0, help="longest random wait (s)")
    p.add_argument("--timeout", type=float, default=120.0, help="per wait for a process (s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=None, help="run folder (a temporary one if not given)")
    args = p.parse_args(argv)
    if args.runs < 1:
        p.error(f"--runs must be >= 1, got {args.runs}")
    return args


def _command(args: argparse.Namespace, out: Path, resume: bool, frames: int) -> list[str]:
    base = [sys.executable, "-m", "torchrl_goexplore.cli", "explore"]
    if resume:
        return [*base, "--resume", str(out), "--frames", str(frames)]
    return [
        *base,
        "--env",
        args.env,
        "--cells",
        args.cells,
        "--frames",
        str(frames),
        "--seed",
        str(args.seed),
        "--out",
        str(out),
        "--cells-per-iteration",
        str(args.cells_per_iteration),
        "--steps",
        str(args.steps),
        "--log-every",
        "1",
        "--checkpoint-every",
        "1000000",
        "--checkpoint-seconds",
        str(args.checkpoint_seconds),
    ]


def _start(cmd: list[str], log: Path) -> subprocess.Popen:
    fh = open(log, "ab")
    return subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)


def _kill(proc: subprocess.Popen) -> None:
    try:
        os.killpg(proc.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass  # it had exited already (a failed resume: counted by the caller)
    proc.wait()


def _current_number(run: RunFolder) -> int:
    link = run.path / "checkpoint"
    try:
        return int(Path(os.readlink(link)).name)
    except (OSError, ValueError):
        return 0


def _committed(run: RunFolder) -> set[int]:
    """Cell keys of the current checkpoint (what a kill must not lose)."""
    if _current_number(run) == 0:
        return set()
    for _ in range(20):  # a commit may switch the link while we read: read again
        try:
            ckpt = (run.path / "checkpoint").resolve(strict=True)
            return set(Archive.load(ckpt / "archive.npz").cells.tolist())
        except (OSError, CheckpointError, ValueError):
            time.sleep(0.01)
    raise RuntimeError("could not read the current checkpoint before a kill")


def _wait_for(predicate, proc: subprocess.Popen, timeout: float) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.001)
    return False


def _writing(run: RunFolder) -> bool:
    store = run.path / "checkpoints"
    return any(p.name.startswith(".staging-") for p in store.iterdir())


def _cells_log(run: RunFolder) -> Path:
    return run.path / "logs" / "scalars" / "cells.csv"


def _log_stamp(run: RunFolder) -> tuple[int, int] | None:
    log = _cells_log(run)
    return (log.stat().st_size, log.stat().st_mtime_ns) if log.is_file() else None


def _logged_frames(run: RunFolder) -> int:
    log = _cells_log(run)
    if not log.is_file():
        return 0
    steps = [line.split(",", 1)[0] for line in log.read_text().splitlines() if "," in line]
    return int(max((float(s) for s in steps), default=0))


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    rng = random.Random(args.seed)
    out = Path(args.out or tempfile.mkdtemp(prefix="kill_resume_")) / "run"
    run = RunFolder(out, "explore")
    log = out.parent / "explore.log"
    frames_goal = 10**9  # the kills end the runs; the last resume gets a real target
    proc = _start(_command(args, out, resume=False, frames=frames_goal), log)
    before = 0
    last_stamp = None
    attempted = succeeded = during_write = 0
    cells_lost = frames_lost = max_lost = 0
    fps: list[float] = []
    try:
        for i in range(args.runs):
            mode = MODES[i % len(MODES)]
            started = time.monotonic()
            if mode == "startup":
                time.sleep(rng.uniform(0.05, 2.0))
                ok = proc.poll() in (None, 0)  # killed during its start: it had not failed
            else:
                ok = _wait_for(lambda b=before: _current_number(run) > b, proc, args.timeout)
                if mode == "random":
                    time.sleep(rng.uniform(0.0, args.max_wait))
            if i > 0:
                succeeded += int(ok)  # the resume started after the previous kill
            keys_before = _committed(run)
            if mode == "during_write":
                caught = _wait_for(lambda: _writing(run), proc, args.timeout)
                during_write += int(caught)
            elapsed = time.monotonic() - started
            _kill(proc)
            # a process killed before it logged anything explored nothing: the rows in the log
            # are the previous process's, already counted at the previous kill
            stamp = _log_stamp(run)
            reached = _logged_frames(run) if stamp != last_stamp else 0
            last_stamp = stamp
            chosen = run.load_checkpoint()
            state = read_json(chosen / "collector.json", required=("collector", "config"))
            restored_frames = int(state["collector"]["frames"])
            restored = set(Archive.load(chosen / "archive.npz").cells.tolist())
            cells_lost += len(keys_before - restored)
            lost = max(0, reached - restored_frames)
            frames_lost += lost
            max_lost = max(max_lost, lost)
            if state["collector"]["seconds"] > 0:
                fps.append(state["collector"]["frames"] / state["collector"]["seconds"])
            attempted += 1
            print(
                f"kill {i + 1}/{args.runs} ({mode}, after {elapsed:.2f} s): logged {reached} "
                f"frames, checkpoint {chosen.name} holds {restored_frames}, lost {lost}",
                file=sys.stderr,
            )
            final = i == args.runs - 1
            target = restored_frames + 20_000 if final else frames_goal
            proc = _start(_command(args, out, resume=True, frames=target), log)
            before = _current_number(run)
    except BaseException:
        _kill(proc)  # an error here must not leave a run exploring for 10^9 frames
        raise
    code = proc.wait(timeout=args.timeout * 5)
    summary = read_json(out / "summary.json")
    if code == 0 and summary.get("status") == "finished":
        succeeded += 1
    per_second = sum(fps) / len(fps) if fps else 0.0
    result = {
        "benchmark": "kill_resume",
        "env": args.env,
        "resumes_attempted": attempted,
        "resumes_succeeded": succeeded,
        "cells_lost_beyond_interval": cells_lost,
        "frames_lost": frames_lost,
        "max_frames_lost": max_lost,
        "checkpoint_seconds": args.checkpoint_seconds,
        "interval_frames": round(per_second * args.checkpoint_seconds),
        "kills_during_checkpoint_write": during_write,
        "final_exit_code": code,
        "final_frames": summary.get("frames"),
        "final_cells": summary.get("cells"),
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
