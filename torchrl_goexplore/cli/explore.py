"""``goexplore explore`` and ``goexplore plot``: the options of an exploration run.

The run itself (collector, checkpoints, logs, summary) is
:mod:`torchrl_goexplore.explore.run`; this module turns the command line into its
configuration, checks it, and refuses options that a resume may not change.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from torchrl_goexplore.collectors.workers import BACKENDS
from torchrl_goexplore.explore.checkpoint import restore_collector
from torchrl_goexplore.explore.run import (
    RESUMABLE,
    build_collector,
    exploration_checkpoint,
    explore_task_names,
    run_exploration,
    run_task,
    validate_config,
)
from torchrl_goexplore.loggers import LOGGERS
from torchrl_goexplore.options import count, count_or_zero, positive
from torchrl_goexplore.runs import (
    CheckpointError,
    RunFolder,
    RunFolderError,
    check_writable,
    read_json,
    staged_file,
    trim_csv_logs,
)
from torchrl_goexplore.tasks import TaskError, get_task


def _check_task_flags(args: argparse.Namespace, cells: str) -> None:
    """Refuses the options of a task other than ``cells``' (naming the task they need)."""
    for name in explore_task_names():
        if name == cells:
            continue
        for dest in get_task(name).explore_flags():
            if (
                getattr(args, dest, None) is not None
                and dest not in get_task(cells).explore_flags()
            ):
                flag = "--" + dest.replace("_", "-")
                raise SystemExit(f"{flag} needs --cells {name}, got --cells {cells}")


def new_run_config(args: argparse.Namespace) -> dict[str, Any]:
    """Every option of a new exploration run (stored in ``run.json``; resume reads it back):
    the generic ones and the task's (:meth:`~torchrl_goexplore.tasks.Task.explore_options`)."""
    if not (args.env and args.cells and args.out and args.frames):
        raise SystemExit("explore needs --env, --cells, --frames and --out (or --resume DIR)")
    task = run_task({"cells": args.cells})
    _check_task_flags(args, args.cells)
    config = {
        "env": args.env,
        "cells": args.cells,
        "frames": args.frames,
        "seed": 0 if args.seed is None else args.seed,
        "workers": args.workers or 1,
        "backend": args.backend or "process",
        "address": args.address,
        "worker_timeout": args.worker_timeout or 600.0,
        "cells_per_iteration": args.cells_per_iteration or task.cells_per_iteration,
        "steps": args.steps or task.steps,
        "end_on_life_loss": task.end_on_life_loss()
        if args.keep_lives is None
        else not args.keep_lives,
        "max_cells": args.max_cells,
        "log_every": args.log_every or 5,
        "checkpoint_every": args.checkpoint_every or 100,
        "checkpoint_seconds": 60.0 if args.checkpoint_seconds is None else args.checkpoint_seconds,
        "stop_score": args.stop_score,
        "logger": args.logger or "csv",
    }
    try:
        config.update(task.explore_options(args))
    except TaskError as err:
        raise SystemExit(str(err)) from None
    return config


def _fixed_options(args: argparse.Namespace, cells: str) -> dict[str, tuple[str, Any]]:
    """The fixed options given on the command line: option -> (config key, config value)."""
    given = {}
    for opt in ("env", "cells", "seed", "cells_per_iteration", "steps", "max_cells"):
        if getattr(args, opt) is not None:
            given[opt] = (opt, getattr(args, opt))
    if args.keep_lives is not None:
        given["keep_lives / end_on_life_loss"] = ("end_on_life_loss", not args.keep_lives)
    for dest, key in get_task(cells).explore_flags().items():
        if getattr(args, dest, None) is not None:
            given[dest] = (key, getattr(args, dest))
    return given


def _check_resume_options(args: argparse.Namespace, config: dict[str, Any], run: Path) -> None:
    if args.out is not None or args.overwrite:
        raise SystemExit(f"--resume {run} continues that folder: drop --out / --overwrite")
    _check_task_flags(args, config["cells"])
    for opt, (key, value) in _fixed_options(args, config["cells"]).items():
        stored: Any = config
        for part in key.split("."):
            stored = stored.get(part) if isinstance(stored, dict) else None
        if stored != value:
            flag = "--" + opt.replace("_", "-")
            raise SystemExit(
                f"{flag} cannot change on resume: the run in {run} was started with "
                f"{key}={stored!r}; a resume may change only "
                + ", ".join("--" + k.replace("_", "-") for k in RESUMABLE)
            )


@contextlib.contextmanager
def _one_line(command: str) -> Iterator[None]:
    """A value the options' checks or the collector's constructor refuse: one line."""
    try:
        yield
    except ValueError as err:
        raise SystemExit(f"goexplore {command}: {err}") from None


