"""BackwardStartTransform: episodes that start from demonstrations (Algorithm 2, lines 6-45).

On reset the transform picks a demonstration and a start point ``S`` around the
curriculum's current point (or the virtual demonstration: an ordinary reset), restores the
demonstration at ``S - K`` (``RESTOREDEMO``), and for the ``K`` warm-up steps replaces the
policy's action with the demonstration's (so a recurrent policy's state is initialised), with
``loss_mask=False`` on those transitions (the mask sits at the root of a transition, beside
its action). From ``S`` on the policy acts. The episode ends
(``truncated``) when its budget, the remaining demonstration length plus
``floor(exp(C * U))`` extra steps, runs out, or when the score lags the demonstration's: below
``min(score[i - L .. i + L])``. At the end of an episode the output carries ``demo_success``
(the demonstration's final score matched), ``demo_id`` and ``demo_start``, which the trainer
reports to its :class:`~torchrl_goexplore.robustify.curriculum.BackwardCurriculum`.

Workers read the curriculum through two tensors, ``start_points`` and ``virtual_prob``
(shared memory when the env runs in another process), and never write them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import Transform

from torchrl_goexplore.data.demos import restore_demo
from torchrl_goexplore.robustify.curriculum import VIRTUAL_DEMO, sample_start

__all__ = ["BackwardStartTransform"]


class BackwardStartTransform(Transform):
    """Starts episodes from demonstrations, replays warm-up steps, ends lagging episodes.

    Args:
        demos: the demonstrations (``TensorDict[T]`` each, from
            :func:`~torchrl_goexplore.data.replay_demonstration`).
        start_points: the curriculum's start point per demo (read, never written).
        virtual_prob: one-element tensor, probability of the virtual demonstration.
        warmup: ``K``, demonstration steps replayed before the start point.
        lag_window: ``L`` of the lag test (50 frames on Atari: about 12 steps).
        extra_coef: ``C`` of the ``exp(C * U)`` extra steps (7 Atari, 4 Fetch).
        spread, later_prob: how starts are drawn around the start point.
        seed: seed of the draws.

    Works on a TorchRL ``GymEnv`` / ``GymWrapper`` (batch size ``[]``) around the same
    deterministic env the demonstrations were replayed in.
    """

    def __init__(
        self,
        demos: list[TensorDictBase],
        start_points: torch.Tensor,
        virtual_prob: torch.Tensor,
        *,
        warmup: int = 0,
        lag_window: int = 12,
        extra_coef: float = 7.0,
        spread: int = 40,
        later_prob: float = 0.2,
        seed: int = 0,
    ) -> None:
        super().__init__(in_keys=[], out_keys=["demo_id", "demo_start", "loss_mask"])
        if not demos:
            raise ValueError("demos must hold at least one demonstration")
        if len(start_points) != len(demos):
            raise ValueError(f"start_points has {len(start_points)} entries for {len(demos)} demos")
        if warmup < 0 or lag_window < 0:
            raise ValueError(f"warmup and lag_window must be >= 0, got {warmup}, {lag_window}")
        self.demos = demos
        self.start_points = start_points
        self.virtual_prob = virtual_prob
        self.warmup, self.lag_window, self.extra_coef = warmup, lag_window, extra_coef
        self.spread, self.later_prob = spread, later_prob
        self.lengths = [d.batch_size[0] for d in demos]
        self.scores = [d["score"].reshape(-1).double() for d in demos]
        self.rng = np.random.default_rng(seed)
        self._episode: dict[str, Any] = {"demo": VIRTUAL_DEMO}

    # -- specs ---------------------------------------------------------------------
    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        observation_spec["demo_id"] = Unbounded(shape=shape, dtype=torch.int64)
        observation_spec["demo_start"] = Unbounded(shape=shape, dtype=torch.int64)
        observation_spec["loss_mask"] = Categorical(2, shape=shape, dtype=torch.bool)
        observation_spec["demo_success"] = Categorical(2, shape=shape, dtype=torch.bool)
        return observation_spec

    # -- episode logic -------------------------------------------------------------
    def _gym_env(self) -> Any:
        base = self.parent.base_env
        if not hasattr(base, "_env"):
            raise TypeError("BackwardStartTransform needs a torchrl GymEnv / GymWrapper")
        return base._env

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        d, start = sample_start(
            self.start_points,
            self.lengths,
            self.spread,
            self.later_prob,
            float(self.virtual_prob.reshape(-1)[0]),
            self.rng,
        )
        episode = {"demo": d, "start": start, "i": 0, "score": 0.0, "budget": math.inf}
        if d != VIRTUAL_DEMO:
            i0 = max(0, start - self.warmup)
            obs = restore_demo(self._gym_env(), self.demos[d], i0)
            tensordict_reset.update(dict(self.parent.base_env.read_obs(obs).items()))
            extra = math.floor(math.exp(self.extra_coef * self.rng.random()))
            episode.update(
                i=i0,
                score=float(self.scores[d][i0 - 1]) if i0 > 0 else 0.0,
                budget=self.lengths[d] - i0 + extra,
            )
        self._episode = episode
        tensordict_reset.set("demo_id", torch.tensor(d))
        tensordict_reset.set("demo_start", torch.tensor(start))
        tensordict_reset.set("loss_mask", torch.tensor(self._policy_acts()))
        tensordict_reset.set("demo_success", torch.tensor(False))
        return tensordict_reset

    def _policy_acts(self) -> bool:
        e = self._episode
        return e["demo"] == VIRTUAL_DEMO or e["i"] >= e["start"]

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        e = self._episode
        if not self._policy_acts():
            demo_action = self.demos[e["demo"]]["action"][e["i"]]
            spec = self.parent.base_env.action_spec
            tensordict = tensordict.clone(False)
            tensordict.set("action", spec.encode(demo_action.numpy()))
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        e = self._episode
        policy_step = self._policy_acts()
        reward = float(next_tensordict.get("reward").sum())
        e["score"] += reward
        e["i"] += 1
        success = False
        if e["demo"] != VIRTUAL_DEMO:
            d, i = e["demo"], e["i"]
            e["budget"] -= 1
            scores = self.scores[d]
            last = self.lengths[d] - 1
            lo, hi = max(0, i - 1 - self.lag_window), min(last, i - 1 + self.lag_window)
            lagging = policy_step and e["score"] < float(scores[lo : hi + 1].min())
            success = e["score"] >= float(scores[-1])
            if e["budget"] < 0 or lagging:
                next_tensordict.set("truncated", torch.ones_like(next_tensordict.get("done")))
                next_tensordict.set("done", torch.ones_like(next_tensordict.get("done")))
        next_tensordict.set("demo_id", torch.tensor(e["demo"]))
        next_tensordict.set("demo_start", torch.tensor(e["start"]))
        # loss_mask sits beside the action it qualifies: in "next" it is the mask of the
        # action taken from the next state, and step_mdp moves it to the root with that state
        next_tensordict.set("loss_mask", torch.tensor(self._policy_acts()))
        next_tensordict.set("demo_success", torch.tensor(success))
        return next_tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict
