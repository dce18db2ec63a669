"""Evaluating a robustified policy from the true start, and reading a checkpoint's task and
config."""

from __future__ import annotations

import copy
import functools
from pathlib import Path
from typing import Any

from torch import nn
from torchrl.envs import (
    Compose,
    SerialEnv,
    TransformedEnv,
)

from torchrl_goexplore.envs.threads import close_batched_env
from torchrl_goexplore.learning.checkpoint import (
    CheckpointError,
)
from torchrl_goexplore.learning.evaluation import (
    evaluate_policy,
    seeded_torch,
    summarise_scores,
)
from torchrl_goexplore.robustify.config import RobustifyConfig
from torchrl_goexplore.robustify.single_env import make_eval_env, shared_transforms
from torchrl_goexplore.robustify.tasks import RobustifyTask

__all__ = ["checkpoint_task_and_config", "evaluate_actor"]


def evaluate_actor(
    task: RobustifyTask,
    config: RobustifyConfig,
    actor: nn.Module,
    episodes: int,
    *,
    num_envs: int = 10,
    max_steps: int | None = None,
    stop_score: float | None = None,
    seed: int = 12345,
    deterministic: bool = False,
    progress: bool = False,
) -> dict[str, Any]:
    """Plays ``episodes`` episodes of ``actor`` from the true start in ``num_envs``
    evaluation envs (:func:`make_eval_env`) and summarises the scores.

    With ``deterministic`` the actor plays its distribution's mode; the env's actuator
    noise (sticky actions, Gaussian noise, no-ops) applies either way. ``seed`` seeds the
    envs' noise and the actor's samples: the same seed plays the same episodes.
    """
    with seeded_torch(seed):  # the envs' construction draws from it too
        if any(p.device.type != "cpu" for p in actor.parameters()):
            actor = copy.deepcopy(actor).cpu()  # the evaluation envs run on the CPU
        n = max(1, min(num_envs, episodes))
        fns = [functools.partial(make_eval_env, task, config, seed + i, False) for i in range(n)]
        env = TransformedEnv(SerialEnv(n, fns), Compose(*shared_transforms(task, training=False)))
        bar = None
        if progress:
            from tqdm import tqdm

            bar = tqdm(total=episodes, unit="episode", desc="evaluate")
        try:
            scores, lengths = evaluate_policy(
                env,
                actor,
                episodes,
                max_steps=max_steps,
                stop_score=stop_score,
                deterministic=deterministic,
                progress=bar,
            )
        finally:
            close_batched_env(env)
            if bar is not None:
                bar.close()
    return summarise_scores(scores, config.success_score, lengths)


def checkpoint_task_and_config(
    state: dict[str, Any], file: str | Path
) -> tuple[RobustifyTask, RobustifyConfig]:
    """The task and config stored in a loaded checkpoint.

    Raises:
        CheckpointError: they are not a task's and a config's entries (named with ``file``).
    """
    try:
        task = RobustifyTask(**state["task"])
        config = RobustifyConfig.from_dict(state["config"])
    except (TypeError, ValueError) as err:
        message = str(err).strip().splitlines()[0][:200] if str(err).strip() else ""
        raise CheckpointError(
            f"{file}: the checkpoint's task or config is not one of this package "
            f"({type(err).__name__}: {message}); give the output folder of a "
            "`goexplore robustify` run"
        ) from None
    return task, config
