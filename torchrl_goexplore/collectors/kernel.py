"""One batch of Algorithm 1 (lines 11-24): restore, explore, find the candidate cells.

:class:`ExplorationKernel` runs in the collector's process or inside a worker (a process or
a Ray actor, see :mod:`torchrl_goexplore.collectors.workers`). It keeps a local view
``cell -> (score, length)`` of the archive so that it snapshots only the states that are new
or better; the archive itself stays with the collector.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torchrl.envs import TransformedEnv

from torchrl_goexplore.cells.base import DONE_CELL, CellRepresentation
from torchrl_goexplore.cells.domain import FetchCells
from torchrl_goexplore.collectors.policies import (
    RepeatedRandomContinuousPolicy,
    RepeatedRandomDiscretePolicy,
)
from torchrl_goexplore.envs.batched import BatchedGymEnv
from torchrl_goexplore.envs.restore import StateRestoreTransform
from torchrl_goexplore.envs.snapshot import snapshot_length

__all__ = ["ExplorationKernel"]


class ExplorationKernel:
    """Restores, explores and finds candidate cells for one batch of envs.

    It runs in the collector's process (one worker) or inside a worker process. It keeps
    a local view ``cell -> (score, length)`` of the archive to decide where to snapshot.

    Args:
        env_fn: picklable factory of one gymnasium env.
        cell_repr: the cell representation.
        num_envs: batch size of this kernel.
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
            but the snapshot), for learners that train on the batches.
    """

    def __init__(
        self,
        env_fn: Callable[[], Any],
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
        self.cell_repr = cell_repr
        self.num_envs = num_envs
        base = BatchedGymEnv(env_fn, num_envs, seed=env_seed)
        self.env = TransformedEnv(base, StateRestoreTransform(snapshot_size=snapshot_size))
        self.restore = self.env.transform
        gen = torch.Generator().manual_seed(seed)
        if base._discrete:
            n = int(base.action_spec.space.n)
            self.policy = RepeatedRandomDiscretePolicy(
                n, 0.95 if repeat_prob is None else repeat_prob, num_envs, gen
            )
            self.action_shape: tuple[int, ...] = ()
            self.action_dtype = np.int64
        else:
            dim = int(base.action_spec.shape[-1])
            self.policy = RepeatedRandomContinuousPolicy(
                dim, 0.9 if repeat_prob is None else repeat_prob, continuous_std, num_envs, gen
            )
            self.action_shape = (dim,)
            self.action_dtype = np.float32
        if policy is not None:
            # a learned policy samples with torch's global generator: seed it per worker
            torch.manual_seed(seed)
            self.policy = policy
        self.obs_keys = (
            [k for k in self.env.observation_spec.keys(True, True) if k != "sim_state"]
            if keep_observations
            else []
        )
        self.rng = np.random.default_rng(seed + 7919)
        self.view: dict[int, tuple[float, int]] = {}
        self.is_fetch = isinstance(cell_repr, FetchCells)

    # -- initial state --------------------------------------------------------------
    def start(self) -> tuple[int, bytes, TensorDictBase]:
        """Resets all envs; returns the start cell, its snapshot and the reset tensordict."""
        td = self.env.reset()
        cell = int(self.cell_repr(td[:1])[0])
        snap = self.restore.snapshot(0).numpy()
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
        """Restores to ``snapshots`` and explores ``steps`` steps; returns numpy results."""
        b = self.num_envs
        size = self.restore.snapshot_size
        padded = np.zeros((b, size), dtype=np.uint8)
        for i, s in enumerate(snapshots):
            padded[i, : len(s)] = np.frombuffer(s, dtype=np.uint8)
        td = self._reset_to(padded).exclude("sim_state")
        first_obs = {k: td.get(k).numpy().copy() for k in self.obs_keys}
        next_obs = {
            k: np.zeros((b, steps, *v.shape[1:]), dtype=v.dtype) for k, v in first_obs.items()
        }

        actions = np.zeros((b, steps, *self.action_shape), dtype=self.action_dtype)
        rewards = np.zeros((b, steps), dtype=np.float32)
        cells = np.full((b, steps), DONE_CELL, dtype=np.int64)
        valid = np.zeros((b, steps), dtype=bool)
        done_steps = np.zeros((b, steps), dtype=bool)
        terminated_steps = np.zeros((b, steps), dtype=bool)
        score = np.asarray(scores, dtype=np.float64).copy()
        length = np.asarray(lengths, dtype=np.int64).copy()
        active = np.ones(b, dtype=bool)
        cand: list[tuple[int, int, int, float, int]] = []
        cand_snaps: list[bytes] = []
        pool: list[np.ndarray] = []
        view = self.view
        obs_key = self.cell_repr.in_key

        for t in range(steps):
            if not active.any():
                break
            self.policy(td)
            out = self.env.step(td)
            nxt = out.get("next")
            act = td.get("action").numpy()
            r = nxt.get("reward").view(b).numpy()
            done = nxt.get("done").view(b).numpy()
            terminated = nxt.get("terminated").view(b).numpy()
            keys = self.cell_repr(out).numpy()
            keys = np.where(done, DONE_CELL, keys)

            idx = np.flatnonzero(active)
            actions[idx, t] = act[idx]
            rewards[idx, t] = r[idx]
            cells[idx, t] = keys[idx]
            valid[idx, t] = True
            done_steps[idx, t] = done[idx]
            terminated_steps[idx, t] = terminated[idx]
            for k, arr in next_obs.items():
                arr[idx, t] = nxt.get(k).numpy()[idx]
            score[idx] += r[idx]
            length[idx] += 1

            snap_idx = []
            for i in idx:
                key = int(keys[i])
                known = view.get(key)
                s, n = score[i], int(length[i])
                if known is None or s > known[0] or (s == known[0] and n < known[1]):
                    view[key] = (s, n)
                    cand.append((int(i), t, key, float(s), n))
                    if key == DONE_CELL:
                        cand_snaps.append(b"")
                    else:
                        snap_idx.append(len(cand_snaps))
                        cand_snaps.append(int(i))  # placeholder, filled below
            if snap_idx:
                envs = [cand_snaps[j] for j in snap_idx]
                arr = self.restore.snapshot(envs).numpy()
                for j, a in zip(snap_idx, arr):
                    cand_snaps[j] = a[: snapshot_length(a)].tobytes()
            if pool_prob > 0:
                take = idx[self.rng.random(len(idx)) < pool_prob]
                if len(take):
                    frames = nxt.get(obs_key).numpy()[take]
                    pool.append(frames.copy())
            active &= ~done
            td = nxt.exclude("reward", "done", "terminated", "truncated")
            td.set("prev_action", torch.from_numpy(act))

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
        b = self.num_envs
        reset = torch.ones(b, 1, dtype=torch.bool)
        return self.env.reset(
            TensorDict({"sim_state": torch.from_numpy(padded), "_reset": reset}, batch_size=[b])
        )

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
        self.rng = np.random.default_rng(seed + 7919)

    def load_policy_weights(self, weights: TensorDictBase) -> None:
        """Copies ``weights`` (``TensorDict.from_module`` of the policy) into the policy."""
        with torch.no_grad():
            weights.to_module(self.policy, inplace=True)

    def start_cell(self) -> tuple[int, bytes]:
        """:meth:`start` without the tensordict (what a remote worker sends back)."""
        cell, snap, _ = self.start()
        return cell, snap
