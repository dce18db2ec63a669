"""The run loop of an exploration: the collector a configuration describes, atomic
checkpoints, TorchRL logs, the summary and the pictures (``goexplore explore``).

A configuration is the dict stored in ``run.json``; :func:`build_collector` builds the
:class:`~torchrl_goexplore.explore.GoExploreCollector` it describes (also to resume),
:func:`run_exploration` runs it to its frame budget, committing a checkpoint every
``checkpoint_every`` iterations or ``checkpoint_seconds``.
"""

from __future__ import annotations

import json
import math
import signal
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.explore.checkpoint import save_collector
from torchrl_goexplore.loggers import make_logger
from torchrl_goexplore.progress import explore_postfix
from torchrl_goexplore.runs import CheckpointError, RunFolder, read_json
from torchrl_goexplore.tasks import Task, get_task, task_names

__all__ = [
    "RESUMABLE",
    "build_collector",
    "commit_checkpoint",
    "explore_task_names",
    "exploration_checkpoint",
    "replay_env_factory",
    "run_exploration",
    "run_task",
    "summarize",
    "validate_config",
]


def explore_task_names() -> tuple[str, ...]:
    """The tasks exploration runs on (the ``--cells`` choices)."""
    return tuple(n for n in task_names() if "explore" in get_task(n).systems)


def run_task(config: dict[str, Any]) -> Task:
    """The task of a run configuration (its ``cells`` entry).

    Raises:
        ValueError: not a task exploration runs on (naming the ones it does).
    """
    name = config["cells"]
    if name not in explore_task_names():
        raise ValueError(f"--cells must be one of {explore_task_names()}, got {name!r}")
    return get_task(name)


def validate_config(config: dict[str, Any]) -> None:
    """Refuses a run configuration whose env and cells do not go together, or bad counts.

    Raises:
        ValueError: naming the option and what it allows.

    Examples:
        >>> validate_config({"env": "ALE/Pong-v5", "cells": "montezuma"})
        Traceback (most recent call last):
        ...
        torchrl_goexplore.tasks.base.TaskError: --cells montezuma: MontezumaCells reads ...
    """
    run_task(config).check_env(config["env"])
    steps, per_iteration = config.get("steps"), config.get("cells_per_iteration")
    if steps and per_iteration and not 1 <= config.get("workers", 1) <= per_iteration:
        raise ValueError(
            f"--workers must be in 1..{per_iteration} (each worker explores at least one of "
            f"the --cells-per-iteration {per_iteration} cells), got {config['workers']}"
        )
    if config.get("address") is not None and config.get("backend") != "ray":
        raise ValueError("--address needs --backend ray")
    if config.get("worker_timeout") is not None and config["worker_timeout"] <= 0:
        raise ValueError(f"--worker-timeout must be > 0, got {config['worker_timeout']}")
    for key in ("log_every", "checkpoint_every"):
        if config.get(key) is not None and config[key] < 1:
            raise ValueError(f"--{key.replace('_', '-')} must be >= 1, got {config[key]}")
    if config.get("checkpoint_seconds") is not None and config["checkpoint_seconds"] <= 0:
        raise ValueError(f"--checkpoint-seconds must be > 0, got {config['checkpoint_seconds']}")


def build_collector(config: dict[str, Any]) -> GoExploreCollector:
    """Builds the collector that a run configuration describes (also used to resume): the
    task's env, cells, selection rule and representation schedule."""
    validate_config(config)
    task = run_task(config)
    return GoExploreCollector(
        task.explore_env(config),
        cell_repr=task.explore_cells(config),
        frames_per_batch=config["cells_per_iteration"] * config["steps"],
        steps=config["steps"],
        total_frames=config["frames"],
        frames_per_step=task.frames_per_step,
        num_workers=config["workers"],
        weights=task.selection(config),
        max_cells=config.get("max_cells"),
        dynamic=task.dynamic_representation(config),
        record_finished_min_score=task.record_finished_min_score,
        seed=config["seed"],
        backend=config.get("backend", "process"),
        worker_timeout=config.get("worker_timeout", 600.0),
        ray_address=config.get("address"),
    )


def summarize(collector: GoExploreCollector, config: dict[str, Any]) -> dict[str, Any]:
    """The figures of ``summary.json``."""
    stats = collector.stats()
    summary = {k: stats[k] for k in ("frames", "seconds", "frames_per_second", "cells")}
    summary.update(
        env=config["env"],
        cells_kind=config["cells"],
        seed=config["seed"],
        workers=config["workers"],
        max_score=stats["max_score"],
        max_cell_score=stats["max_cell_score"],
        refused_cells=stats["refused_cells"],
        archive_bytes=stats["archive_bytes"],
    )
    for key in ("rooms", "levels", "level_rooms", "representation"):
        if key in stats:
            summary[key] = stats[key]
    summary["score_milestones"] = collector.score_milestones
    if collector.representation_history:
        summary["representation_history"] = collector.representation_history
    task = run_task(config)
    summary.update(task.summary(collector.archive, collector.score_milestones, config))
    return summary


# Options a resumed run may change; every other option is fixed when the run starts.
RESUMABLE = (
    "frames",
    "workers",
    "backend",
    "address",
    "worker_timeout",
    "log_every",
    "checkpoint_every",
    "checkpoint_seconds",
    "stop_score",
    "logger",
)


