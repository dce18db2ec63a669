"""Evaluation of a robustified policy from the true start, under stochasticity.

:func:`evaluate_policy` runs ``episodes`` episodes in a batch of envs (each env plays its
share, so short episodes are not over-represented) and :func:`bootstrap_ci` gives the 95%
bootstrap interval of the mean score (1,000 resamples, as in the paper's figures).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs import EnvBase, ExplorationType, set_exploration_type

__all__ = ["bootstrap_ci", "evaluate_policy", "reset_envs", "seeded_torch", "summarise_scores"]


@contextlib.contextmanager
def seeded_torch(seed: int) -> Iterator[None]:
    """Torch's global CPU generator seeded with ``seed`` inside the block and put back after
    it: an evaluation's action samples (drawn from that generator) repeat with its seed,
    and a training loop that evaluates draws on as if it had not.

    Examples:
        >>> with seeded_torch(3):
        ...     a = torch.rand(2)
        >>> with seeded_torch(3):
        ...     b = torch.rand(2)
        >>> torch.equal(a, b)
        True
    """
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        yield


def bootstrap_ci(
    scores: list[float] | np.ndarray, samples: int = 1000, level: float = 0.95, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean.

    Examples:
        >>> bootstrap_ci([1.0, 1.0, 1.0])
        (1.0, 1.0)
        >>> lo, hi = bootstrap_ci([0.0, 1.0] * 50)
        >>> lo < 0.5 < hi
        True
    """
    x = np.asarray(scores, dtype=np.float64)
    if x.size == 0:
        raise ValueError("scores must not be empty")
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    rng = np.random.default_rng(seed)
    means = x[rng.integers(0, x.size, size=(samples, x.size))].mean(axis=1)
    alpha = (1.0 - level) / 2
    return float(np.quantile(means, alpha)), float(np.quantile(means, 1.0 - alpha))


def summarise_scores(
    scores: list[float], success_score: float | None = None, lengths: list[int] | None = None
) -> dict[str, Any]:
    """``mean_score``, ``ci95``, ``scores`` (and ``success_rate`` for a success score)."""
    out: dict[str, Any] = {
        "episodes": len(scores),
        "mean_score": float(np.mean(scores)),
        "ci95": list(bootstrap_ci(scores)),
        "scores": [float(s) for s in scores],
    }
    if lengths is not None:
        out["mean_length"] = float(np.mean(lengths))
    if success_score is not None:
        ok = np.asarray(scores) >= success_score
        out["success_rate"] = float(ok.mean())
        out["success_ci95"] = list(bootstrap_ci(ok.astype(np.float64)))
    return out


@torch.no_grad()
def evaluate_policy(
    env: EnvBase,
    policy: Callable[[TensorDictBase], TensorDictBase],
    episodes: int,
    *,
    max_steps: int | None = None,
    stop_score: float | None = None,
    deterministic: bool = False,
    progress: Any = None,
) -> tuple[list[float], list[int]]:
    """Plays ``episodes`` episodes of ``policy`` in the batched ``env``.

    Args:
        env: a batched env (``SerialEnv`` / ``ParallelEnv``, batch ``[B]``) whose episodes
            start from the true start (no demonstration transform).
        policy: the actor (recurrent state primers must be in ``env``).
        episodes: total number of episodes; env ``b`` plays ``episodes // B`` (plus one
            for the first ``episodes % B`` envs).
        max_steps: steps after which an episode is cut (its score so far counts).
        stop_score: end an episode once its score reaches this (when only reaching a
            score matters, e.g. collecting the first key).
        deterministic: act with the distribution's mode instead of sampling.
        progress: an optional tqdm bar, advanced once per finished episode.

    Returns:
        ``(scores, lengths)`` in the order episodes finished.
    """
    if episodes < 1:
        raise ValueError(f"episodes must be >= 1, got {episodes}")
    batch = env.batch_size[0] if env.batch_size else 1
    quota = np.full(batch, episodes // batch)
    quota[: episodes % batch] += 1
    score, length = np.zeros(batch), np.zeros(batch, dtype=np.int64)
    scores: list[float] = []
    lengths: list[int] = []
    mode = ExplorationType.DETERMINISTIC if deterministic else ExplorationType.RANDOM
    td = env.reset()
    with set_exploration_type(mode):
        while (quota > 0).any():
            td = policy(td)
            out, td = env.step_and_maybe_reset(td)
            reward = out.get(("next", "reward")).reshape(batch, -1).sum(-1).numpy()
            done = out.get(("next", "done")).reshape(batch, -1).any(-1).numpy()
            score += reward
            length += 1
            cut = np.zeros(batch, dtype=bool)
            if max_steps is not None:
                cut |= length >= max_steps
            if stop_score is not None:
                cut |= score >= stop_score
            for b in np.nonzero(done | cut)[0]:
                if quota[b] > 0:
                    scores.append(float(score[b]))
                    lengths.append(int(length[b]))
                    quota[b] -= 1
                    if progress is not None:
                        progress.update(1)
                score[b], length[b] = 0.0, 0
            forced = cut & ~done
            if forced.any():
                td = reset_envs(env, td, forced)
    return scores, lengths


def reset_envs(env: EnvBase, td: TensorDictBase, which: np.ndarray) -> TensorDictBase:
    """Resets the envs flagged in ``which`` (episodes cut by the step limit or score)."""
    reset_td = td.empty()
    reset_td.set("_reset", torch.as_tensor(which).reshape(*env.batch_size, 1))
    fresh = env.reset(reset_td)
    mask = torch.as_tensor(which)
    td = td.clone()
    keys = [k for k in fresh.keys(True, True) if k in td.keys(True, True)]
    for key in keys:
        value = td.get(key)
        value[mask] = fresh.get(key)[mask].to(value.dtype)
    return td