def _warn_resources(config: dict[str, Any]) -> None:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    workers = config["workers"]
    if workers > 1:  # each worker builds its envs first: say why nothing moves for a while
        print(f"starting {workers} {config['backend']} workers ...", file=sys.stderr, flush=True)
    if workers <= (cores or 1):
        return
    envs = config["cells_per_iteration"] / workers
    estimate = workers * (WORKER_BASE_MB + WORKER_ENV_MB * envs) / 1024
    print(
        f"warning: --workers {workers} is more than the {cores} cores here: the workers share "
        f"the cores (no faster than {cores}) and hold about {estimate:.1f} GB of memory "
        f"({WORKER_BASE_MB} MB + {WORKER_ENV_MB} MB an env each)",
        file=sys.stderr,
    )


def explore(args: argparse.Namespace) -> dict[str, Any]:
    import torch

    # the emulators are single-threaded and the tensors small: extra torch threads only
    # compete with the emulator (and with other workers) for the cores
    torch.set_num_threads(1)
    if args.resume:
        return _resume(args)
    with _one_line("explore"):
        config = new_run_config(args)
        validate_config(config)
    run = RunFolder(args.out, "explore")
    check_writable(run.path, "explore", args.overwrite)
    _warn_resources(config)
    # the collector first: its workers (a Ray cluster's address) and env are checked before
    # anything is written, so a failed start leaves --out free for the retry
    with _one_line("explore"):
        collector = build_collector(config)
    try:
        run.create(overwrite=args.overwrite)
        with run.lock():
            if args.overwrite:
                run.clear()
            run.write_config(config)
            return run_exploration(collector, config, run, args.minutes)
    finally:
        collector.close()


def _resume(args: argparse.Namespace) -> dict[str, Any]:
    run = RunFolder(args.resume, "explore")
    if not (run.path / "run.json").is_file():
        raise SystemExit(f"--resume {run.path}: no run there (no run.json)")
    with run.lock():
        config = run.read_config()
        _check_resume_options(args, config, run.path)
        checkpoint = run.load_checkpoint() if run.has_checkpoint() else None
        done = 0
        if checkpoint is not None:
            state = read_json(checkpoint / "collector.json", required=("collector",))
            done = int(state["collector"].get("frames", 0))
        target = config["frames"] if args.frames is None else args.frames
        if done >= target:
            print(
                f"{run.path}: {done} frames done, at or beyond --frames {target}: nothing to do "
                "(the run is left as it is)"
            )
            return {"frames": done, "nothing_to_do": True}
        for key in RESUMABLE:
            if getattr(args, key, None) is not None:
                config[key] = getattr(args, key)
        with _one_line("explore"):
            validate_config(config)
            _warn_resources(config)
            collector = build_collector(config)
        try:
            run.write_config(config)
            if checkpoint is not None:
                restore_collector(collector, checkpoint)
                history_file = checkpoint / "history.json"
                collector.history = read_json(history_file, expect=list)
            trim_csv_logs(run.path / "logs", collector.frames)
            return run_exploration(collector, config, run, args.minutes)
        finally:
            collector.close()


def _history_of(path: Path) -> tuple[str, list[dict[str, Any]]]:
    """A run's label and history: an exploration or policy-based run's folder (labelled
    with its seed) or a saved ``history.json`` (labelled with its file name)."""
    if path.is_file():
        history = read_json(path, expect=list)
        label = path.stem
    elif (path / "checkpoint.pt").exists():  # a learning run's: policy-based Go-Explore's
        from torchrl_goexplore.policy_explore.checkpoint import load_policy_checkpoint

        state = load_policy_checkpoint(path)
        history = state["history"]
        label = f"{path.name} (seed {state['config'].get('seed')})"
    else:
        checkpoint, config = exploration_checkpoint(path)
        history = read_json(checkpoint / "history.json", expect=list)
        label = f"{path.name} (seed {config.get('seed')})"
    if not history:
        raise CheckpointError(f"{path}: no history records to plot")
    return label, history


def plot(args: argparse.Namespace) -> None:
    from torchrl_goexplore.archive import Archive
    from torchrl_goexplore.plot import plot_compared_runs, plot_progress

    if args.out is not None:
        try:
            histories = dict(_history_of(Path(run)) for run in args.run)
            with staged_file(args.out, args.overwrite) as staging:
                plot_compared_runs(histories, staging)
        except (CheckpointError, RunFolderError) as err:
            raise SystemExit(f"goexplore plot: {err}") from None
        print(f"wrote {args.out} ({len(histories)} runs)")
        return
    if len(args.run) != 1:
        raise SystemExit("goexplore plot: one run redraws its pictures; several need --out")
    out = Path(args.run[0])
    checkpoint, config = exploration_checkpoint(out)
    task = run_task(config)
    history = json.loads((checkpoint / "history.json").read_text())
    plot_progress(history, out / "progress.png")
    archive = Archive.load(checkpoint / "archive.npz", fields_fn=task.explore_cells(config).decode)
    task.draw_archive(archive, config, out / task.archive_picture)
    print(f"wrote pictures under {out}")


