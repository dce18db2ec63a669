"""``goexplore robustify``.

``goexplore robustify --demos runs/mr-demos --minutes 60 --out runs/mr-rob`` trains from the
demonstrations of ``goexplore demos`` (the env is the exploration runs', ``--env`` overrides
it) in a :class:`~torchrl_goexplore.runs.RunFolder`: locked while it runs, a checkpoint
committed every ``--checkpoint-seconds`` (60) with its summary and plots as one unit.
``--resume runs/mr-rob`` continues the run from its checkpoint, from any directory (the
demonstrations' path is stored absolute); it may change only the options of
:data:`RESUMABLE`, any other must repeat the stored value.

A demonstrations folder or a checkpoint that cannot be used (missing, empty, truncated,
corrupt, foreign, or missing entries) stops the command with one line naming the file.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from torchrl_goexplore.collectors.ray_cluster import check_ray_address
from torchrl_goexplore.collectors.workers import BACKENDS
from torchrl_goexplore.learning.config import PPOConfig, add_ppo_arguments, ppo_overrides
from torchrl_goexplore.options import (
    count,
    count_or_zero,
    non_negative,
    positive,
    unit_interval,
    widths,
)
from torchrl_goexplore.robustify.demos import load_demos, read_run_json
from torchrl_goexplore.robustify.presets import PRESETS, resolve_settings
from torchrl_goexplore.robustify.tasks import NETWORKS

__all__ = ["add_commands", "robustify"]


def apply_preset(args: argparse.Namespace, report: dict[str, Any]) -> dict[str, Any]:
    """Fills the settings the command line left out from ``args.preset`` for the demos'
    task, prints them, and returns ``{"name": preset, "settings": {...}}``."""
    from torchrl_goexplore.robustify.tasks import RobustifyTask

    exploration = dict(report["exploration"])
    if args.env:
        exploration["env"] = args.env
    try:
        kind = RobustifyTask.from_exploration_config(exploration).task
        settings = resolve_settings(vars(args), args.preset, kind, report)
    except ValueError as err:
        raise SystemExit(f"--demos {args.demos}: {err}") from None
    for key, value in settings.items():
        setattr(args, key, value)
    print(f"robustify settings ({args.preset} preset for {kind}): {json.dumps(settings)}")
    return {"name": args.preset, "task": kind, "settings": settings}


def _config_from_args(args: argparse.Namespace, report: dict[str, Any], task: Any) -> Any:
    from torchrl_goexplore.robustify import RobustifyConfig

    defaults = task.defaults()
    multiplier = report.get("reward_multiplier") if defaults["reward_c"] else None
    ppo = ppo_overrides(args)
    if args.no_sil:
        ppo["sil_coef"] = 0.0
    return RobustifyConfig(
        num_envs=args.num_envs,
        num_sil_envs=args.sil_envs,
        warmup=args.warmup,
        threshold=args.threshold,
        half_life=args.half_life or None,  # 0: never fades; < 0 is refused by the curriculum
        use_virtual=not args.no_virtual,
        curriculum=not args.plain_ppo,
        reward_multiplier=multiplier,
        env_workers=args.env_workers,
        workers=args.workers or 0,
        backend=args.backend or "process",
        ray_address=args.address,
        device=args.device or "cpu",
        eval_every_frames=args.eval_every,
        eval_episodes=args.eval_episodes,
        eval_max_steps=args.eval_max_steps,
        eval_stop_score=args.eval_stop_score,
        checkpoint_every_s=args.checkpoint_seconds or 60.0,
        seed=args.seed,
        ppo=PPOConfig(**ppo),
    )


def _check_discount(gamma: float, report: dict[str, Any]) -> None:
    """Refuses a discount other than the one the demonstrations' returns were stored with:
    SIL compares those returns with the values the run learns at its own discount."""
    stored = report.get("gamma")
    if stored is not None and float(stored) != float(gamma):
        raise ValueError(
            f"--gamma {gamma} differs from the discount of the demonstrations' returns "
            f"({stored}, in their report.json): give --gamma {stored}, or extract them again "
            f"with goexplore demos --gamma {gamma}"
        )


#: Options a resumed run may change; any other must repeat the stored value.
RESUMABLE = (
    "frames", "minutes", "lr", "threads", "workers", "backend", "address", "device",
    "checkpoint_seconds", "logger",
)  # fmt: skip
_NOT_OPTIONS = ("func", "option_defaults", "resume")


def _stored_argv(args: argparse.Namespace) -> dict[str, Any]:
    """The options of a new run as ``run.json`` keeps them (JSON values)."""
    argv = {k: v for k, v in vars(args).items() if k not in _NOT_OPTIONS}
    return json.loads(json.dumps(argv, default=str))


def _check_resume_options(args: argparse.Namespace, stored: dict[str, Any], run: Path) -> None:
    """Refuses an option given on ``--resume`` that differs from the stored run's."""
    defaults = args.option_defaults
    given = {
        k: v
        for k, v in _stored_argv(args).items()
        if k not in RESUMABLE and v != json.loads(json.dumps(defaults.get(k), default=str))
    }
    if "out" in given or "overwrite" in given:
        raise SystemExit(f"--resume {run} continues that folder: drop --out / --overwrite")
    if "demos" in given:
        given["demos"] = str(Path(given["demos"]).resolve())
    for key, value in given.items():
        if value != stored.get(key):
            flag = "--" + key.replace("_", "-")
            raise SystemExit(
                f"{flag} cannot change on resume: the run in {run} was started with "
                f"{key}={stored.get(key)!r}; a resume may change only "
                + ", ".join("--" + k.replace("_", "-") for k in RESUMABLE)
            )


