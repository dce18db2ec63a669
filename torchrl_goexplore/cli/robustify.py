"""``goexplore robustify`` and ``goexplore evaluate``.

``goexplore robustify --demos runs/mr-demos --minutes 60 --out runs/mr-rob`` trains from the
demonstrations of ``goexplore demos`` (the env is the exploration runs', ``--env`` overrides
it); ``--resume runs/mr-rob`` continues a run from its checkpoint. ``goexplore evaluate
--checkpoint runs/mr-rob --episodes 100 --out runs/mr-eval`` plays episodes from the true
start with sticky actions (0.25) and up to 30 no-ops (Atari) or sticky actions and actuator
noise (Fetch) and writes ``summary.json`` (``mean_score``, ``ci95``, ``scores``,
``success_rate`` for robotics).

A demonstrations folder or a checkpoint that cannot be used (missing, empty, truncated,
corrupt, foreign, or missing entries) stops the command with one line naming the file.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from torchrl_goexplore.cli.args import positive
from torchrl_goexplore.collectors.workers import BACKENDS
from torchrl_goexplore.learning.config import PPOConfig, add_ppo_arguments, ppo_overrides
from torchrl_goexplore.robustify.demos import load_demos, read_run_json
from torchrl_goexplore.robustify.presets import PRESETS, resolve_settings

__all__ = ["add_commands", "evaluate_checkpoint"]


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
        seed=args.seed,
        ppo=PPOConfig(**ppo),
    )


def robustify(args: argparse.Namespace) -> dict[str, Any]:
    """Trains (or resumes training) a robust policy from demonstrations."""
    import torch

    from torchrl_goexplore.loggers import make_logger
    from torchrl_goexplore.robustify import Robustifier, RobustifyTask

    torch.set_num_threads(args.threads)
    if args.minutes is None and args.frames is None:
        raise SystemExit("give --minutes or --frames")
    if args.resume:
        from torchrl_goexplore.learning.checkpoint import CheckpointError

        out = Path(args.resume)
        meta = read_run_json(out / "robustify.json", "--resume", ("demos",))
        demos, _ = load_demos(meta["demos"])
        # a resumed run may take another rate, device, or other collector workers
        given = {
            "ppo": {"lr": args.lr} if args.lr is not None else None,
            "device": args.device,
            "workers": args.workers,
            "backend": args.backend,
            "ray_address": args.address,
        }
        overrides = {k: v for k, v in given.items() if v is not None}
        if args.backend == "process":
            overrides["ray_address"] = None  # a Ray run resumed on local processes
        try:
            trainer = Robustifier.from_checkpoint(out, demos, out=out, **overrides)
        except CheckpointError as err:
            raise SystemExit(f"--resume {err}") from None
        trainer.logger = make_logger(args.logger, out, "robustify")
    else:
        if not args.demos or not args.out:
            raise SystemExit("give --demos and --out (or --resume)")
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
            )
        except ValueError as err:
            raise SystemExit(f"robustify: {err}") from None
        if args.obs_norm:
            task = task.with_observation_norm(demos)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "robustify.json").write_text(
            json.dumps({"demos": str(args.demos), "argv": vars(args)}, indent=1, default=str)
        )
        logger = make_logger(args.logger, out, "robustify")
        config = _config_from_args(args, report, task)
        config.extra["preset"] = preset
        trainer = Robustifier(task, demos, config, out, logger)
    try:
        trainer.train(frames=args.frames, minutes=args.minutes, progress=True)
    except KeyboardInterrupt:
        print("interrupted: writing the checkpoint")
        trainer.save()
    summary = trainer.summary()
    trainer.close()
    print(json.dumps({k: v for k, v in summary.items() if k != "evaluations"}))
    return summary


def evaluate_checkpoint(
    checkpoint: str | Path,
    episodes: int = 100,
    num_envs: int = 10,
    max_steps: int | None = None,
    stop_score: float | None = None,
    seed: int = 12345,
    deterministic: bool = False,
    progress: bool = False,
) -> dict[str, Any]:
    """Evaluates the actor of a ``checkpoint.pt`` (file or folder) from the true start
    (``deterministic``: the actor plays its mode, the env's actuator noise still applies)."""
    from torchrl_goexplore.learning.checkpoint import (
        CheckpointError,
        checkpoint_file,
        load_checkpoint,
    )
    from torchrl_goexplore.robustify.evaluation import checkpoint_task_and_config, evaluate_actor

    file = checkpoint_file(checkpoint)
    try:
        state = load_checkpoint(file)
        task, config = checkpoint_task_and_config(state, file)
    except CheckpointError as err:
        raise SystemExit(f"--checkpoint {err}") from None
    # the run's own evaluation protocol unless told otherwise
    max_steps = config.eval_max_steps if max_steps is None else max_steps
    stop_score = config.eval_stop_score if stop_score is None else stop_score
    actor, _, _ = task.make_networks()
    try:
        actor.load_state_dict(state["actor"])
    except (RuntimeError, TypeError, KeyError) as err:
        first = str(err).strip().splitlines()[0][:200] if str(err).strip() else ""
        raise SystemExit(
            f"--checkpoint {file}: the stored actor does not fit the stored task "
            f"({type(err).__name__}: {first}); give the output folder of a "
            "`goexplore robustify` run"
        ) from None
    summary = evaluate_actor(
        task,
        config,
        actor,
        episodes,
        num_envs=num_envs,
        max_steps=max_steps,
        stop_score=stop_score,
        seed=seed,
        deterministic=deterministic,
        progress=progress,
    )
    summary.update(
        checkpoint=str(file),
        deterministic=deterministic,
        frames_trained=(state["counters"] or {}).get("frames"),
        sticky_prob=config.sticky_prob,
        noise_std=config.noise_std,
        noop_max=config.noop_max,
        max_steps=max_steps,
        stop_score=stop_score,
    )
    return summary


def evaluate(args: argparse.Namespace) -> dict[str, Any]:
    import torch

    from torchrl_goexplore.loggers import log_evaluation, make_logger

    torch.set_num_threads(args.threads)
    summary = evaluate_checkpoint(
        args.checkpoint,
        args.episodes,
        args.num_envs,
        args.max_steps,
        args.stop_score,
        args.seed,
        deterministic=args.deterministic,
        progress=True,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    log_evaluation(make_logger(args.logger, out, "logs"), summary)
    print(json.dumps({k: v for k, v in summary.items() if k != "scores"}))
    return summary


def add_commands(sub: Any) -> None:
    """Adds ``robustify`` and ``evaluate`` to the ``goexplore`` sub-parsers."""
    from torchrl_goexplore.loggers import LOGGERS

    ro = sub.add_parser("robustify", help="train a robust policy from demonstrations")
    ro.add_argument("--demos", help="a `goexplore demos` output folder")
    ro.add_argument("--out", help="output folder (checkpoint, logs, plots, summary.json)")
    ro.add_argument("--resume", help="continue the run saved in this folder")
    ro.add_argument("--env", default=None, help="override the demonstrations' env id")
    ro.add_argument("--minutes", type=positive, default=None, help="training time")
    ro.add_argument("--frames", type=int, default=None, help="training env steps")
    ro.add_argument(
        "--preset",
        choices=PRESETS,
        default="measured",
        help="settings for what the flags leave out: measured (those that met the targets "
        "for the demos' task) or paper (the paper's hyperparameters)",
    )
    ro.add_argument("--num-envs", type=int, default=None, help="training envs")
    ro.add_argument("--sil-envs", type=int, default=None, help="SIL actors")
    add_ppo_arguments(ro, PPOConfig())
    ro.add_argument("--warmup", type=int, default=16, help="K: demo steps replayed first")
    ro.add_argument(
        "--threshold", type=float, default=None, help="success rate that moves a start back"
    )
    ro.add_argument(
        "--half-life",
        type=float,
        default=20_000,
        help="reported steps after which a curriculum outcome counts half (0: never fades)",
    )
    ro.add_argument("--hidden", type=int, default=None, help="network width (Atari 800)")
    ro.add_argument("--widths", default=None, help="Atari conv filters (64,128,128)")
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
        type=float,
        default=None,
        help="Fetch: the policy's Gaussian scale (before the tanh) at the start (1.0)",
    )
    ro.add_argument("--no-virtual", action="store_true", help="without the virtual demo")
    ro.add_argument("--plain-ppo", action="store_true", help="control: PPO from the start")
    ro.add_argument("--env-workers", type=int, default=0, help="ParallelEnv (0: one process)")
    ro.add_argument(
        "--workers",
        type=int,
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
    ro.add_argument("--eval-every", type=int, default=None, help="frames between evaluations")
    ro.add_argument("--eval-episodes", type=int, default=None)
    ro.add_argument("--eval-max-steps", type=int, default=None)
    ro.add_argument("--eval-stop-score", type=float, default=None)
    ro.add_argument("--logger", choices=LOGGERS, default="csv", help="experiment logger (csv)")
    ro.add_argument("--threads", type=int, default=1, help="torch threads")
    ro.add_argument(
        "--device",
        default=None,
        help="the learner's torch device (cpu, cuda, ...; default: cpu); the envs run on the CPU",
    )
    ro.add_argument("--seed", type=int, default=0)
    ro.set_defaults(func=robustify)
    ev = sub.add_parser("evaluate", help="evaluate a robustified policy from the true start")
    ev.add_argument("--checkpoint", required=True, help="a robustify output folder")
    ev.add_argument("--episodes", type=int, default=100)
    ev.add_argument("--out", required=True, help="output folder (summary.json)")
    ev.add_argument("--num-envs", type=int, default=10, help="episodes played side by side")
    ev.add_argument(
        "--max-steps",
        type=int,
        default=None,
        help="cut episodes at this length (default: the run's --eval-max-steps)",
    )
    ev.add_argument(
        "--stop-score",
        type=float,
        default=None,
        help="end episodes at this score (default: the run's --eval-stop-score)",
    )
    ev.add_argument("--threads", type=int, default=1, help="torch threads")
    ev.add_argument("--seed", type=int, default=12345)
    ev.add_argument(
        "--deterministic",
        action="store_true",
        help="act with the policy's mode (sticky actions and action noise still apply)",
    )
    ev.add_argument("--logger", choices=LOGGERS, default="csv", help="experiment logger (csv)")
    ev.set_defaults(func=evaluate)