# Measured on Montezuma's Revenge (proportional set size of the worker processes, 100 cells
# an iteration): 341 MB with 50 envs a worker, 294 MB with 25, i.e. ~250 MB + ~1.9 MB an env.
WORKER_BASE_MB, WORKER_ENV_MB = 250, 1.9


def add_commands(sub: Any) -> None:
    """Adds ``explore`` and ``plot`` to the ``goexplore`` sub-parsers."""
    ex = sub.add_parser("explore", help="run (or resume) the exploration phase")
    ex.add_argument(
        "--env", help="ALE/<Game>-v5, FetchPickAndPlace-v4, PointMaze_Large-v3, AntMaze_UMaze-v5"
    )
    ex.add_argument(
        "--cells",
        choices=explore_task_names(),
        help="the task, named by its cells: "
        + "; ".join(f"{n}: {get_task(n).description}" for n in explore_task_names()),
    )
    ex.add_argument("--frames", type=count, help="frames to run (env steps for robotics)")
    ex.add_argument("--seed", type=count_or_zero, default=None, help="seed (0)")
    ex.add_argument("--out", help="output folder (must be empty, or see --overwrite)")
    ex.add_argument("--overwrite", action="store_true", help="replace the run already in --out")
    ex.add_argument("--workers", type=count, default=None, help="exploration workers (1)")
    ex.add_argument(
        "--backend",
        choices=BACKENDS,
        default=None,
        help="where workers run: local processes (default) or Ray actors ('ray' extra)",
    )
    ex.add_argument(
        "--address",
        default=None,
        help="with --backend ray: the cluster to join ('auto', 'ray://HOST:10001'); "
        "default: a local Ray instance",
    )
    ex.add_argument(
        "--worker-timeout",
        type=positive,
        default=None,
        help="seconds to wait for a worker's iteration before failing (600)",
    )
    ex.add_argument(
        "--resume",
        help="continue the run saved in this folder with the options it was started with; "
        "only " + ", ".join("--" + k.replace("_", "-") for k in RESUMABLE) + " may change",
    )
    ex.add_argument(
        "--cells-per-iteration", type=count, default=None, help="K (100 Atari, 16 robotics)"
    )
    ex.add_argument("--steps", type=count, default=None, help="L (100 Atari, 30 robotics)")
    lives = ex.add_mutually_exclusive_group()
    lives.add_argument(
        "--keep-lives",
        dest="keep_lives",
        action="store_const",
        const=True,
        default=None,
        help="do not end episodes on a lost life (the default with --cells pitfall)",
    )
    lives.add_argument(
        "--end-on-life-loss",
        dest="keep_lives",
        action="store_const",
        const=False,
        help="end episodes on a lost life (the default except with --cells pitfall)",
    )
    ex.add_argument("--max-cells", type=count, default=None, help="cap on archive cells")
    for name in explore_task_names():
        get_task(name).add_explore_arguments(ex)
    ex.add_argument(
        "--minutes",
        type=positive,
        default=None,
        help="stop after this many minutes of this call, with a checkpoint (--resume goes on)",
    )
    ex.add_argument(
        "--stop-score",
        type=float,
        default=None,
        help="stop once an episode ends with this score (1 = first success on Fetch)",
    )
    ex.add_argument("--log-every", type=count, default=None, help="iterations between logs (5)")
    ex.add_argument(
        "--checkpoint-every",
        type=count,
        default=None,
        help="iterations between checkpoints (100)",
    )
    ex.add_argument(
        "--checkpoint-seconds",
        type=positive,
        default=None,
        help="seconds between checkpoints (60): a kill loses at most this much",
    )
    ex.add_argument("--logger", choices=LOGGERS, default=None, help="experiment logger (csv)")
    ex.set_defaults(func=explore)
    pl = sub.add_parser("plot", help="redraw the pictures of a run, or compare runs")
    pl.add_argument(
        "run", nargs="+", help="a run folder (with --out: run folders or history.json files)"
    )
    pl.add_argument(
        "--out",
        metavar="PNG",
        default=None,
        help="draw one picture comparing the runs (each curve, their median and range) "
        "instead of redrawing a run's pictures",
    )
    pl.add_argument("--overwrite", action="store_true", help="replace the --out picture")
    pl.set_defaults(func=plot)
