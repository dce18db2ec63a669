"""``goexplore policy-explore``: run (or resume) policy-based Go-Explore on an ALE game or a
robot maze (``--cells`` names the task; a new run starts from the task's defaults)."""

from __future__ import annotations

import argparse
import functools
import json
from typing import Any

from torchrl_goexplore.collectors.ray_cluster import check_ray_address
from torchrl_goexplore.collectors.workers import BACKENDS
from torchrl_goexplore.learning.config import add_ppo_arguments, ppo_overrides
from torchrl_goexplore.options import (
    count,
    count_or_zero,
    non_negative,
    positive,
    unit_interval,
    widths,
)
from torchrl_goexplore.policy_explore.tasks import goal_task_names

__all__ = [
    "add_commands",
    "config_from_args",
    "evaluate_return_command",
    "parse_widths",
    "policy_explore",
]

#: Options a resumed run may change; the others are the stored run's.
RESUMABLE = (
    "frames", "minutes", "lr", "threads", "workers", "backend", "address", "device",
    "checkpoint_seconds",
)  # fmt: skip


def parse_widths(text: str | None, option: str = "--widths") -> tuple[int, int, int] | None:
    """``"64,128,128"`` -> ``(64, 128, 128)``; ``None`` stays ``None``.

    Examples:
        >>> parse_widths("4,8,8")
        (4, 8, 8)
        >>> parse_widths("4,8")
        Traceback (most recent call last):
        ...
        SystemExit: --widths must be 3 filter counts >= 1 such as 64,128,128, got '4,8'
    """
    if text is None:
        return None
    try:
        widths = tuple(int(v) for v in text.split(","))
    except ValueError:
        widths = ()
    if len(widths) != 3 or min(widths) < 1:
        raise SystemExit(f"{option} must be 3 filter counts >= 1 such as 64,128,128, got {text!r}")
    return widths  # type: ignore[return-value]


def config_from_args(args: argparse.Namespace) -> Any:
    """The :class:`~torchrl_goexplore.policy_explore.PolicyExploreConfig` of a new run.

    Raises:
        SystemExit: a setting out of range, named as its option.
    """
    from torchrl_goexplore.policy_explore.config import (
        PolicyExploreConfig,
        PolicyExplorePPOConfig,
    )

    values: dict[str, Any] = {"seed": args.seed}
    ppo = ppo_overrides(args)
    options = {
        "num_envs": "num_envs",
        "num_sil_envs": "sil_envs",
        "hidden": "hidden",
        "final_reward": "final_reward",
        "random_explore_prob": "random_explore_prob",
        "checkpoint_every_s": "checkpoint_seconds",
        "workers": "workers",
        "backend": "backend",
        "ray_address": "address",
        "device": "device",
    }
    for field, option in options.items():
        value = getattr(args, option, None)
        if value is not None:
            values[field] = value
    widths = parse_widths(args.widths)
    if widths is not None:
        values["widths"] = widths
    if args.no_sil:
        ppo["sil_coef"] = 0.0
        values["num_sil_envs"] = 0
    if args.no_trajectory:
        values["follow_trajectory"] = False
    if args.plain_ppo:
        goal_options = {
            "--no-trajectory": args.no_trajectory,
            "--final-reward": args.final_reward is not None,
            "--random-explore-prob": args.random_explore_prob is not None,
            "--sil-envs": args.sil_envs is not None,
        }
        given = [option for option, on in goal_options.items() if on]
        if given:
            raise SystemExit(
                f"goexplore policy-explore: --plain-ppo trains without archive goals, goal "
                f"rewards, exploration or SIL: leave out {', '.join(given)}"
            )
        ppo["sil_coef"] = 0.0
        values.update(plain_ppo=True, num_sil_envs=0)
    try:
        config = PolicyExploreConfig.for_task(
            args.cells, args.env, ppo=PolicyExplorePPOConfig(**ppo), **values
        )
        config.validate()
    except ValueError as err:
        raise SystemExit(f"goexplore policy-explore: {_as_option(str(err))}") from None
    return config


def _as_option(message: str) -> str:
    """A config error with the setting named as its command-line option."""
    names = {
        "env_id": "--env",
        "cells": "--cells",
        "num_envs": "--num-envs",
        "num_sil_envs": "--sil-envs",
        "rollout_len": "--rollout-len",
        "random_explore_prob": "--random-explore-prob",
        "checkpoint_every_s": "--checkpoint-seconds",
        "ray_address": "--address",
    }
    head, _, rest = message.partition(" ")
    option = names.get(head, "--" + head.replace("_", "-"))
    return f"{option} {rest}" if rest else message


def _argv(args: argparse.Namespace) -> dict[str, Any]:
    return {k: v for k, v in vars(args).items() if k != "func"}


