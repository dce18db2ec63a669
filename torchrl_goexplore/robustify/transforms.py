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

With ``role="sil"`` the transform makes a SIL actor (SI 14): every step replays the
demonstration (``sil_mask=True``, ``loss_mask=False``) over a segment from ``sil_before``
steps before a start point drawn around the curriculum's to ``sil_after`` steps after it, and
each state carries ``demo_action`` and the scaled demonstration return ``demo_return`` for the
SIL loss. Training and SIL envs have the same specs, so they share one batched env.

Workers read the curriculum through two tensors, ``start_points`` and ``virtual_prob``
(shared memory when the env runs in another process), and never write them. Of the
demonstrations they read only :data:`DEMO_KEYS` (:func:`worker_demos`): the observations,
RGB frames on Atari, stay in the driver.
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

__all__ = ["DEMO_KEYS", "BackwardStartTransform", "NoopStart", "worker_demos"]

#: The demonstration entries :class:`BackwardStartTransform` reads: the actions, scores
#: and returns, and the snapshot chunks that ``restore_demo`` restores states from.
DEMO_KEYS = ("action", "score", "returns", "sim_chunk", "snapshot_every")


def worker_demos(demos: list[TensorDictBase]) -> list[TensorDictBase]:
    """Compact copies of the demonstrations holding only :data:`DEMO_KEYS`, for the env
    workers (a ``ParallelEnv`` pickles its env factories, demonstrations included, into
    every worker).

    Examples:
        >>> from tensordict import TensorDict
        >>> demo = TensorDict({"action": torch.zeros(3), "score": torch.zeros(3, 1),
        ...     "returns": torch.zeros(3, 1), "observation": torch.zeros(3, 210, 160, 3)}, [3])
        >>> sorted(worker_demos([demo])[0].keys())
        ['action', 'returns', 'score']
    """
    return [d.select(*DEMO_KEYS, strict=False).clone() for d in demos]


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
        role: ``"train"`` (policy episodes) or ``"sil"`` (a SIL actor replaying segments).
        sil_before, sil_after: the SIL segment around the drawn start point.
        return_scale: multiplier of the stored demonstration returns (the reward scaling
            of the training env, so that ``demo_return`` matches the value scale).
        seed: seed of the draws.

    Works on a TorchRL ``GymEnv`` / ``GymWrapper`` (batch size ``[]``) around the same
    deterministic env the demonstrations were replayed in. Besides ``loss_mask`` it writes,
    per state, ``sil_mask``, ``demo_action`` (the demonstration's action from that state,
    zeros outside a demo) and ``demo_return``; at every step ``demo_id``, ``demo_start``,
    ``demo_success`` (the demo's final score was matched in this episode) and
    ``episode_steps`` (steps since the reset, warm-up included: the frame counts of
    Algorithm 2 lines 40 and 44), which the trainer reads at episode ends.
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
        role: str = "train",
        sil_before: int = 10,
        sil_after: int = 32,
        return_scale: float = 1.0,
        seed: int = 0,
    ) -> None:
        super().__init__(in_keys=[], out_keys=["demo_id", "demo_start", "loss_mask"])
        if not demos:
            raise ValueError("demos must hold at least one demonstration")
        if len(start_points) != len(demos):
            raise ValueError(f"start_points has {len(start_points)} entries for {len(demos)} demos")
        if warmup < 0 or lag_window < 0:
            raise ValueError(f"warmup and lag_window must be >= 0, got {warmup}, {lag_window}")
        if role not in ("train", "sil"):
            raise ValueError(f"role must be 'train' or 'sil', got {role!r}")
        if sil_before < 0 or sil_after < 1:
            raise ValueError(
                f"sil_before must be >= 0 and sil_after >= 1, got {sil_before}, {sil_after}"
            )
        missing = [k for k in ("action", "score", "returns") if k not in demos[0].keys()]
        if missing:
            raise ValueError(f"the demonstrations have no {', '.join(missing)} entries")
        self.demos = [d.select(*DEMO_KEYS, strict=False) for d in demos]
        self.start_points = start_points
        self.virtual_prob = virtual_prob
        self.warmup, self.lag_window, self.extra_coef = warmup, lag_window, extra_coef
        self.spread, self.later_prob = spread, later_prob
        self.role, self.sil_before, self.sil_after = role, sil_before, sil_after
        self.return_scale = return_scale
        self.lengths = [d.batch_size[0] for d in demos]
        self.scores = [d["score"].reshape(-1).double() for d in demos]
        self.best_final = max(float(s[-1]) for s in self.scores)
        self._action_shape = tuple(demos[0]["action"].shape[1:])
        self._action_dtype = demos[0]["action"].dtype
        self.rng = np.random.default_rng(seed)
        self._episode: dict[str, Any] = {"demo": VIRTUAL_DEMO}

    # -- specs ---------------------------------------------------------------------
    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        for key in ("demo_id", "demo_start", "episode_steps"):
            observation_spec[key] = Unbounded(shape=shape, dtype=torch.int64)
        for key in ("loss_mask", "sil_mask", "demo_success"):
            observation_spec[key] = Categorical(2, shape=shape, dtype=torch.bool)
        observation_spec["demo_action"] = Unbounded(
            shape=(*shape, *self._action_shape), dtype=self._action_dtype
        )
        observation_spec["demo_return"] = Unbounded(shape=(*shape, 1), dtype=torch.float32)
        return observation_spec

    # -- episode logic -------------------------------------------------------------
    def _gym_env(self) -> Any:
        base = self.parent.base_env
        if not hasattr(base, "_env"):
            raise TypeError("BackwardStartTransform needs a torchrl GymEnv / GymWrapper")
        return base._env

    def _draw(self) -> tuple[int, int]:
        virtual = 0.0 if self.role == "sil" else float(self.virtual_prob.reshape(-1)[0])
        return sample_start(
            self.start_points, self.lengths, self.spread, self.later_prob, virtual, self.rng
        )

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        d, start = self._draw()
        episode = {
            "demo": d,
            "start": start,
            "i": 0,
            "score": 0.0,
            "budget": math.inf,
            "success": False,
            "steps": 0,
        }
        if d != VIRTUAL_DEMO:
            if self.role == "sil":
                i0 = max(0, start - self.sil_before)
                budget = min(self.lengths[d], start + self.sil_after) - i0 - 1
            else:
                i0 = max(0, start - self.warmup)
                budget = (
                    self.lengths[d] - i0 + math.floor(math.exp(self.extra_coef * self.rng.random()))
                )
            obs = restore_demo(self._gym_env(), self.demos[d], i0)
            tensordict_reset.update(dict(self.parent.base_env.read_obs(obs).items()))
            episode.update(
                i=i0,
                score=float(self.scores[d][i0 - 1]) if i0 > 0 else 0.0,
                budget=budget,
            )
        self._episode = episode
        tensordict_reset.set("demo_id", torch.tensor(d))
        tensordict_reset.set("demo_start", torch.tensor(start))
        tensordict_reset.set("demo_success", torch.tensor(False))
        tensordict_reset.set("episode_steps", torch.tensor(0))
        self._write_state_entries(tensordict_reset)
        return tensordict_reset

    def _policy_acts(self) -> bool:
        e = self._episode
        if self.role == "sil":
            return False
        return e["demo"] == VIRTUAL_DEMO or e["i"] >= e["start"]

    def _write_state_entries(self, td: TensorDictBase) -> None:
        """The entries that qualify the action taken from the current state."""
        e = self._episode
        d, i = e["demo"], e["i"]
        in_demo = d != VIRTUAL_DEMO and i < self.lengths[d]
        if in_demo:
            action = self.demos[d]["action"][i].to(self._action_dtype)
            if action.is_floating_point():  # keep tanh-policy log-probs finite
                action = action.clamp(-1.0 + 1e-6, 1.0 - 1e-6)
            ret = float(self.demos[d]["returns"][i].reshape(-1)[0]) * self.return_scale
        else:
            action = torch.zeros(self._action_shape, dtype=self._action_dtype)
            ret = 0.0
        td.set("loss_mask", torch.tensor(self._policy_acts()))
        td.set("sil_mask", torch.tensor(self.role == "sil" and in_demo))
        td.set("demo_action", action)
        td.set("demo_return", torch.tensor([ret], dtype=torch.float32))

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        e = self._episode
        if not self._policy_acts() and e["demo"] != VIRTUAL_DEMO:
            i = min(e["i"], self.lengths[e["demo"]] - 1)
            demo_action = self.demos[e["demo"]]["action"][i]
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
        e["steps"] += 1
        if e["demo"] == VIRTUAL_DEMO:
            e["success"] = e["success"] or e["score"] >= self.best_final
        else:
            d, i = e["demo"], e["i"]
            e["budget"] -= 1
            scores = self.scores[d]
            last = self.lengths[d] - 1
            # past the demo's end (extra steps) the window is clamped to its last steps
            lo = min(max(0, i - 1 - self.lag_window), last)
            hi = min(last, i - 1 + self.lag_window)
            lagging = policy_step and e["score"] < float(scores[lo : hi + 1].min())
            e["success"] = e["success"] or e["score"] >= float(scores[-1])
            if e["budget"] < 0 or lagging:  # Algorithm 2, line 36
                next_tensordict.set("truncated", torch.ones_like(next_tensordict.get("done")))
                next_tensordict.set("done", torch.ones_like(next_tensordict.get("done")))
        next_tensordict.set("demo_id", torch.tensor(e["demo"]))
        next_tensordict.set("demo_start", torch.tensor(e["start"]))
        next_tensordict.set("demo_success", torch.tensor(e["success"]))
        next_tensordict.set("episode_steps", torch.tensor(e["steps"]))
        # these qualify the action taken from the next state: step_mdp moves them to the
        # root together with that state
        self._write_state_entries(next_tensordict)
        return next_tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict


class NoopStart(Transform):
    """Up to ``noop_max`` no-op actions after an ordinary reset (SI 13).

    Episodes that :class:`BackwardStartTransform` started from a demonstration are left
    alone (their ``demo_id`` is not the virtual demo); put this transform after it.

    Args:
        noop_max: the number of no-ops is uniform in ``0 .. noop_max``.
        noop_action: the action that does nothing (0 on Atari).
        seed: seed of the draws.
    """

    def __init__(self, noop_max: int = 30, noop_action: int = 0, seed: int = 0) -> None:
        super().__init__(in_keys=[], out_keys=[])
        if noop_max < 0:
            raise ValueError(f"noop_max must be >= 0, got {noop_max}")
        self.noop_max, self.noop_action = noop_max, noop_action
        self.rng = np.random.default_rng(seed)

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        demo = tensordict_reset.get("demo_id", None)
        if demo is not None and int(demo) != VIRTUAL_DEMO:
            return tensordict_reset
        base = self.parent.base_env
        if not hasattr(base, "_env"):
            raise TypeError("NoopStart needs a torchrl GymEnv / GymWrapper")
        gym_env = base._env
        obs = None
        for _ in range(int(self.rng.integers(0, self.noop_max + 1))):
            obs, _, terminated, truncated, _ = gym_env.step(self.noop_action)
            if terminated or truncated:
                obs, _ = gym_env.reset()
        if obs is not None:
            tensordict_reset.update(dict(base.read_obs(obs).items()))
        return tensordict_reset

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict
