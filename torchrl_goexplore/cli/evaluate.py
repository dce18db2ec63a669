"""``goexplore evaluate``: a trained policy played from the true start.

``goexplore evaluate --checkpoint runs/mr-rob --episodes 100 --out runs/mr-eval`` plays
episodes from the true start with sticky actions (0.25) and up to 30 no-ops (Atari) or
sticky actions and actuator noise (Fetch) and writes ``summary.json`` (``mean_score``,
``ci95``, ``scores``, ``success_rate`` for robotics) into its own folder, staged and moved
into place when complete (never into the run it reads). A policy-explore run takes
``--goal`` (:mod:`~torchrl_goexplore.cli.policy_explore`).
"""

from __future__ import annotations

import argparse
import contextlib
import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from torchrl_goexplore.options import count, count_or_zero

__all__ = ["add_commands", "check_evaluation_out", "evaluate_checkpoint", "evaluation_output"]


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
    check_evaluation_out(args)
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
    with evaluation_output(args) as staging:
        (staging / "summary.json").write_text(json.dumps(summary, indent=1))
        log_evaluation(make_logger(args.logger, staging, "logs"), summary)
    print(json.dumps({k: v for k, v in summary.items() if k != "scores"}))
    return summary


def check_evaluation_out(args: argparse.Namespace) -> None:
    """Refuses an ``evaluate --out`` that may not be written, before the episodes run."""
    from torchrl_goexplore.runs import RunFolderError, check_writable

    try:
        check_writable(Path(args.out), "evaluate", args.overwrite)
    except RunFolderError as err:
        raise SystemExit(str(err)) from None


@contextlib.contextmanager
def evaluation_output(args: argparse.Namespace) -> Iterator[Path]:
    """The staging folder of ``evaluate --out``: moved into place whole, or not at all."""
    from torchrl_goexplore.runs import RunFolderError, staged_output

    try:
        with staged_output(args.out, "evaluate", args.overwrite) as staging:
            yield staging
    except RunFolderError as err:
        raise SystemExit(str(err)) from None


def add_commands(sub: Any) -> None:
    """Adds ``evaluate`` to the ``goexplore`` sub-parsers."""
    from torchrl_goexplore.loggers import LOGGERS

    ev = sub.add_parser("evaluate", help="evaluate a robustified policy from the true start")
    ev.add_argument("--checkpoint", required=True, help="a robustify output folder")
    ev.add_argument("--episodes", type=count, default=100)
    ev.add_argument("--out", required=True, help="output folder (summary.json)")
    ev.add_argument(
        "--overwrite", action="store_true", help="replace the evaluation already in --out"
    )
    ev.add_argument("--num-envs", type=count, default=10, help="episodes played side by side")
    ev.add_argument(
        "--max-steps",
        type=count,
        default=None,
        help="cut episodes at this length (default: the run's --eval-max-steps)",
    )
    ev.add_argument(
        "--stop-score",
        type=float,
        default=None,
        help="end episodes at this score (default: the run's --eval-stop-score)",
    )
    ev.add_argument("--threads", type=count, default=1, help="torch threads")
    ev.add_argument("--seed", type=count_or_zero, default=12345)
    ev.add_argument(
        "--deterministic",
        action="store_true",
        help="act with the policy's mode (sticky actions and action noise still apply)",
    )
    ev.add_argument("--logger", choices=LOGGERS, default="csv", help="experiment logger (csv)")
    ev.set_defaults(func=evaluate)
