"""One batch of Algorithm 1 (lines 11-24): restore, explore, find the candidate cells.

:class:`ExplorationKernel` runs in the collector's process or inside a worker (a process or
a Ray actor, see :mod:`torchrl_goexplore.collectors.workers`). It keeps a local view
``cell -> (score, length)`` of the archive so that it snapshots only the states that are new
or better; the archive itself stays with the collector.

It explores any TorchRL env that can be restored (see
:func:`~torchrl_goexplore.explore.env.make_exploration_env`):

* a factory of gymnasium envs, batched here in a
  :class:`~torchrl_goexplore.envs.BatchedGymEnv` of ``num_envs`` entries (the fast path);
* a TorchRL env (or a factory of one) with a
  :class:`~torchrl_goexplore.envs.StateRestoreTransform`, or one that has a restore backend
  (a ``GymEnv``, an env with ``set_state``), which then gets the transform; the kernel takes
  snapshots when it needs them;
* a ``SerialEnv`` / ``ParallelEnv`` whose sub-envs write a snapshot on every step
  (``StateRestoreTransform(snapshot_on_step=True)``); the kernel reads them from the steps.

An env with fewer entries than the kernel's rollouts runs them in turns of its batch size.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.data import Bounded, Categorical, OneHot
from torchrl.envs import EnvBase

from torchrl_goexplore.cells.base import DONE_CELL, CellRepresentation
from torchrl_goexplore.envs.snapshot import snapshot_length
from torchrl_goexplore.explore.batches import merge_results
from torchrl_goexplore.explore.env import EnvSource, make_exploration_env
from torchrl_goexplore.explore.policies import (
    RepeatedRandomContinuousPolicy,
    RepeatedRandomDiscretePolicy,
)
from torchrl_goexplore.explore.steps import ArraySteps, TensorDictSteps, array_steps_env
from torchrl_goexplore.seeds import load_random_state, random_state, stream_seed

__all__ = ["ExplorationKernel"]


def _action_layout(env: EnvBase) -> tuple[Any, tuple[int, ...], np.dtype]:
    """The env's action spec, the shape of one entry's action and its numpy dtype."""
    spec = env.action_spec
    shape = tuple(spec.shape[len(env.batch_size) :])
    dtype = torch.zeros((), dtype=spec.dtype).numpy().dtype
    return spec, shape, dtype


def _repeated_random_policy(
    spec: Any,
    shape: tuple[int, ...],
    repeat_prob: float | None,
    std: float,
    entries: int,
    generator: torch.Generator,
) -> TensorDictModuleBase:
    """The repeated-random policy of SI 3.1 for the env's action spec."""
    if isinstance(spec, (Categorical, OneHot)):
        n = int(spec.space.n)
        prob = 0.95 if repeat_prob is None else repeat_prob
        one_hot = isinstance(spec, OneHot)
        return RepeatedRandomDiscretePolicy(
            n, prob, entries, generator, one_hot_dtype=spec.dtype if one_hot else None
        )
    if isinstance(spec, Bounded) and spec.dtype.is_floating_point and len(shape) == 1:
        low, high = (
            spec.space.low.reshape(-1, shape[0])[0],
            spec.space.high.reshape(-1, shape[0])[0],
        )
        # tanh already lands in [-1, 1]: rescaling it there would round the actions
        unit = bool((low == -1).all() and (high == 1).all())
        return RepeatedRandomContinuousPolicy(
            shape[0],
            0.9 if repeat_prob is None else repeat_prob,
            std,
            entries,
            generator,
            bounds=None if unit else (low, high),
        )
    raise TypeError(
        f"the repeated-random policy draws Categorical, OneHot or one-dimensional Bounded "
        f"actions, not {type(spec).__name__} {tuple(spec.shape)}: pass policy="
    )


class ExplorationKernel:
    """Restores, explores and finds candidate cells for a set of rollouts.

    It runs in the collector's process (one worker) or inside a worker process. It keeps
    a local view ``cell -> (score, length)`` of the archive to decide where to snapshot.

    Args:
        env_fn: the env to explore: a TorchRL ``EnvBase``, a factory of one, or a picklable
            factory of gymnasium envs (see :func:`make_exploration_env`).
        cell_repr: the cell representation.
        num_envs: rollouts of each call (this kernel's share of an iteration's cells); the
            batch size of the env built from a gymnasium factory.
        repeat_prob: action-repeat probability of the exploration policy.
        seed: seed of the policy and the pool sampling.
        continuous_std: std of the continuous exploration policy.
        snapshot_size: fixed size of snapshots.
        env_seed: seed of the first reset of the envs.
        policy: the exploration policy, a ``TensorDictModuleBase`` that reads the env's
            observation keys (and ``"prev_action"``, the previous action, absent at a
            rollout's start) and writes ``"action"``; ``None`` for the repeated-random
            policy of SI 3.1. Its weights change with :meth:`load_policy_weights`.
        keep_observations: also return every step's observations (all observation keys
            but the snapshot), for learners that train on the batches; a learned
            ``policy``'s batches always hold the observations it reads and the entries it
            writes.
    """

    def __init__(
        self,
        env_fn: EnvSource,
        cell_repr: CellRepresentation,
        num_envs: int,
        repeat_prob: float | None = None,
        seed: int = 0,
        continuous_std: float = 2.0,
        snapshot_size: int | None = None,
        env_seed: int | None = None,
        policy: TensorDictModuleBase | None = None,
        keep_observations: bool = False,
    ) -> None:
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.cell_repr = cell_repr
        self.num_envs = num_envs
        self.explored = make_exploration_env(env_fn, num_envs, env_seed, snapshot_size)
        self.env = self.explored.env
        self.restore = self.explored.restore
        self.entries = self.explored.entries
        spec, self.action_shape, self.action_dtype = _action_layout(self.env)
        gen = torch.Generator().manual_seed(seed)
        if policy is None:
            self.policy = _repeated_random_policy(
                spec, self.action_shape, repeat_prob, continuous_std, self.entries, gen
            )
        else:
            # a learned policy samples with torch's global generator: seed it per worker
            torch.manual_seed(seed)
            self.policy = policy
        # the repeated-random policies keep their own "prev_action" (an index for one-hot
        # actions); for other policies it is the action taken
        self._policy_writes_prev = "prev_action" in getattr(self.policy, "out_keys", ())
        key = self.explored.snapshot_key
        observed = [k for k in self.env.observation_spec.keys(True, True) if k != key]
        # a learned policy's batches hold what it read and what it wrote (log-probs,
        # logits), so that a TorchRL loss takes them as they are
        reads = set(getattr(policy, "in_keys", ())) if policy is not None else set()
        self.obs_keys = [k for k in observed if keep_observations or k in reads]
        writes = getattr(policy, "out_keys", ()) if policy is not None else ()
        self.policy_keys = [k for k in writes if k not in ("action", "prev_action")]
        self.rng = np.random.default_rng(stream_seed(seed, "choices"))
        self.view: dict[int, tuple[float, int]] = {}
        # the fast path's batched env, stepped on numpy (see explore.steps); None: TorchRL's
        self._array_env = (
            None if self.policy_keys else array_steps_env(self.explored, self.policy, cell_repr)
        )

    # -- the env's boundary: the kernel works on [entries] tensordicts ------------------
    def _batched(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict.unsqueeze(0) if self.explored.unbatched else tensordict

    def _unbatched(self, tensordict: TensorDictBase) -> TensorDictBase:
        return tensordict.squeeze(0) if self.explored.unbatched else tensordict

    def _snapshots(self, td: TensorDictBase, envs: list[int]) -> np.ndarray:
        """Snapshots of ``envs`` in the state ``td`` (a reset or step output) shows."""
        if self.restore is not None:
            return self.restore.snapshot(envs).numpy()
        return td.get(self.explored.snapshot_key).numpy()[envs]

    # -- initial state --------------------------------------------------------------
    def start(self) -> tuple[int, bytes, TensorDictBase]:
        """Resets all envs; returns the start cell, its snapshot and the reset tensordict."""
        td = self._batched(self.env.reset())
        cell = int(self.cell_repr(td[:1])[0])
        snap = self._snapshots(td, [0])[0]
        return cell, snap[: snapshot_length(snap)].tobytes(), td

    def sync(self, changes: list[tuple[int, float, int]], reset: bool = False) -> None:
        """Applies archive changes ``(cell, score, length)`` to the local view."""
        if reset:
            self.view = {}
        for cell, score, length in changes:
            self.view[int(cell)] = (float(score), int(length))

    def set_params(self, state: dict[str, Any]) -> None:
        self.cell_repr.load_state_dict(state)

    # -- one iteration --------------------------------------------------------------
    def run(
        self,
        snapshots: list[bytes],
        scores: np.ndarray,
        lengths: np.ndarray,
        steps: int,
        pool_prob: float = 0.0,
    ) -> dict[str, Any]:
        """Restores to ``snapshots`` and explores ``steps`` steps; returns numpy results.

        The rollouts run in turns of the env's batch size; the results are in the order of
        ``snapshots``.
        """
        n, size = len(snapshots), self.entries
        if n <= size:
            return self._run_turn(snapshots, scores, lengths, steps, pool_prob)
        turns = [
            self._run_turn(
                snapshots[a : a + size],
                scores[a : a + size],
                lengths[a : a + size],
                steps,
                pool_prob,
            )
            for a in range(0, n, size)
        ]
        merged = merge_results(turns)
        merged["steps"] = sum(t["steps"] for t in turns)
        return merged

    def _run_turn(
        self,
        snapshots: list[bytes],
        scores: np.ndarray,
        lengths: np.ndarray,
        steps: int,
        pool_prob: float,
    ) -> dict[str, Any]:
        """:meth:`run` for at most one batch of the env's entries."""
        b, n = self.entries, len(snapshots)
        padded = np.zeros((b, self.explored.snapshot_size), dtype=np.uint8)
        for i, s in enumerate(snapshots):
            padded[i, : len(s)] = np.frombuffer(s, dtype=np.uint8)
        td = self._reset_to(padded)
        from_steps = self.restore is None
        first_obs = {k: td.get(k).numpy()[:n].copy() for k in self.obs_keys}
        next_obs = {
            k: np.zeros((n, steps, *v.shape[1:]), dtype=v.dtype) for k, v in first_obs.items()
        }
        if self._array_env is not None:
            stepper: TensorDictSteps | ArraySteps = ArraySteps(
                self._array_env, self.policy, self.cell_repr
            )
        else:
            stepper = TensorDictSteps(
                self, td if from_steps else td.exclude(self.explored.snapshot_key)
            )

        actions = np.zeros((n, steps, *self.action_shape), dtype=self.action_dtype)
        written: dict[Any, np.ndarray] = {}
        rewards = np.zeros((n, steps), dtype=np.float32)
        cells = np.full((n, steps), DONE_CELL, dtype=np.int64)
        valid = np.zeros((n, steps), dtype=bool)
        done_steps = np.zeros((n, steps), dtype=bool)
        terminated_steps = np.zeros((n, steps), dtype=bool)
        score = np.zeros(b, dtype=np.float64)
        score[:n] = scores
        length = np.zeros(b, dtype=np.int64)
        length[:n] = lengths
        # entries past the turn's rollouts (a partly filled batch) step but are not read
        active = np.arange(b) < n
        cand: list[tuple[int, int, int, float, int]] = []
        cand_snaps: list[Any] = []
        pool: list[np.ndarray] = []
        view = self.view
        obs_key = self.cell_repr.in_key

        # an entry that stays in its cell with no reward cannot improve on that cell: its
        # score is the same and its trajectory longer than at the previous step
        last_key = np.full(b, np.iinfo(np.int64).min, dtype=np.int64)
        with torch.no_grad():
            for t in range(steps):
                if not active.any():
                    break
                act, r, done, terminated, stepped_cells = stepper.step()
                keys = np.where(done, DONE_CELL, stepped_cells)

                # whole columns here; the steps after a rollout's end are cleared below
                valid[:, t] = active[:n]
                actions[:, t] = act[:n]
                for k in self.policy_keys:
                    value = stepper.policy_output(k)
                    if k not in written:
                        written[k] = np.zeros((n, steps, *value.shape[1:]), dtype=value.dtype)
                    written[k][:, t] = value[:n]
                rewards[:, t] = r[:n]
                cells[:, t] = keys[:n]
                done_steps[:, t] = done[:n]
                terminated_steps[:, t] = terminated[:n]
                for k, arr in next_obs.items():
                    arr[:, t] = stepper.observation(k)[:n]
                # every entry's score and length: an inactive entry's are never read again
                # (an entry stays inactive to the turn's end), so no mask is needed
                score += r
                length += 1
                moved = np.flatnonzero(active & ((keys != last_key) | (r != 0)))
                last_key = keys
                snap_idx = []
                for i in moved.tolist():
                    cell = int(keys[i])
                    known = view.get(cell)
                    s, steps_taken = score[i], int(length[i])
                    if known is None or s > known[0] or (s == known[0] and steps_taken < known[1]):
                        view[cell] = (s, steps_taken)
                        cand.append((i, t, cell, float(s), steps_taken))
                        if cell == DONE_CELL:
                            cand_snaps.append(b"")
                        else:
                            snap_idx.append(len(cand_snaps))
                            cand_snaps.append(i)  # the env; its snapshot replaces it below
                if snap_idx:
                    envs = [cand_snaps[j] for j in snap_idx]
                    arr = self._snapshots(stepper.next_td, envs)
                    for j, a in zip(snap_idx, arr):
                        cand_snaps[j] = a[: snapshot_length(a)].tobytes()
                if pool_prob > 0:
                    idx = np.flatnonzero(active)
                    take = idx[self.rng.random(len(idx)) < pool_prob]
                    if len(take):
                        frames = stepper.observation(obs_key)[take]
                        pool.append(frames.copy())
                active &= ~done
        unused = ~valid
        for arr in (actions, rewards, done_steps, terminated_steps, *written.values()):
            arr[unused] = 0
        for arr in next_obs.values():
            arr[unused] = 0
        cells[unused] = DONE_CELL

        if cand:
            arr = np.array(cand, dtype=np.float64)
            cand_env = arr[:, 0].astype(np.int64)
            cand_step = arr[:, 1].astype(np.int64)
            cand_cell = np.array([c[2] for c in cand], dtype=np.int64)
            cand_score = arr[:, 3]
            cand_length = arr[:, 4].astype(np.int64)
        else:
            cand_env = cand_step = cand_cell = cand_length = np.zeros(0, dtype=np.int64)
            cand_score = np.zeros(0, dtype=np.float64)
        return {
            "actions": actions,
            "rewards": rewards,
            "cells": cells,
            "valid": valid,
            "done": done_steps,
            "terminated": terminated_steps,
            "observations": (first_obs, next_obs) if self.obs_keys else None,
            "policy_outputs": written,
            "cand_env": cand_env,
            "cand_step": cand_step,
            "cand_cell": cand_cell,
            "cand_score": cand_score,
            "cand_length": cand_length,
            "cand_snapshots": cand_snaps,
            "pool": np.concatenate(pool) if pool else None,
            "steps": int(valid.sum()),
        }

    def _reset_to(self, padded: np.ndarray) -> TensorDictBase:
        """Resets every entry, to its snapshot where it has one (all zeros: the start)."""
        b = self.entries
        snaps = torch.from_numpy(padded[0] if self.explored.unbatched else padded)
        if self.restore is not None:
            self.restore.restore_at_reset(snaps)
            request = None
        else:  # sub-envs that declare their snapshots take them from the reset's input
            reset = torch.ones(b, 1, dtype=torch.bool)
            request = TensorDict({self.explored.snapshot_key: snaps, "_reset": reset}, [b])
        return self._batched(self.env.reset(request, **self.explored.reset_kwargs))

    def close(self) -> None:
        self.env.close()

    def iterate(
        self,
        changes: list[tuple[int, float, int]],
        reset_view: bool,
        params: dict[str, Any] | None,
        args: tuple[Any, ...],
    ) -> dict[str, Any]:
        """One iteration as the collector sends it: archive changes, new representation
        parameters (or None), then :meth:`run` with ``args``."""
        if params is not None:
            self.set_params(params)
        self.sync(changes, reset=reset_view)
        return self.run(*args)

    def reseed(self, seed: int) -> None:
        """Reseeds the exploration policy and the frame-pool sampling."""
        if hasattr(self.policy, "generator"):
            self.policy.generator = torch.Generator().manual_seed(seed)
        else:
            torch.manual_seed(seed)
        self.rng = np.random.default_rng(stream_seed(seed, "choices"))

    def random_state(self) -> dict[str, Any]:
        """Where the exploration policy's draws and the frame-pool draws stand (JSON values,
        for a checkpoint: see :func:`~torchrl_goexplore.seeds.random_state`)."""
        return random_state(getattr(self.policy, "generator", None), self.rng)

    def load_random_state(self, state: dict[str, Any]) -> None:
        """Continues the draws from a :meth:`random_state` (a resume)."""
        load_random_state(state, getattr(self.policy, "generator", None), self.rng)

    def load_policy_weights(self, weights: TensorDictBase) -> None:
        """Copies ``weights`` (``TensorDict.from_module`` of the policy) into the policy."""
        with torch.no_grad():
            weights.to_module(self.policy, inplace=True)

    def start_cell(self) -> tuple[int, bytes, tuple[int, ...], np.dtype, int]:
        """:meth:`start` without the tensordict, with the layout of one action and the
        frames a step counts (what a remote worker sends back)."""
        cell, snap, _ = self.start()
        return cell, snap, self.action_shape, self.action_dtype, self.explored.frames_per_step