def robustify(args: argparse.Namespace) -> dict[str, Any]:
    """Trains (or resumes training) a robust policy from demonstrations."""
    import torch

    from torchrl_goexplore.loggers import make_logger
    from torchrl_goexplore.robustify import Robustifier, RobustifyTask
    from torchrl_goexplore.runs import RunFolder, RunFolderError, check_writable

    torch.set_num_threads(args.threads)
    if args.minutes is None and args.frames is None:
        raise SystemExit("give --minutes or --frames")
    if args.resume:
        return _resume(args)
    if not args.demos or not args.out:
        raise SystemExit("give --demos and --out (or --resume)")
    run = RunFolder(args.out, "robustify")
    try:
        check_writable(run.path, "robustify", args.overwrite)  # nothing written before
    except RunFolderError as err:  # the options and the demonstrations are checked
        raise SystemExit(str(err)) from None
    demos, report = load_demos(args.demos)
    preset = apply_preset(args, report)
    widths = tuple(int(w) for w in args.widths.split(","))
    try:
        task = RobustifyTask.from_exploration_config(
            report["exploration"],
            env_id=args.env,
            hidden=args.hidden,
            widths=widths,
            grey=args.grey,
            conv_dtype=args.conv_dtype,
            init_scale=args.init_scale,
            network=args.network,
        )
    except ValueError as err:
        raise SystemExit(f"robustify: {err}") from None
    if args.obs_norm:
        task = task.with_observation_norm(demos)
    try:
        config = _config_from_args(args, report, task)
        config.validate()
        _check_discount(config.resolved(task).ppo.gamma, report)
        if config.backend == "ray" and config.ray_address is not None:
            check_ray_address(config.ray_address)  # before the folder is written
    except (ValueError, ConnectionError) as err:
        raise SystemExit(f"goexplore robustify: {err}") from None
    config.extra["preset"] = preset
    run.create(overwrite=args.overwrite)
    with run.lock():
        if args.overwrite:
            run.clear()
        args.demos = str(Path(args.demos).resolve())  # a resume may run from elsewhere
        run.write_config({"demos": args.demos, "argv": _stored_argv(args)})
        run.own("robustify")
        logger = make_logger(args.logger, run.path, "robustify")
        trainer = Robustifier(task, demos, config, run.path, logger)
        trainer.run = run
        trainer.save()  # a kill before the first interval resumes from the start
        summary = trainer.train_and_close(args.frames, args.minutes, progress=True)
    print(json.dumps({k: v for k, v in summary.items() if k != "evaluations"}))
    return summary


def _resume(args: argparse.Namespace) -> dict[str, Any]:
    from torchrl_goexplore.loggers import make_logger
    from torchrl_goexplore.robustify import Robustifier
    from torchrl_goexplore.runs import CheckpointError, RunFolder, trim_csv_logs

    run = RunFolder(args.resume, "robustify")
    if not run.is_run():
        raise SystemExit(f"--resume {run.path}: no `goexplore robustify` run there")
    with run.lock():
        meta = read_run_json(run.path / "run.json", "--resume", ("demos", "argv"))
        _check_resume_options(args, meta["argv"], run.path)
        demos, _ = load_demos(meta["demos"])
        # a resumed run may take another rate, device, checkpoint interval or workers
        given = {
            "ppo": {"lr": args.lr} if args.lr is not None else None,
            "device": args.device,
            "workers": args.workers,
            "backend": args.backend,
            "ray_address": args.address,
            "checkpoint_every_s": args.checkpoint_seconds,
        }
        overrides = {k: v for k, v in given.items() if v is not None}
        if args.backend == "process":
            overrides["ray_address"] = None  # a Ray run resumed on local processes
        try:
            checkpoint = run.load_checkpoint()
            trainer = Robustifier.from_checkpoint(
                checkpoint / "checkpoint.pt", demos, out=run.path, **overrides
            )
        except CheckpointError as err:
            raise SystemExit(f"--resume {err}") from None
        trainer.run = run
        trim_csv_logs(run.path / "robustify", trainer.frames)
        trainer.logger = make_logger(args.logger, run.path, "robustify")
        summary = trainer.train_and_close(args.frames, args.minutes, progress=True)
    print(json.dumps({k: v for k, v in summary.items() if k != "evaluations"}))
    return summary


def add_commands(sub: Any) -> None:
    """Adds ``robustify`` to the ``goexplore`` sub-parsers."""
    from torchrl_goexplore.loggers import LOGGERS

    ro = sub.add_parser("robustify", help="train a robust policy from demonstrations")
    ro.add_argument("--demos", help="a `goexplore demos` output folder")
    ro.add_argument("--out", help="output folder (checkpoint, logs, plots, summary.json)")
    ro.add_argument(
        "--overwrite", action="store_true", help="replace the robustify run already in --out"
    )
    ro.add_argument("--resume", help="continue the run saved in this folder")
    ro.add_argument("--env", default=None, help="override the demonstrations' env id")
    ro.add_argument("--minutes", type=positive, default=None, help="training time")
    ro.add_argument("--frames", type=count, default=None, help="training env steps")
    ro.add_argument(
        "--checkpoint-seconds",
        type=positive,
        default=None,
        help="seconds between checkpoints (default 60)",
    )
    ro.add_argument(
        "--preset",
        choices=PRESETS,
        default="measured",
        help="settings for what the flags leave out: measured (those that met the targets "
        "for the demos' task) or paper (the paper's hyperparameters)",
    )
    ro.add_argument("--num-envs", type=count, default=None, help="training envs")
    ro.add_argument("--sil-envs", type=count_or_zero, default=None, help="SIL actors")
    add_ppo_arguments(ro, PPOConfig())
    ro.add_argument("--warmup", type=count_or_zero, default=16, help="K: demo steps replayed first")
    ro.add_argument(
        "--threshold", type=unit_interval, default=None, help="success rate that moves a start back"
    )
    ro.add_argument(
        "--half-life",
        type=non_negative,
        default=20_000,
        help="reported steps after which a curriculum outcome counts half (0: never fades)",
    )
    ro.add_argument(
        "--hidden", type=count, default=None, help="network width (Atari 800, --network mlp 64)"
    )
    ro.add_argument("--widths", type=widths, default=None, help="Atari conv filters (64,128,128)")
    ro.add_argument(
        "--grey", action=argparse.BooleanOptionalAction, default=None, help="Atari: grey frames"
    )
    ro.add_argument(
        "--conv-dtype",
        choices=("float32", "bfloat16"),
        default=None,
        help="Atari: precision of the convolutions (bfloat16: faster on CPUs with BF16)",
    )
    ro.add_argument(
        "--obs-norm",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="Fetch: standardise the network inputs with the demonstrations' mean and std",
    )
    ro.add_argument("--no-sil", action="store_true", help="without the SIL loss")
    ro.add_argument(
        "--init-scale",
        type=positive,
        default=None,
        help="Fetch: the policy's Gaussian scale (before the tanh) at the start (1.0)",
    )
    ro.add_argument(
        "--network",
        choices=NETWORKS,
        default=None,
        help="paper: the task's network in the paper; mlp (Fetch, mazes): feed-forward "
        "MLPs of --hidden units (64), TorchRL's MuJoCo PPO network",
    )
    ro.add_argument("--no-virtual", action="store_true", help="without the virtual demo")
    ro.add_argument("--plain-ppo", action="store_true", help="control: PPO from the start")
    ro.add_argument(
        "--env-workers", type=count_or_zero, default=0, help="ParallelEnv (0: one process)"
    )
    ro.add_argument(
        "--workers",
        type=count,
        default=None,
        help="collect in this many workers (default: in the driver's process)",
    )
    ro.add_argument(
        "--backend",
        choices=BACKENDS,
        default=None,
        help="with --workers: local processes (TorchRL MultiSyncCollector, the default) or "
        "Ray actors ('ray' extra)",
    )
    ro.add_argument(
        "--address",
        default=None,
        help="with --backend ray: the cluster to join ('auto', 'ray://HOST:10001'); "
        "default: a local Ray instance",
    )
    ro.add_argument("--eval-every", type=count, default=None, help="frames between evaluations")
    ro.add_argument("--eval-episodes", type=count, default=None)
    ro.add_argument("--eval-max-steps", type=count, default=None)
    ro.add_argument("--eval-stop-score", type=float, default=None)
    ro.add_argument("--logger", choices=LOGGERS, default="csv", help="experiment logger (csv)")
    ro.add_argument("--threads", type=count, default=1, help="torch threads")
    ro.add_argument(
        "--device",
        default=None,
        help="the learner's torch device (cpu, cuda, ...; default: cpu); the envs run on the CPU",
    )
    ro.add_argument("--seed", type=count_or_zero, default=0)
    ro.set_defaults(func=robustify)
    ro.set_defaults(option_defaults=vars(ro.parse_args([])))
