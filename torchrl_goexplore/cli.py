"""The ``goexplore`` command line.

``goexplore explore --env ALE/MontezumaRevenge-v5 --cells montezuma --frames 12000000 --seed 0
--out runs/mr0 [--workers W]`` runs the exploration phase and leaves in ``--out``: the
checkpoint (``archive.npz``, ``collector.json``), TorchRL CSV logs (``logs/``),
``summary.json``, ``progress.png`` and, for Atari domain cells, ``rooms.png``.
``goexplore explore --resume runs/mr0 --frames N`` continues a stopped run up to N frames.
``goexplore plot runs/mr0`` redraws the pictures. ``goexplore demos`` extracts
demonstrations; ``goexplore robustify`` and ``goexplore evaluate`` are in
:mod:`torchrl_goexplore.robustify.commands`.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from torchrl_goexplore.archive import ArchiveError, SelectionWeights
from torchrl_goexplore.cells import (
    DONE_CELL,
    CellRepresentation,
    DownscaleCells,
    FetchCells,
    MontezumaCells,
    PitfallCells,
)
from torchrl_goexplore.cells.domain import MontezumaSelectionWeights
from torchrl_goexplore.collectors import DynamicRepresentationConfig, GoExploreCollector
from torchrl_goexplore.collectors.workers import BACKENDS, WorkerError
from torchrl_goexplore.envs import (
    AtariExploreEnvFactory,
    FetchExploreEnvFactory,
    is_atari,
    is_robotics,
)
from torchrl_goexplore.extras import run_command
from torchrl_goexplore.loggers import LOGGERS, log_demos_report, make_logger
from torchrl_goexplore.policy_explore.commands import add_commands as add_policy_explore_commands
from torchrl_goexplore.progress import explore_postfix
from torchrl_goexplore.runs import (
    CheckpointError,
    RunFolder,
    RunFolderError,
    read_json,
    trim_csv_logs,
)

CELLS = ("montezuma", "pitfall", "downscaled", "fetch")

# The paper recomputes the downscaling every 10M steps of runs billions of frames long; in a
# 12M-frame run that schedule never refines the first, ~24-cell representation (measured:
# best score 0 on Montezuma's Revenge). Every 250k steps it reached 2,600 by 4.6M frames.
RECOMPUTE_EVERY_STEPS = 250_000

# Pitfall cells of new runs: room, x and y on a 16-pixel grid and the spare lives (see
# PitfallCells). Runs saved without "pitfall_cells" in their config used
# LEGACY_PITFALL_CELLS (no lives), and their archives decode with it.
PITFALL_CELLS = {"x_repeat": 1, "lives": True}
LEGACY_PITFALL_CELLS = {"x_repeat": 1, "lives": False}
# Montezuma cells of new runs: x read on a screen twice as wide, as the paper's cells (12M
# frames, seeds 0-2: median best score 7,100 against 5,700 with 16-pixel columns). Runs
# saved without "montezuma_cells" in their config used 16-pixel-wide cells.
MONTEZUMA_X_REPEAT = MontezumaCells().x_repeat  # 2
LEGACY_MONTEZUMA_CELLS = {"x_repeat": 1, "lives": False}


def default_end_on_life_loss(cells: str) -> bool:
    """Whether exploration ends an episode on a lost life, unless the command line says.

    Pitfall keeps its lives, as in the paper's exploration phase (an episode ends at game
    over): a lost life respawns the player at the left edge of the same room, which is one
    of the ways to the rooms on the left; ending the episode there cuts those paths. The
    other games end on the first lost life.

    Examples:
        >>> default_end_on_life_loss("pitfall"), default_end_on_life_loss("montezuma")
        (False, True)
    """
    return cells != "pitfall"


def pitfall_cells(config: dict[str, Any]) -> PitfallCells:
    """The :class:`PitfallCells` of a run configuration (legacy ones for older runs).

    Examples:
        >>> pitfall_cells({"pitfall_cells": PITFALL_CELLS}).fields
        ('lives', 'room', 'x', 'y')
        >>> pitfall_cells({}).fields
        ('room', 'x', 'y')
    """
    return PitfallCells(**config.get("pitfall_cells", LEGACY_PITFALL_CELLS))


def montezuma_cells(config: dict[str, Any]) -> MontezumaCells:
    """The :class:`MontezumaCells` of a run configuration (older runs: 16-pixel columns).

    Examples:
        >>> montezuma_cells({"montezuma_cells": {"lives": True}}).fields
        ('lives', 'level', 'room', 'keys', 'x', 'y')
        >>> montezuma_cells({}).x_repeat
        1
    """
    return MontezumaCells(**config.get("montezuma_cells", LEGACY_MONTEZUMA_CELLS))


def validate_config(config: dict[str, Any]) -> None:
    """Refuses a run configuration whose env and cells do not go together, or bad counts.

    Raises:
        ValueError: naming the option and what it allows.

    Examples:
        >>> validate_config({"env": "ALE/Pong-v5", "cells": "montezuma"})
        Traceback (most recent call last):
        ...
        ValueError: --cells montezuma: MontezumaCells reads the memory layout of ...
    """
    env_id, cells = config["env"], config["cells"]
    if cells not in CELLS:
        raise ValueError(f"--cells must be one of {CELLS}, got {cells!r}")
    if cells == "fetch" and not is_robotics(env_id):
        raise ValueError(f"--cells fetch needs a Fetch env (FetchPickAndPlace-v4), got {env_id}")
    if cells != "fetch" and not is_atari(env_id):
        raise ValueError(f"--cells {cells} needs an ALE env (ALE/...-v5), got {env_id}")
    domain = {"montezuma": MontezumaCells, "pitfall": PitfallCells}.get(cells)
    if domain is not None:
        try:
            domain.check_env(env_id)
        except ValueError as err:
            raise ValueError(f"--cells {cells}: {err}") from None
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
    """Builds the collector that a run configuration describes (also used to resume)."""
    validate_config(config)
    env_id, cells = config["env"], config["cells"]
    dynamic = None
    cell_repr: CellRepresentation
    if cells == "fetch":
        env_fn: Any = FetchExploreEnvFactory(
            env_id, seed=config["seed"], max_episode_steps=config["max_episode_steps"]
        )
        cell_repr = FetchCells(grid=config.get("fetch_grid") or 0.08)
        weights = SelectionWeights()
        frames_per_step = 1
    else:
        obs_type = "grayscale" if cells == "downscaled" else "ram"
        env_fn = AtariExploreEnvFactory(
            env_id, obs_type=obs_type, end_on_life_loss=config["end_on_life_loss"]
        )
        frames_per_step = 4
        if cells == "montezuma":
            cell_repr = montezuma_cells(config)
            rule = SelectionWeights if config["generic_weights"] else MontezumaSelectionWeights
            weights = rule(reset_on_improve=True)
        elif cells == "pitfall":
            cell_repr = pitfall_cells(config)
            weights = SelectionWeights()
        else:
            cell_repr = DownscaleCells(1, 1, 2)
            weights = SelectionWeights()
            defaults = DynamicRepresentationConfig()
            dynamic = DynamicRepresentationConfig(
                first_recompute_steps=config.get("recompute_first")
                or defaults.first_recompute_steps,
                recompute_interval_steps=config.get("recompute_every") or RECOMPUTE_EVERY_STEPS,
                max_cells=config.get("recompute_cells") or defaults.max_cells,
            )
    return GoExploreCollector(
        env_fn,
        cell_repr=cell_repr,
        frames_per_batch=config["cells_per_iteration"] * config["steps"],
        steps=config["steps"],
        total_frames=config["frames"],
        frames_per_step=frames_per_step,
        num_workers=config["workers"],
        weights=weights,
        max_cells=config.get("max_cells"),
        dynamic=dynamic,
        record_finished_min_score=1.0 if cells == "fetch" else None,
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
    if config["cells"] == "fetch":
        archive = collector.archive
        done = archive.cells == DONE_CELL
        success = bool(done.any() and archive.score[done].max() >= 1)
        summary["success"] = success
        summary["successful_trajectories"] = int(len(archive.finished["entry"]))
        if success:
            row = archive.row(DONE_CELL)
            summary["success_length"] = int(archive.length[row])
            summary["success_found_at_steps"] = next(
                frames for frames, score in collector.score_milestones if score >= 1
            )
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
# Measured on Montezuma's Revenge (proportional set size of the worker processes, 100 cells
# an iteration): 341 MB with 50 envs a worker, 294 MB with 25, i.e. ~250 MB + ~1.9 MB an env.
WORKER_BASE_MB, WORKER_ENV_MB = 250, 1.9


def new_run_config(args: argparse.Namespace) -> dict[str, Any]:
    """Every option of a new exploration run (stored in ``run.json``; resume reads it back)."""
    if not (args.env and args.cells and args.out and args.frames):
        raise SystemExit("explore needs --env, --cells, --frames and --out (or --resume DIR)")
    fetch = args.cells == "fetch"
    config = {
        "env": args.env,
        "cells": args.cells,
        "frames": args.frames,
        "seed": 0 if args.seed is None else args.seed,
        "workers": args.workers or 1,
        "backend": args.backend or "process",
        "address": args.address,
        "worker_timeout": args.worker_timeout or 600.0,
        "cells_per_iteration": args.cells_per_iteration or (16 if fetch else 100),
        "steps": args.steps or (30 if fetch else 100),
        "end_on_life_loss": default_end_on_life_loss(args.cells)
        if args.keep_lives is None
        else not args.keep_lives,
        "generic_weights": bool(args.generic_weights),
        "max_episode_steps": args.max_episode_steps or 300,
        "max_cells": args.max_cells,
        "fetch_grid": args.fetch_grid,
        "recompute_first": args.recompute_first,
        "recompute_every": args.recompute_every,
        "recompute_cells": args.recompute_cells,
        "log_every": args.log_every or 5,
        "checkpoint_every": args.checkpoint_every or 100,
        "checkpoint_seconds": 60.0 if args.checkpoint_seconds is None else args.checkpoint_seconds,
        "stop_score": args.stop_score,
        "logger": args.logger or "csv",
    }
    if args.cells == "pitfall":
        config["pitfall_cells"] = dict(PITFALL_CELLS)
    if args.cells == "montezuma":
        x_repeat = MONTEZUMA_X_REPEAT if args.x_repeat is None else args.x_repeat
        if not 1 <= x_repeat <= 16:
            raise SystemExit(f"--x-repeat must be in 1..16 (the grid), got {x_repeat}")
        config["montezuma_cells"] = {"x_repeat": x_repeat, "lives": bool(args.cell_lives)}
    elif args.cell_lives or args.x_repeat is not None:
        raise SystemExit(
            f"--cell-lives and --x-repeat need --cells montezuma, got --cells {args.cells}"
        )
    return config


def _fixed_options(args: argparse.Namespace) -> dict[str, tuple[str, Any]]:
    """The fixed options given on the command line: option -> (config key, config value)."""
    given = {}
    for opt in (
        "env",
        "cells",
        "seed",
        "cells_per_iteration",
        "steps",
        "max_episode_steps",
        "max_cells",
        "fetch_grid",
        "recompute_first",
        "recompute_every",
        "recompute_cells",
    ):
        if getattr(args, opt) is not None:
            given[opt] = (opt, getattr(args, opt))
    if args.generic_weights:
        given["generic_weights"] = ("generic_weights", True)
    if args.keep_lives is not None:
        given["keep_lives / end_on_life_loss"] = ("end_on_life_loss", not args.keep_lives)
    if args.x_repeat is not None:
        given["x_repeat"] = ("montezuma_cells.x_repeat", args.x_repeat)
    if args.cell_lives:
        given["cell_lives"] = ("montezuma_cells.lives", True)
    return given


def _check_resume_options(args: argparse.Namespace, config: dict[str, Any], run: Path) -> None:
    if args.out is not None or args.overwrite:
        raise SystemExit(f"--resume {run} continues that folder: drop --out / --overwrite")
    for opt, (key, value) in _fixed_options(args).items():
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


def _warn_resources(config: dict[str, Any]) -> None:
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    workers = config["workers"]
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
    config = new_run_config(args)
    validate_config(config)
    run = RunFolder(args.out)
    run.create(overwrite=args.overwrite)
    with run.lock():
        if args.overwrite:
            run.clear()
        run.write_config(config)
        _warn_resources(config)
        collector = build_collector(config)
        return _run(collector, config, run)


def _resume(args: argparse.Namespace) -> dict[str, Any]:
    run = RunFolder(args.resume)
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
        validate_config(config)
        run.write_config(config)
        _warn_resources(config)
        collector = build_collector(config)
        if checkpoint is not None:
            collector.restore_from(checkpoint)
            history_file = checkpoint / "history.json"
            collector.history = json.loads(history_file.read_text())
        trim_csv_logs(run.path / "logs", collector.frames)
        return _run(collector, config, run)


def _checkpoint(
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
        collector.save(folder, config)
        (folder / "history.json").write_text(json.dumps(collector.history))
        (folder / "summary.json").write_text(json.dumps(summary, indent=1))

    run.commit(write)
    return summary


def _run(collector: GoExploreCollector, config: dict[str, Any], run: RunFolder) -> dict:
    from torchrl_goexplore.plot import plot_progress, plot_rooms

    out = run.path
    logger = make_logger(config.get("logger", "csv"), out, "logs")
    bar = tqdm(total=config["frames"], initial=collector.frames, unit="frame", unit_scale=True)
    status = "finished"
    # SIGTERM (e.g. a job scheduler's time limit) ends the run like Ctrl-C: with a checkpoint
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        if not run.has_checkpoint():
            _checkpoint(collector, config, run)
        try:
            _explore_loop(collector, config, run, logger, bar)
        except KeyboardInterrupt:
            status = "interrupted"
        _log(logger, collector, collector.stats())
        summary = _checkpoint(collector, config, run, status)
    finally:
        signal.signal(signal.SIGTERM, previous)
        bar.close()
        collector.close()
    if collector.history:
        plot_progress(collector.history, out / "progress.png")
    if config["cells"] in ("montezuma", "pitfall") and len(collector.archive) > 0:
        plot_rooms(
            collector.archive, config["env"], out / "rooms.png", config["cells"] == "montezuma"
        )
    print(json.dumps(summary))
    return summary


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _explore_loop(collector, config, run, logger, bar) -> None:
    last_checkpoint = time.monotonic()
    for _ in collector:
        bar.update(collector.frames - bar.n)
        stats = collector.stats()
        bar.set_postfix(explore_postfix(stats, fetch=config["cells"] == "fetch"))
        if collector.iterations % config["log_every"] == 0:
            _log(logger, collector, stats)
        due = collector.iterations % config["checkpoint_every"] == 0
        if due or time.monotonic() - last_checkpoint >= config["checkpoint_seconds"]:
            _checkpoint(collector, config, run)
            last_checkpoint = time.monotonic()
        done_score = collector.archive.done_score
        stop = config.get("stop_score")
        if stop is not None and done_score is not None and done_score >= stop:
            break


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


def plot(args: argparse.Namespace) -> None:
    from torchrl_goexplore.archive import Archive
    from torchrl_goexplore.plot import plot_progress, plot_rooms

    out = Path(args.run)
    checkpoint, config = exploration_checkpoint(out)
    cells = {"montezuma": montezuma_cells(config), "pitfall": pitfall_cells(config)}.get(
        config["cells"]
    )
    history = json.loads((checkpoint / "history.json").read_text())
    plot_progress(history, out / "progress.png")
    if cells is not None:
        archive = Archive.load(checkpoint / "archive.npz", fields_fn=cells.decode)
        plot_rooms(archive, config["env"], out / "rooms.png", config["cells"] == "montezuma")
    print(f"wrote pictures under {out}")


def exploration_checkpoint(run_dir: str | Path) -> tuple[Path, dict[str, Any]]:
    """The verified current checkpoint of an exploration run and the run's configuration.

    A folder written by :meth:`GoExploreCollector.save
    <torchrl_goexplore.collectors.GoExploreCollector.save>` (``archive.npz`` and
    ``collector.json``, no checkpoints) is read as it is.

    Raises:
        CheckpointError: not a run, or no intact checkpoint (the message names the file).
    """
    run = RunFolder(run_dir)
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


def _replay_env_factory(config: dict[str, Any], obs_type: str) -> Any:
    if config["cells"] == "fetch":
        return FetchExploreEnvFactory(
            config["env"], seed=config["seed"], max_episode_steps=config["max_episode_steps"]
        )
    return AtariExploreEnvFactory(
        config["env"], obs_type=obs_type, end_on_life_loss=config["end_on_life_loss"]
    )


def _disk_bytes(path: Path) -> int:
    """Bytes actually allocated on disk under ``path`` (sparse files count what they use)."""
    return sum(f.stat().st_blocks * 512 for f in path.rglob("*") if f.is_file())


def demos(args: argparse.Namespace) -> dict[str, Any]:
    """Extracts demonstrations from exploration runs into a demonstration buffer."""
    import torch

    from torchrl_goexplore.archive import Archive
    from torchrl_goexplore.data import (
        DemoBuffer,
        extract_atari_demo,
        extract_robotics_demos,
        replay_demonstration,
        reward_multiplier,
    )

    torch.set_num_threads(1)
    out = Path(args.out)
    trajectories, factories = [], []
    for run in args.archive:
        checkpoint, config = exploration_checkpoint(run)
        archive = Archive.load(checkpoint / "archive.npz")
        if config["cells"] == "fetch":
            found = extract_robotics_demos(archive, args.count, source=str(run))
        else:
            found = [extract_atari_demo(archive, source=str(run))]
        trajectories += found
        factories += [_replay_env_factory(config, args.obs_type)] * len(found)
    built = []
    for traj, env_fn in tqdm(list(zip(trajectories, factories)), desc="replaying", unit="demo"):
        demo = replay_demonstration(
            env_fn,
            traj,
            gamma=args.gamma or (0.99 if isinstance(env_fn, FetchExploreEnvFactory) else 0.999),
            snapshot_every=args.snapshot_every
            or (10 if isinstance(env_fn, FetchExploreEnvFactory) else 100),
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
        "gamma": args.gamma or (0.99 if config["cells"] == "fetch" else 0.999),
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


def make_parser() -> argparse.ArgumentParser:
    from torchrl_goexplore.report import add_commands as add_report_commands
    from torchrl_goexplore.robustify.commands import add_commands as add_robustify_commands
    from torchrl_goexplore.video import add_commands as add_video_commands

    parser = argparse.ArgumentParser(prog="goexplore", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    ex = sub.add_parser("explore", help="run (or resume) the exploration phase")
    ex.add_argument("--env", help="ALE/<Game>-v5 or FetchPickAndPlace-v4")
    ex.add_argument("--cells", choices=CELLS)
    ex.add_argument("--frames", type=int, help="frames to run (env steps for robotics)")
    ex.add_argument("--seed", type=int, default=None, help="seed (0)")
    ex.add_argument("--out", help="output folder (must be empty, or see --overwrite)")
    ex.add_argument("--overwrite", action="store_true", help="replace the run already in --out")
    ex.add_argument("--workers", type=int, default=None, help="exploration workers (1)")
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
        type=float,
        default=None,
        help="seconds to wait for a worker's iteration before failing (600)",
    )
    ex.add_argument(
        "--resume",
        help="continue the run saved in this folder with the options it was started with; "
        "only " + ", ".join("--" + k.replace("_", "-") for k in RESUMABLE) + " may change",
    )
    ex.add_argument(
        "--cells-per-iteration", type=int, default=None, help="K (100 Atari, 16 robotics)"
    )
    ex.add_argument("--steps", type=int, default=None, help="L (100 Atari, 30 robotics)")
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
    ex.add_argument(
        "--x-repeat",
        type=int,
        default=None,
        help="montezuma: stretch x before the 16-pixel grid (default 2: the paper's 8-pixel "
        "columns; 1: 16-pixel columns)",
    )
    ex.add_argument(
        "--cell-lives",
        action="store_true",
        help="montezuma: the spare lives are a field of the cell (use with --keep-lives)",
    )
    ex.add_argument(
        "--generic-weights", action="store_true", default=None, help="no domain weights (SI 3.6)"
    )
    ex.add_argument("--max-episode-steps", type=int, default=None, help="robotics time limit (300)")
    ex.add_argument("--max-cells", type=int, default=None, help="cap on archive cells")
    ex.add_argument(
        "--fetch-grid", type=float, default=None, help="fetch: object grid in metres (0.08)"
    )
    ex.add_argument(
        "--recompute-first", type=int, default=None, help="downscaled: steps before 1st search"
    )
    ex.add_argument(
        "--recompute-every",
        type=int,
        default=None,
        help=f"downscaled: steps between searches ({RECOMPUTE_EVERY_STEPS}; the paper: 10M)",
    )
    ex.add_argument(
        "--recompute-cells", type=int, default=None, help="downscaled: search when cells exceed"
    )
    ex.add_argument(
        "--stop-score",
        type=float,
        default=None,
        help="stop once an episode ends with this score (1 = first success on Fetch)",
    )
    ex.add_argument("--log-every", type=int, default=None, help="iterations between logs (5)")
    ex.add_argument(
        "--checkpoint-every", type=int, default=None, help="iterations between checkpoints (100)"
    )
    ex.add_argument(
        "--checkpoint-seconds",
        type=float,
        default=None,
        help="seconds between checkpoints (60): a kill loses at most this much",
    )
    ex.add_argument("--logger", choices=LOGGERS, default=None, help="experiment logger (csv)")
    ex.set_defaults(func=explore)
    de = sub.add_parser("demos", help="extract demonstrations from exploration runs")
    de.add_argument("--archive", action="append", required=True, help="an exploration run")
    de.add_argument("--out", required=True, help="output folder (buffer/, report.json)")
    de.add_argument("--count", type=int, default=10, help="demos per robotics run")
    de.add_argument("--until-score", type=float, default=None, help="cut demos at this score")
    de.add_argument(
        "--gamma", type=float, default=None, help="discount of returns (0.999 Atari, 0.99 Fetch)"
    )
    de.add_argument(
        "--snapshot-every", type=int, default=None, help="steps between snapshots (100 / 10)"
    )
    de.add_argument(
        "--obs-type", choices=("rgb", "grayscale", "ram"), default="rgb", help="Atari obs"
    )
    de.add_argument("--reward-c", type=float, default=10.0, help="C of the reward scaling")
    de.add_argument("--minari", default=None, help="also export a Minari dataset of this id")
    de.add_argument("--logger", choices=LOGGERS, default="csv", help="experiment logger (csv)")
    de.set_defaults(func=demos)
    add_robustify_commands(sub)
    add_policy_explore_commands(sub)
    pl = sub.add_parser("plot", help="redraw the pictures of a run")
    pl.add_argument("run")
    pl.set_defaults(func=plot)
    add_video_commands(sub)
    add_report_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    if getattr(args, "frames", None) is not None and args.frames < 1:
        raise SystemExit(f"--frames must be >= 1, got {args.frames}")
    if getattr(args, "workers", None) is not None and args.workers < 1:
        raise SystemExit(f"--workers must be >= 1, got {args.workers}")
    try:
        run_command(args)
    except (RunFolderError, CheckpointError, ArchiveError, WorkerError) as err:
        # bad input (a folder in use, a damaged file): one line that names it, no traceback
        raise SystemExit(f"goexplore {args.command}: {err}") from None
    return 0


if __name__ == "__main__":
    sys.exit(main())