def commit_checkpoint(
    collector: GoExploreCollector,
    config: dict[str, Any],
    run: RunFolder,
    status: str = "running",
) -> dict[str, Any]:
    """Commits archive, collector state, history and summary as one checkpoint."""
    summary = summarize(collector, config)
    summary["status"] = status
    summary["interrupted"] = status == "interrupted"

    def write(folder: Path) -> None:
        save_collector(collector, folder, config)
        (folder / "history.json").write_text(json.dumps(collector.history))
        (folder / "summary.json").write_text(json.dumps(summary, indent=1))

    run.commit(write)
    return summary


def run_exploration(
    collector: GoExploreCollector,
    config: dict[str, Any],
    run: RunFolder,
    minutes: float | None = None,
) -> dict:
    """Explores until the run's ``frames`` (or its ``stop_score``), or for ``minutes`` of
    this call, whichever first, committing checkpoints on the way and at the end; returns
    the summary, whose ``status`` is ``"finished"``, ``"stopped"`` (``minutes``) or
    ``"interrupted"`` (SIGTERM, Ctrl-C). A stopped or interrupted run continues with
    ``--resume``."""
    from torchrl_goexplore.plot import plot_progress

    run.own("logs")
    logger = make_logger(config.get("logger", "csv"), run.path, "logs")
    bar = tqdm(total=config["frames"], initial=collector.frames, unit="frame", unit_scale=True)
    status = "finished"
    # SIGTERM (a job scheduler's time limit) and a first Ctrl-C end the run after the
    # iteration in flight, with a checkpoint: the workers' draws then stand where the archive
    # does, so a resume continues bit-exactly; a second Ctrl-C stops at once
    stop = StopRequest()
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        if not run.has_checkpoint():
            commit_checkpoint(collector, config, run)
        deadline = math.inf if minutes is None else time.monotonic() + 60.0 * minutes
        try:
            status = _explore_loop(collector, config, run, logger, bar, stop, deadline)
        except KeyboardInterrupt:
            stop.requested = True
        if stop.requested:
            status = "interrupted"
        _log(logger, collector, collector.stats())
        summary = commit_checkpoint(collector, config, run, status)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        bar.close()
        collector.close()
    if collector.history:
        plot_progress(collector.history, run.child("progress.png"))
    task = run_task(config)
    task.draw_archive(collector.archive, config, run.child(task.archive_picture))
    print(json.dumps(summary))
    return summary


class StopRequest:
    """A signal handler that asks the run loop to stop after the iteration in flight.

    The first SIGTERM or SIGINT marks :attr:`requested`; a second SIGINT raises
    ``KeyboardInterrupt`` at once.

    Examples:
        >>> import signal
        >>> stop = StopRequest()
        >>> stop(signal.SIGTERM, None)
        >>> stop.requested
        True
    """

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum: int, frame: Any) -> None:
        if self.requested and signum == signal.SIGINT:
            raise KeyboardInterrupt
        self.requested = True


def _explore_loop(
    collector, config, run, logger, bar, stop_request: StopRequest, deadline: float
) -> str:
    """Iterates until the frames or the stop score (``"finished"``), the deadline
    (``"stopped"``) or a stop request."""
    last_checkpoint = time.monotonic()
    show_success = run_task(config).progress_postfix_success()
    for _ in collector:
        if stop_request.requested:
            break
        bar.update(collector.frames - bar.n)
        stats = collector.stats()
        bar.set_postfix(explore_postfix(stats, fetch=show_success))
        if collector.iterations % config["log_every"] == 0:
            _log(logger, collector, stats)
        due = collector.iterations % config["checkpoint_every"] == 0
        if due or time.monotonic() - last_checkpoint >= config["checkpoint_seconds"]:
            commit_checkpoint(collector, config, run)
            last_checkpoint = time.monotonic()
        done_score = collector.archive.done_score
        stop = config.get("stop_score")
        if stop is not None and done_score is not None and done_score >= stop:
            break
        if time.monotonic() >= deadline and collector.frames < config["frames"]:
            return "stopped"
    return "finished"


def _log(logger: Any, collector: GoExploreCollector, stats: dict[str, Any]) -> None:
    record = {
        k: stats[k]
        for k in ("frames", "cells", "max_score", "max_cell_score", "rooms", "levels")
        if k in stats
    }
    record["frames_per_second"] = stats["frames_per_second"]
    if "representation" in stats:
        record["w"], record["h"], record["d"] = stats["representation"]
    collector.history.append(record)
    for key, value in record.items():
        if value is not None and key != "frames":
            logger.log_scalar(key, float(value), step=collector.frames)


def exploration_checkpoint(run_dir: str | Path) -> tuple[Path, dict[str, Any]]:
    """The verified current checkpoint of an exploration run and the run's configuration.

    A folder written by :meth:`GoExploreCollector.save
    <torchrl_goexplore.explore.GoExploreCollector.save>` (``archive.npz`` and
    ``collector.json``, no checkpoints) is read as it is.

    Raises:
        CheckpointError: not a run, or no intact checkpoint (the message names the file).
    """
    run = RunFolder(run_dir, "explore")
    if run.path.is_file():
        raise CheckpointError(f"{run.path} is a file, not an exploration run's folder")
    if not run.path.is_dir():
        raise CheckpointError(f"{run.path} does not exist")
    if run.has_checkpoint():
        checkpoint = run.load_checkpoint()
    elif (run.path / "collector.json").is_file():
        checkpoint = run.path
    else:
        raise CheckpointError(
            f"{run.path} is not an exploration run (no checkpoints/ or collector.json there)"
        )
    state = read_json(checkpoint / "collector.json", required=("config",))
    return checkpoint, state["config"]


def replay_env_factory(config: dict[str, Any], obs_type: str) -> Any:
    """The env factory a run's demonstrations replay in (the task's)."""
    return run_task(config).replay_env(config, obs_type)