def policy_explore(args: argparse.Namespace) -> dict[str, Any]:
    import torch

    from torchrl_goexplore.archive import ArchiveError
    from torchrl_goexplore.policy_explore.trainer import PolicyExplorer
    from torchrl_goexplore.runs import CheckpointError, RunFolder, RunFolderError, trim_csv_logs

    torch.set_num_threads(args.threads)
    if args.frames is None and args.minutes is None:
        raise SystemExit("goexplore policy-explore: give --frames N (or --minutes M)")
    if args.minutes is not None and args.minutes <= 0:
        raise SystemExit(f"--minutes must be > 0, got {args.minutes}")
    if args.resume:
        fixed = [
            f"--{name.replace('_', '-')}"
            for name in ("env", "cells", "num_envs", "sil_envs", "hidden", "widths", "out")
            + ("final_reward", "random_explore_prob")
            if getattr(args, name, None) is not None
        ] + [
            flag
            for flag, on in (
                ("--no-sil", args.no_sil),
                ("--no-trajectory", args.no_trajectory),
                ("--plain-ppo", args.plain_ppo),
                ("--overwrite", args.overwrite),
            )
            if on
        ]
        fixed += [f"--{name.replace('_', '-')}" for name in ppo_overrides(args) if name != "lr"]
        if fixed:
            allowed = ", ".join("--" + r for r in RESUMABLE)
            raise SystemExit(
                f"--resume continues the stored run with its own settings; leave out "
                f"{', '.join(fixed)} (a resumed run may change {allowed})"
            )
        given = {
            "ppo": {"lr": args.lr} if args.lr is not None else None,
            "workers": args.workers,
            "backend": args.backend,
            "ray_address": args.address,
            "device": args.device,
            "checkpoint_every_s": args.checkpoint_seconds,
        }
        overrides = {k: v for k, v in given.items() if v is not None}
        if args.backend == "process":
            overrides["ray_address"] = None  # a Ray run resumed on local processes
        run = RunFolder(args.resume, "policy-explore")
        if not run.is_run():
            raise SystemExit(f"--resume {run.path}: no `goexplore policy-explore` run there")
        with run.lock():
            try:
                checkpoint = run.load_checkpoint()
                # the checkpoint and the archive of one commit, never of two
                trainer = PolicyExplorer.from_checkpoint(
                    checkpoint / "checkpoint.pt", out=run.path, **overrides
                )
            except (CheckpointError, ArchiveError) as err:
                raise SystemExit(f"--resume {err}") from None
            if args.frames is not None and trainer.frames >= args.frames:
                print(
                    f"{args.resume}: {trainer.frames} frames done, at or beyond --frames "
                    f"{args.frames}: nothing to do (the run is left as it is)"
                )
                trainer.close()
                return {"frames": trainer.frames, "nothing_to_do": True}
            trim_csv_logs(run.path / "policy_explore", trainer.frames)
            trainer.run = run
            summary = trainer.train_and_close(args.frames, args.minutes, not args.quiet)
    else:
        if args.out is None:
            raise SystemExit("goexplore policy-explore: give --out DIR (or --resume DIR)")
        if args.env is None or args.cells is None:
            raise SystemExit(
                f"goexplore policy-explore: give --env (an ALE game, a maze) and --cells "
                f"({', '.join(goal_task_names())})"
            )
        config = config_from_args(args)
        if config.backend == "ray" and config.ray_address is not None:
            try:
                check_ray_address(config.ray_address)  # before the folder is written
            except ConnectionError as err:
                raise SystemExit(f"goexplore policy-explore: {err}") from None
        run = RunFolder(args.out, "policy-explore")
        try:
            run.create(overwrite=args.overwrite)
        except RunFolderError as err:
            raise SystemExit(str(err)) from None
        with run.lock():
            if args.overwrite:
                run.clear()
            run.write_config({"argv": json.loads(json.dumps(_argv(args), default=str))})
            run.own("policy_explore")  # the CSV logger's folder
            trainer = PolicyExplorer(config, out=run.path)
            trainer.run = run
            trainer.save()  # a kill before the first interval resumes from the start
            summary = trainer.train_and_close(args.frames, args.minutes, not args.quiet)
    print(json.dumps({k: v for k, v in summary.items() if k != "config"}))
    return summary


def _is_policy_run(path: str) -> bool:
    from torchrl_goexplore.policy_explore.checkpoint import load_policy_checkpoint
    from torchrl_goexplore.runs import CheckpointError

    try:
        load_policy_checkpoint(path)
    except CheckpointError:
        return False
    return True


