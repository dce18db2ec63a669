"""BackwardStartTransform: episodes that start from demonstrations (Algorithm 2, lines 6-45).

On reset the transform picks a demonstration and a start point ``S`` around the
curriculum's current point (or the virtual demonstration: an ordinary reset), restores the
demonstration at ``S - K`` (``RESTOREDEMO``: the demonstration's stored snapshot at or before
``S - K`` goes to the :class:`~torchrl_goexplore.envs.StateRestoreTransform` below it as the
reset's ``sim_state``, and :meth:`~torchrl_goexplore.envs.StateRestoreTransform.replay`
replays the demonstration's actions from there), and for the ``K`` warm-up steps replaces the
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

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from torchrl.data import Categorical, Composite, Unbounded
from torchrl.envs import Transform

from torchrl_goexplore.data.demos import demo_snapshot
from torchrl_goexplore.envs.restore import StateRestoreTransform, find_restore_transform
from torchrl_goexplore.envs.snapshot import snapshot_length
from torchrl_goexplore.robustify.curriculum import VIRTUAL_DEMO
from torchrl_goexplore.robustify.episodes import DemoStarts

__all__ = ["DEMO_KEYS", "BackwardStartTransform", "NoopStart", "worker_demos"]

#: The demonstration entries :class:`BackwardStartTransform` reads: the actions, scores
#: and returns, and the snapshot chunks that states are restored from.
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
    deterministic env the demonstrations were replayed in, with a
    :class:`~torchrl_goexplore.envs.StateRestoreTransform` before this transform in the
    stack (it restores the demonstrations' snapshots). Besides ``loss_mask`` it writes,
    per state, ``sil_mask``, ``demo_action`` (the demonstration's action from that state,
    zeros outside a demo) and ``demo_return``; at every step ``demo_id``, ``demo_start``,
    ``demo_success`` (the demo's final score was matched in this episode) and
    ``episode_steps`` (steps since the reset, warm-up included: the frame counts of
    Algorithm 2 lines 40 and 44), which the trainer reads at episode ends. The episode
    logic is :class:`~torchrl_goexplore.robustify.episodes.DemoStarts`.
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
        if demos and len(start_points) != len(demos):
            raise ValueError(f"start_points has {len(start_points)} entries for {len(demos)} demos")
        self.starts = DemoStarts(
            demos,
            warmup=warmup,
            lag_window=lag_window,
            extra_coef=extra_coef,
            spread=spread,
            later_prob=later_prob,
            role=role,
            sil_before=sil_before,
            sil_after=sil_after,
            return_scale=return_scale,
            seed=seed,
        )
        self.demos = [d.select(*DEMO_KEYS, strict=False) for d in demos]
        self.start_points = start_points
        self.virtual_prob = virtual_prob
        self.role = role
        self._catch_up: np.ndarray | None = None

    # -- specs ---------------------------------------------------------------------
    def transform_observation_spec(self, observation_spec: Composite) -> Composite:
        shape = observation_spec.shape
        for key in ("demo_id", "demo_start", "episode_steps"):
            observation_spec[key] = Unbounded(shape=shape, dtype=torch.int64)
        for key in ("loss_mask", "sil_mask", "demo_success"):
            observation_spec[key] = Categorical(2, shape=shape, dtype=torch.bool)
        observation_spec["demo_action"] = Unbounded(
            shape=(*shape, *self.starts.action_shape), dtype=self.starts.action_dtype
        )
        observation_spec["demo_return"] = Unbounded(shape=(*shape, 1), dtype=torch.float32)
        return observation_spec

    # -- episode logic -------------------------------------------------------------
    def _restore(self) -> StateRestoreTransform:
        return _restore_below(self, "BackwardStartTransform")

    def _reset_env_preprocess(self, tensordict: TensorDictBase | None) -> TensorDictBase | None:
        i0 = self.starts.begin(self.start_points, float(self.virtual_prob.reshape(-1)[0]))
        self._catch_up = None
        if i0 is None:
            return tensordict
        restore = self._restore()
        demo = self.demos[self.starts.episode.demo]
        j, snap = demo_snapshot(demo, i0)
        state = torch.zeros(restore.snapshot_size, dtype=torch.uint8)
        used = snapshot_length(snap)
        state[:used] = torch.from_numpy(snap[:used])
        # a shallow copy: the caller's tensordict does not get the snapshot
        request = TensorDict() if tensordict is None else tensordict.clone(False)
        request.set(restore.snapshot_key, state)
        self._catch_up = demo["action"][j:i0].numpy()
        return request

    def _reset(
        self, tensordict: TensorDictBase, tensordict_reset: TensorDictBase
    ) -> TensorDictBase:
        actions, self._catch_up = self._catch_up, None
        if actions is not None:
            tensordict_reset = self._restore().replay(tensordict_reset, actions)
        self._write_episode_entries(tensordict_reset)
        return tensordict_reset

    def _write_episode_entries(self, td: TensorDictBase) -> None:
        """The episode's entries, and those that qualify the action from this state."""
        e = self.starts.episode
        td.set("demo_id", torch.tensor(e.demo))
        td.set("demo_start", torch.tensor(e.start))
        td.set("demo_success", torch.tensor(e.success))
        td.set("episode_steps", torch.tensor(e.steps))
        action, ret, sil = self.starts.targets()
        td.set("loss_mask", torch.tensor(self.starts.policy_acts()))
        td.set("sil_mask", torch.tensor(sil))
        td.set("demo_action", torch.tensor(np.asarray(action)))
        td.set("demo_return", torch.tensor([ret], dtype=torch.float32))

    def _inv_call(self, tensordict: TensorDictBase) -> TensorDictBase:
        demo_action = self.starts.replay_action()
        if demo_action is not None:
            spec = self.parent.base_env.action_spec
            # on the shallow copy TorchRL's inv makes: the policy's action stays the caller's
            tensordict.set("action", spec.encode(demo_action))
        return tensordict

    def _step(self, tensordict: TensorDictBase, next_tensordict: TensorDictBase) -> TensorDictBase:
        if self.starts.advance(float(next_tensordict.get("reward").sum())):
            next_tensordict.set("truncated", torch.ones_like(next_tensordict.get("done")))
            next_tensordict.set("done", torch.ones_like(next_tensordict.get("done")))
        # the entries that qualify the action from the next state: step_mdp moves them to
        # the root together with that state
        self._write_episode_entries(next_tensordict)
        return next_tensordict

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict


class NoopStart(Transform):
    """Up to ``noop_max`` no-op actions after an ordinary reset (SI 13).

    Episodes that :class:`BackwardStartTransform` started from a demonstration are left
    alone (their ``demo_id`` is not the virtual demo); put this transform after it. The
    no-ops are the simulator's own steps, replayed through the
    :class:`~torchrl_goexplore.envs.StateRestoreTransform` below it (TorchRL's
    ``NoopResetEnv`` cannot skip the episodes that start from a demonstration).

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
        restore = _restore_below(self, "NoopStart")
        count = int(self.rng.integers(0, self.noop_max + 1))
        return restore.replay(tensordict_reset, np.full(count, self.noop_action, dtype=np.int64))

    def _call(self, next_tensordict: TensorDictBase) -> TensorDictBase:
        return next_tensordict


def _restore_below(transform: Transform, name: str) -> StateRestoreTransform:
    """The :class:`~torchrl_goexplore.envs.StateRestoreTransform` before ``transform``."""
    restore = find_restore_transform(transform.parent)
    if restore is None:
        raise TypeError(
            f"{name} restores and replays the simulator through a StateRestoreTransform "
            "before it in the stack: TransformedEnv(GymWrapper(env), Compose("
            f"StateRestoreTransform(), ..., {name}(...)))"
        )
    return restore
