"""DemoStarts: the episode logic of backward starts for one env, on plain values.

Algorithm 2, lines 6-45, without a tensordict in sight: at a reset, pick a demonstration and
a start point around the curriculum's (or the virtual demonstration), and say which
demonstration step to restore; on each step, the demonstration's action while it replays,
the score, the budget and the lag test that end an episode, and the entries that qualify the
action taken from the current state (``loss_mask``, ``sil_mask``, ``demo_action``,
``demo_return``).

Both ways of holding a robustification env run this one implementation:
:class:`~torchrl_goexplore.robustify.transforms.BackwardStartTransform` (a TorchRL transform
on one env) and :class:`~torchrl_goexplore.robustify.batched.RobustifyBatchedEnv` (the
training envs and SIL actors of a run in one env, without a tensordict per env and step).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase

from torchrl_goexplore.envs.backends import step_actions
from torchrl_goexplore.robustify.curriculum import VIRTUAL_DEMO, sample_start

__all__ = ["ROLES", "DemoEpisode", "DemoStarts", "run_noops", "start_settings"]

#: What a robustification env does: train the policy, or replay segments as a SIL actor.
ROLES = ("train", "sil")


class DemoEpisode:
    """The state of one episode: its demonstration and start point, the demonstration step
    ``i`` the env is at, the score so far, the steps left in the budget, whether the
    demonstration's final score was matched, and the steps since the reset."""

    __slots__ = ("budget", "demo", "i", "score", "start", "steps", "success")

    def __init__(self, demo: int = VIRTUAL_DEMO, start: int = 0) -> None:
        self.demo, self.start, self.i, self.score = demo, start, 0, 0.0
        self.budget: float = math.inf
        self.success, self.steps = False, 0


class DemoStarts:
    """Backward starts of one env (Algorithm 2): draws episodes, replays, ends lagging ones.

    Args:
        demos: the demonstrations (``action``, ``score`` and ``returns`` are read).
        warmup: ``K``, demonstration steps replayed before the start point.
        lag_window: ``L`` of the lag test.
        extra_coef: ``C`` of the ``exp(C * U)`` extra steps.
        spread, later_prob: how starts are drawn around the start point.
        role: ``"train"`` (policy episodes) or ``"sil"`` (a SIL actor replaying segments).
        sil_before, sil_after: the SIL segment around the drawn start point.
        return_scale: multiplier of the stored demonstration returns.
        seed: seed of the draws.

    Examples:
        >>> from tensordict import TensorDict
        >>> demo = TensorDict({"action": torch.tensor([1, 2, 3]),
        ...     "score": torch.tensor([[0.0], [0.0], [1.0]]), "returns": torch.ones(3, 1)}, [3])
        >>> starts = DemoStarts([demo], warmup=1, spread=0, later_prob=0.0)
        >>> starts.begin(torch.tensor([2]), 0.0)  # restore step 1, replay 1 step, then act
        1
        >>> starts.replay_action().tolist(), starts.policy_acts()
        (2, False)
        >>> starts.advance(0.0), starts.policy_acts()
        (False, True)
    """

    def __init__(
        self,
        demos: Sequence[TensorDictBase],
        *,
        warmup: int = 0,
        lag_window: int = 12,
        extra_coef: float = 7.0,
        spread: int = 40,
        later_prob: float = 0.2,
        role: str = "train",
        sil_before: int = 10,
        sil_after: int = 32,
        return_scale: float = 1.0,
        seed: int = 0,
    ) -> None:
        if not demos:
            raise ValueError("demos must hold at least one demonstration")
        if warmup < 0 or lag_window < 0:
            raise ValueError(f"warmup and lag_window must be >= 0, got {warmup}, {lag_window}")
        if role not in ROLES:
            raise ValueError(f"role must be one of {ROLES}, got {role!r}")
        if sil_before < 0 or sil_after < 1:
            raise ValueError(
                f"sil_before must be >= 0 and sil_after >= 1, got {sil_before}, {sil_after}"
            )
        missing = [k for k in ("action", "score", "returns") if k not in demos[0].keys()]
        if missing:
            raise ValueError(f"the demonstrations have no {', '.join(missing)} entries")
        self.warmup, self.lag_window, self.extra_coef = warmup, lag_window, extra_coef
        self.spread, self.later_prob = spread, later_prob
        self.role, self.sil_before, self.sil_after = role, sil_before, sil_after
        self.lengths = [d.batch_size[0] for d in demos]
        self.scores = [d["score"].reshape(-1).double().numpy() for d in demos]
        self.best_final = max(float(s[-1]) for s in self.scores)
        self.action_shape = tuple(demos[0]["action"].shape[1:])
        self.action_dtype: torch.dtype = demos[0]["action"].dtype
        self._replayed = [d["action"].numpy() for d in demos]
        self._targets = [_sil_target(d["action"]) for d in demos]
        self._returns = [
            (d["returns"].reshape(n, -1)[:, 0].double().numpy() * return_scale).astype(np.float32)
            for d, n in zip(demos, self.lengths, strict=True)
        ]
        self._no_action = np.zeros(self.action_shape, dtype=self._targets[0].dtype)
        self.rng = np.random.default_rng(seed)
        self.episode = DemoEpisode()

    def begin(self, start_points: torch.Tensor, virtual_prob: float) -> int | None:
        """Starts an episode: the demonstration step to restore, or ``None`` (the virtual
        demonstration: an ordinary reset)."""
        virtual = 0.0 if self.role == "sil" else virtual_prob
        d, start = sample_start(
            start_points, self.lengths, self.spread, self.later_prob, virtual, self.rng
        )
        e = self.episode = DemoEpisode(d, start)
        if d == VIRTUAL_DEMO:
            return None
        if self.role == "sil":
            i0 = max(0, start - self.sil_before)
            e.budget = min(self.lengths[d], start + self.sil_after) - i0 - 1
        else:
            i0 = max(0, start - self.warmup)
            extra = math.floor(math.exp(self.extra_coef * self.rng.random()))
            e.budget = self.lengths[d] - i0 + extra
        e.i = i0
        e.score = float(self.scores[d][i0 - 1]) if i0 > 0 else 0.0
        return i0

    def policy_acts(self) -> bool:
        """Whether the policy chooses the next action (not a replay of the demonstration)."""
        e = self.episode
        return self.role != "sil" and (e.demo == VIRTUAL_DEMO or e.i >= e.start)

    def replay_action(self) -> np.ndarray | None:
        """The demonstration's action the env executes next, or ``None`` where the policy
        acts (past the demonstration's end, its last action)."""
        e = self.episode
        if self.policy_acts() or e.demo == VIRTUAL_DEMO:
            return None
        return self._replayed[e.demo][min(e.i, self.lengths[e.demo] - 1)]

    def advance(self, reward: float) -> bool:
        """Books a step's reward; whether the episode is cut (budget spent, or the score
        lags the demonstration's: Algorithm 2, line 36)."""
        e = self.episode
        policy_step = self.policy_acts()
        e.score += reward
        e.i += 1
        e.steps += 1
        if e.demo == VIRTUAL_DEMO:
            e.success = e.success or e.score >= self.best_final
            return False
        e.budget -= 1
        scores, last = self.scores[e.demo], self.lengths[e.demo] - 1
        # past the demo's end (extra steps) the window is clamped to its last steps
        lo = min(max(0, e.i - 1 - self.lag_window), last)
        hi = min(last, e.i - 1 + self.lag_window)
        lagging = policy_step and e.score < float(scores[lo : hi + 1].min())
        e.success = e.success or e.score >= float(scores[-1])
        return e.budget < 0 or lagging

    def targets(self) -> tuple[np.ndarray, float, bool]:
        """What qualifies the action from the current state: the demonstration's action
        (the SIL target, zeros outside a demonstration), its scaled return, and whether
        this is a SIL actor replaying a demonstration (``sil_mask``)."""
        e = self.episode
        if e.demo != VIRTUAL_DEMO and e.i < self.lengths[e.demo]:
            return self._targets[e.demo][e.i], float(self._returns[e.demo][e.i]), self.role == "sil"
        return self._no_action, 0.0, False


def start_settings(config: Any) -> dict[str, Any]:
    """The :class:`DemoStarts` (and ``BackwardStartTransform``) settings of a run's
    :class:`~torchrl_goexplore.robustify.RobustifyConfig` (with the task's defaults)."""
    return dict(
        warmup=config.warmup,
        lag_window=config.lag_window,
        extra_coef=config.extra_coef,
        spread=config.spread,
        later_prob=config.later_prob,
        sil_before=config.sil_before,
        sil_after=config.sil_after,
        return_scale=config.reward_multiplier or 1.0,
    )


def _sil_target(action: torch.Tensor) -> np.ndarray:
    if action.is_floating_point():  # keep tanh-policy log-probs finite
        action = action.clamp(-1.0 + 1e-6, 1.0 - 1e-6)
    return action.numpy()


def run_noops(env: Any, count: int, noop_action: int = 0) -> Any:
    """Steps the gymnasium ``env`` ``count`` times with the no-op (SI 13), resetting where an
    episode ends; the last observation, or ``None`` for ``count=0``."""
    return step_actions(env, np.full(count, noop_action, dtype=np.int64))