def evaluate_return_command(args: argparse.Namespace) -> dict[str, Any]:
    """``goexplore evaluate --checkpoint RUN --goal best``: returns to the archive's best
    cell from the true start, sticky actions on (``summary.json`` in ``--out``)."""
    import torch

    from torchrl_goexplore.cli.evaluate import check_evaluation_out, evaluation_output
    from torchrl_goexplore.policy_explore.evaluate import evaluate_return

    torch.set_num_threads(args.threads)
    if args.episodes < 1:
        raise SystemExit(f"--episodes must be >= 1, got {args.episodes}")
    if args.num_envs < 1:
        raise SystemExit(f"--num-envs must be >= 1, got {args.num_envs}")
    check_evaluation_out(args)
    try:
        summary = evaluate_return(
            args.checkpoint,
            args.goal,
            args.episodes,
            num_envs=args.num_envs,
            max_steps=args.max_steps,
            seed=args.seed,
            progress=True,
        )
    except ValueError as err:
        raise SystemExit(f"--checkpoint {args.checkpoint}: {err}") from None
    with evaluation_output(args) as staging:
        (staging / "summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps({k: v for k, v in summary.items() if k not in ("scores", "reached")}))
    return summary


def _evaluate(robustify_evaluate: Any, args: argparse.Namespace) -> Any:
    """``goexplore evaluate``: a policy-explore run with ``--goal``, else robustification."""
    if args.goal is not None:
        return evaluate_return_command(args)
    if _is_policy_run(args.checkpoint):
        raise SystemExit(
            f"--checkpoint {args.checkpoint} is a policy-explore run: give --goal "
            "(best: return to the archive's highest-scoring cell)"
        )
    return robustify_evaluate(args)


def add_commands(sub: Any) -> None:
    """Adds ``policy-explore`` to the ``goexplore`` sub-parsers, and ``--goal`` to
    ``evaluate`` (added before, by the robustification commands)."""
    from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig
    from torchrl_goexplore.policy_explore.evaluate import GOALS

    ev = sub.choices["evaluate"]
    ev.add_argument(
        "--goal",
        choices=GOALS,
        default=None,
        help="a policy-explore run: return to this archive cell (best: the highest-scoring)",
    )
    ev.set_defaults(func=functools.partial(_evaluate, ev.get_default("func")))
    pe = sub.add_parser(
        "policy-explore",
        help="policy-based Go-Explore: return with a goal-conditioned policy, no restore",
    )
    pe.add_argument(
        "--env",
        default=None,
        help="ALE game (ALE/MontezumaRevenge-v5, ...), maze (PointMaze_UMaze-v3, ...) or "
        "FetchPickAndPlace-v4",
    )
    pe.add_argument("--cells", choices=goal_task_names(), default=None, help="the task's cells")
    pe.add_argument(
        "--frames",
        type=count,
        default=None,
        help="frames in total (Atari: 4 emulator frames an env step; maze, Fetch: 1)",
    )
    pe.add_argument("--minutes", type=positive, default=None, help="stop after this many minutes")
    pe.add_argument("--seed", type=count_or_zero, default=0)
    pe.add_argument("--out", default=None, help="output folder (checkpoint, archive, logs)")
    pe.add_argument(
        "--overwrite", action="store_true", help="replace the policy-explore run in --out"
    )
    pe.add_argument("--resume", default=None, help="continue the run saved in this folder")
    pe.add_argument("--no-sil", action="store_true", help="without SIL actors and loss (SI 3.8)")
    pe.add_argument(
        "--no-trajectory",
        action="store_true",
        help="return to the final goal without the cell trajectory's sub-goals (SI 3.9)",
    )
    pe.add_argument(
        "--plain-ppo",
        action="store_true",
        help="the control: the same network and PPO on the game reward alone, one fixed goal, "
        "no archive goals, exploration or SIL",
    )
    pe.add_argument("--final-reward", type=non_negative, default=None, help="r^G (3)")
    pe.add_argument(
        "--random-explore-prob",
        type=unit_interval,
        default=None,
        help="probability of random exploration at the final goal (0.5; SI 3.10)",
    )
    pe.add_argument("--num-envs", type=count, default=None, help="exploring envs (8)")
    pe.add_argument("--sil-envs", type=count_or_zero, default=None, help="SIL actors (1)")
    pe.add_argument(
        "--hidden", type=count, default=None, help="FC and GRU width (Atari 800, maze 256)"
    )
    pe.add_argument("--widths", type=widths, default=None, help="Atari: conv filters (64,128,128)")
    pe.add_argument(
        "--checkpoint-seconds",
        type=positive,
        default=None,
        help="seconds between checkpoints (60)",
    )
    pe.add_argument(
        "--workers",
        type=count_or_zero,
        default=None,
        help="collect in this many workers, each with a share of the envs (0: in the "
        "trainer's process, the default)",
    )
    pe.add_argument(
        "--backend",
        choices=BACKENDS,
        default=None,
        help="with --workers: local processes (default) or Ray actors ('ray' extra)",
    )
    pe.add_argument(
        "--address",
        default=None,
        help="with --backend ray: the cluster to join ('auto', 'ray://HOST:10001'); "
        "default: a local Ray instance",
    )
    pe.add_argument(
        "--device",
        default=None,
        help="the learner's torch device (cpu, cuda, ...; default: cpu); the envs run on the CPU",
    )
    pe.add_argument("--threads", type=count, default=1, help="torch threads")
    add_ppo_arguments(pe, PolicyExplorePPOConfig())
    pe.add_argument("--quiet", action="store_true", help="no progress bar")
    pe.set_defaults(func=policy_explore)
