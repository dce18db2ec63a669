"""GoExploreCollector: Supplementary Algorithm 1 as a TorchRL collector (a ``BaseCollector``).

Each iteration:

1. samples ``num_cells`` rows of the :class:`~torchrl_goexplore.archive.Archive` by weight;
2. restores a batch of envs to them (``reset`` with the ``sim_state`` of
   :class:`~torchrl_goexplore.envs.StateRestoreTransform`);
3. explores ``steps`` steps (or to the episode's end) with a repeated-random policy, maps
   every new state to its cell, and snapshots a state only where its cell is new or better
   (ISBETTER) than what is known;
4. merges the candidates into the archive, extends the trajectory log with the steps that
   lead to stored cells, updates the seen / chosen counters;
5. yields a ``TensorDict[num_cells, steps]`` in TorchRL's layout: at the root
   what the action was taken in (``action``, ``cell``, ``start_cell``); under ``"next"``
   what followed (``reward``, ``done``, ``terminated``, ``truncated``, ``cell``, ``score``
   the cumulative score); under ``"collector"`` ``mask`` (the steps taken) and
   ``traj_ids``; the archive statistics in the non-tensor ``"stats"`` entry. A rollout
   that the step budget cuts ends ``truncated``, one whose episode ended ``terminated``
   (or ``truncated`` by the env's time limit), so TorchRL's value estimators bootstrap
   where they should.

With ``num_workers > 1`` the batch is split across workers (processes or Ray actors, see
:mod:`~torchrl_goexplore.collectors.workers`), each with its own
batched env; the archive stays in the collector's process and workers receive the archive
changes of the previous iteration, so they snapshot only what may be new or better.
The dynamic downscaling representation (SI 3.2-3.5) is recomputed in the collector's
process from a pool of frames that the workers sample.
"""

from __future__ import annotations

import json
import os
import time
import zipfile
from collections.abc import Iterator
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.collectors import BaseCollector
from torchrl.envs import EnvBase

from torchrl_goexplore.archive import Archive, ArchiveError, SelectionWeights
from torchrl_goexplore.cells.base import DONE_CELL, CellRepresentation
from torchrl_goexplore.cells.downscale import (
    DownscaleCells,
    DynamicDownscaleSearch,
    DynamicRepresentationConfig,
    FramePool,
)
from torchrl_goexplore.collectors.workers import (
    BACKENDS,
    Worker,
    init_ray,
    make_worker,
    policy_weights,
)
from torchrl_goexplore.envs.snapshot import decode_snapshot
from torchrl_goexplore.envs.snapshot_backends import ALEBackend
from torchrl_goexplore.explore.env import EnvSource
from torchrl_goexplore.explore.kernel import ExplorationKernel
from torchrl_goexplore.runs import CheckpointError, read_json
from torchrl_goexplore.seeds import worker_seed

__all__ = ["GoExploreCollector"]


class GoExploreCollector(BaseCollector):
    """The exploration phase of Go-Explore with simulator restoration.

    Args:
        create_env_fn: the env to explore, deterministic: a TorchRL env that can be restored
            (a ``GymEnv`` or ``BatchedGymEnv``, an env with ``set_state``, any env with a
            :class:`~torchrl_goexplore.envs.StateRestoreTransform`, a ``SerialEnv`` /
            ``ParallelEnv`` of sub-envs that snapshot every step), a factory of one, or a
            factory of gymnasium envs (e.g.
            :class:`~torchrl_goexplore.envs.AtariExploreEnvFactory`), which each worker
            batches in a :class:`~torchrl_goexplore.envs.BatchedGymEnv` of its share of the
            cells. Workers other than the collector's own process need a factory (any
            callable: it is sent with ``cloudpickle``). See
            :func:`~torchrl_goexplore.explore.env.make_exploration_env`.
        policy: the exploration policy, a ``TensorDictModuleBase`` writing ``"action"``
            (see :class:`~torchrl_goexplore.explore.kernel.ExplorationKernel`); ``None``
            for the repeated-random policy of SI 3.1. :meth:`update_policy_weights_` sends it
            new weights.

    Keyword Args:
        cell_repr: the cell representation.
        frames_per_batch: env steps an iteration explores and a batch holds:
            ``K x steps`` for ``K`` cells selected an iteration (10,000: the paper's 100
            cells of 100 steps). Must be a multiple of ``steps``; rollouts that end early
            leave masked steps (``("collector", "mask")``).
        total_frames: stop after this many frames (``-1`` for no limit); frames count
            ``frames_per_step`` a step, as the paper counts Atari frames.
        steps: exploration steps per rollout (L, 100).
        frames_per_step: emulator frames per env step (4 for Atari with frame skip 4, 1 for
            robotics).
        num_workers: workers; the cells of an iteration are split among them.
        weights: the cell-selection rule.
        archive: continue from an existing archive (resume).
        max_cells, max_snapshot_bytes: archive caps.
        dynamic: recompute the downscaling representation (needs :class:`DownscaleCells`).
        repeat_prob: action-repeat probability (0.95 discrete, 0.9 continuous if None).
        continuous_std: std of the Gaussian before ``tanh`` for continuous actions.
        snapshot_size: fixed snapshot size in bytes (a default per backend if None).
        record_finished_min_score: also keep every finished episode scoring at least this
            (all successes on robotics, for diverse demonstrations); ``None`` keeps only the
            best one, in the end-of-episode cell.
        seed: seed of selection, policies and envs.
        backend: where workers run: ``"process"`` (spawned processes of this machine; one
            worker runs in the collector's own process) or ``"ray"`` (Ray actors, see
            :mod:`~torchrl_goexplore.collectors.workers`).
        worker_timeout: seconds to wait for a worker's iteration before raising
            :class:`~torchrl_goexplore.collectors.workers.WorkerError`.
        keep_observations: put the observations in the batches (root: before each action,
            ``"next"``: after it), for learners that train on them; off by default, as
            exploration reads only cells.
        ray_address: the Ray cluster to join (``"auto"``, ``"ray://host:10001"``); ``None``
            starts a local Ray instance unless Ray is already initialised.

    Examples:
        >>> from torchrl_goexplore.envs import AtariExploreEnvFactory
        >>> from torchrl_goexplore.tasks.montezuma import MontezumaCells
        >>> collector = GoExploreCollector(
        ...     AtariExploreEnvFactory("ALE/MontezumaRevenge-v5"), cell_repr=MontezumaCells(),
        ...     frames_per_batch=40, steps=10, total_frames=400)
        >>> shapes = {tuple(batch.shape) for batch in collector}
        >>> shapes
        {(4, 10)}
        >>> collector.frames >= 400  # 4 frames a step; rollouts end early on a lost life
        True
        >>> collector.close()

        A TorchRL env of a gymnasium MuJoCo task, with cells of one's own (the torso's
        height on a 10 cm grid):

        >>> from torchrl.envs import GymEnv
        >>> from torchrl_goexplore.cells import CellRepresentation
        >>> class HeightCells(CellRepresentation):
        ...     def cells(self, obs):
        ...         return (obs[..., 0] * 10).floor().long()
        >>> collector = GoExploreCollector(
        ...     lambda: GymEnv("Hopper-v5"), cell_repr=HeightCells(), frames_per_batch=20,
        ...     steps=10, frames_per_step=1, total_frames=40)
        >>> {tuple(batch["action"].shape) for batch in collector}
        {(2, 10, 3)}
        >>> collector.close()
    """

    def __init__(
        self,
        create_env_fn: EnvSource,
        policy: TensorDictModuleBase | None = None,
        *,
        cell_repr: CellRepresentation,
        frames_per_batch: int = 10_000,
        total_frames: int = -1,
        steps: int = 100,
        frames_per_step: int = 4,
        num_workers: int = 1,
        weights: SelectionWeights | None = None,
        archive: Archive | None = None,
        max_cells: int | None = None,
        max_snapshot_bytes: int | None = None,
        dynamic: DynamicRepresentationConfig | None = None,
        repeat_prob: float | None = None,
        continuous_std: float = 2.0,
        snapshot_size: int | None = None,
        record_finished_min_score: float | None = None,
        seed: int = 0,
        backend: str = "process",
        worker_timeout: float = 600.0,
        ray_address: str | None = None,
        keep_observations: bool = False,
    ) -> None:
        super().__init__()
        if steps < 1:
            raise ValueError(f"steps must be >= 1, got {steps}")
        if frames_per_batch < steps or frames_per_batch % steps:
            raise ValueError(
                f"frames_per_batch must be a positive multiple of steps ({steps}): the cells "
                f"of an iteration times their rollout length; got {frames_per_batch}"
            )
        num_cells = frames_per_batch // steps
        if num_workers < 1 or num_workers > num_cells:
            raise ValueError(
                f"num_workers must be in 1..{num_cells} (the cells an iteration, "
                f"frames_per_batch / steps), got {num_workers}"
            )
        if frames_per_step < 1:
            raise ValueError(f"frames_per_step must be >= 1, got {frames_per_step}")
        if dynamic is not None and not isinstance(cell_repr, DownscaleCells):
            raise ValueError("dynamic representations need cell_repr=DownscaleCells(...)")
        if backend not in BACKENDS:
            raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
        in_process = num_workers == 1 and backend == "process"
        if isinstance(create_env_fn, EnvBase) and not in_process:
            raise TypeError(
                "an env instance explores in the collector's process only: pass a factory "
                "(a callable that returns the env) for num_workers > 1 or backend='ray'"
            )
        cell_repr.check_env(getattr(create_env_fn, "env_id", None))
        self.cell_repr = cell_repr
        self.num_cells, self.steps = num_cells, steps
        self.total_frames = total_frames
        # a batch holds up to num_cells x steps env steps (fewer when episodes end)
        self.frames_per_batch = self.requested_frames_per_batch = frames_per_batch
        self.frames_per_step = frames_per_step
        self.dynamic = dynamic
        self.record_finished_min_score = record_finished_min_score
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.frames = 0
        self.env_steps = 0
        self.iterations = 0
        self.seconds = 0.0
        self.history: list[dict[str, Any]] = []
        self.score_milestones: list[tuple[int, float]] = []
        self.representation_history: list[dict[str, Any]] = []
        split = np.array_split(np.arange(num_cells), num_workers)
        self._splits = [(int(s[0]), int(s[-1]) + 1) for s in split]
        self.policy = policy
        base_kwargs = dict(
            env_fn=create_env_fn,
            policy=policy,
            keep_observations=keep_observations,
            cell_repr=cell_repr,
            repeat_prob=repeat_prob,
            continuous_std=continuous_std,
            snapshot_size=snapshot_size,
        )
        self.backend = backend
        self._started_ray = backend == "ray" and init_ray(ray_address, num_workers)
        self._workers: list[Worker] = [
            make_worker(
                backend,
                ExplorationKernel,
                w,
                dict(base_kwargs, num_envs=b - a, seed=worker_seed(seed, w), env_seed=seed),
                worker_timeout,
                in_process=in_process,
            )
            for w, (a, b) in enumerate(self._splits)
        ]
        self.num_workers = num_workers
        if dynamic is not None:
            self.pool = FramePool(dynamic.pool_size, dynamic.sample_prob)
            self.search = DynamicDownscaleSearch(
                dynamic.proposals, dynamic.target_fraction, dynamic.min_means
            )
            self.next_recompute = dynamic.first_recompute_steps
        for worker in self._workers:
            worker.submit("start_cell")
        starts = [worker.result() for worker in self._workers]
        start_cell, start_snap, action_shape, action_dtype = starts[0]
        self.start_snapshot = start_snap
        if archive is None:
            archive = Archive(
                weights,
                max_cells=max_cells,
                max_snapshot_bytes=max_snapshot_bytes,
                action_shape=action_shape,
                action_dtype=action_dtype,
                fields_fn=cell_repr.decode,
            )
            archive.add_start(start_cell, start_snap)
            self._pending_reset = True
        else:
            archive.fields_fn = cell_repr.decode
            self._pending_reset = True
        self.archive = archive
        self._pending_changes: list[tuple[int, float, int]] = []
        self._pending_params: dict[str, Any] | None = None

    # -- iteration ------------------------------------------------------------------
    def iterator(self) -> Iterator[TensorDictBase]:
        """Yields one batch an iteration until ``total_frames`` (never, if ``-1``)."""
        while self.total_frames < 0 or self.frames < self.total_frames:
            yield self.step()

    def set_seed(self, seed: int, static_seed: bool = False) -> int:
        """Reseeds cell selection and every worker's exploration policy; returns ``seed``.

        Worker ``w`` gets ``seed * 1000 + w``, as at construction, so a collector built with
        ``seed=s`` and one reseeded with ``set_seed(s)`` before its first batch explore alike.
        """
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        for w, worker in enumerate(self._workers):
            worker.submit("reseed", worker_seed(seed, w))
        for worker in self._workers:
            worker.result()
        return seed

    def update_policy_weights_(
        self,
        policy_or_weights: TensorDictBase | nn.Module | dict | None = None,
        *,
        weights: TensorDictBase | dict | None = None,
        policy: nn.Module | None = None,
        worker_ids: int | list[int] | None = None,
        **kwargs: Any,
    ) -> None:
        """Sends policy weights to the workers (all of them, or ``worker_ids``).

        Args:
            policy_or_weights: a module whose weights to send, or the weights
                (``TensorDict.from_module`` layout, or a dict of the same); ``None`` sends
                the weights of the collector's own ``policy``.
            weights, policy: the same, by keyword.
            worker_ids: the workers to update.

        Raises:
            RuntimeError: the collector explores with the built-in repeated-random policy,
                which has no weights.
        """
        if self.policy is None:
            raise RuntimeError(
                "this collector explores with the repeated-random policy, which has no "
                "weights; build it with policy=... to explore with a learned one"
            )
        source = policy_weights(policy_or_weights, weights, policy, self.policy)
        if worker_ids is None:
            ids = list(range(len(self._workers)))
        else:
            ids = [worker_ids] if isinstance(worker_ids, int) else list(worker_ids)
        for i in ids:
            self._workers[i].submit("load_policy_weights", source)
        for i in ids:
            self._workers[i].result()

    def shutdown(
        self, timeout: float | None = None, close_env: bool = True, raise_on_error: bool = True
    ) -> None:
        """Stops the workers (TorchRL's name for :meth:`close`)."""
        self.close()

    def _full_view(self) -> list[tuple[int, float, int]]:
        a = self.archive
        return list(zip(a.cells.tolist(), a.score.tolist(), a.length.tolist()))

    def step(self) -> TensorDictBase:
        """Runs one iteration and returns its transitions."""
        t0 = time.perf_counter()
        self._maybe_recompute()
        rows, requests = self.plan_iteration()
        for worker, request in zip(self._workers, requests):
            worker.submit("iterate", *request)
        results = [worker.result() for worker in self._workers]
        td = self.absorb_results(rows, results)
        self.seconds += time.perf_counter() - t0
        return td

    def plan_iteration(self) -> tuple[np.ndarray, list[tuple[Any, ...]]]:
        """Selects the iteration's cells; returns their rows and each worker's request
        (archive changes since the last iteration, new representation parameters or None,
        then the start snapshots, scores and lengths of its share of the cells)."""
        archive = self.archive
        rows = archive.rows(archive.sample(self.num_cells, self.rng))
        snaps = [archive.snapshots[r] for r in rows]
        scores = archive.score[rows].copy()
        lengths = archive.length[rows].copy()
        changes = self._full_view() if self._pending_reset else self._pending_changes
        reset, params = self._pending_reset, self._pending_params
        pool_prob = self.dynamic.sample_prob if self.dynamic is not None else 0.0
        requests = [
            (changes, reset, params, (snaps[a:b], scores[a:b], lengths[a:b], self.steps, pool_prob))
            for a, b in self._splits
        ]
        self._pending_reset, self._pending_params = False, None
        return rows, requests

    def absorb_results(self, rows: np.ndarray, results: list[dict[str, Any]]) -> TensorDictBase:
        """Merges the workers' results into the archive and counters; returns the batch."""
        batch = self._merge(results)
        batch["start_scores"] = self.archive.score[rows].astype(np.float64)
        self._pending_changes = self._update(rows, batch)
        steps = int(batch["valid"].sum())
        self.env_steps += steps
        self.frames += steps * self.frames_per_step
        self._track_milestones()
        self.iterations += 1
        return self._to_tensordict(batch, rows)

    def _track_milestones(self) -> None:
        """Records the frame count at which the best finished score first reached a value."""
        best = self.archive.done_score
        if best is not None and (not self.score_milestones or best > self.score_milestones[-1][1]):
            self.score_milestones.append((self.frames, best))

    @staticmethod
    def _merge(results: list[dict[str, Any]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        offset = 0
        for name in ("actions", "rewards", "cells", "valid", "done", "terminated"):
            out[name] = np.concatenate([r[name] for r in results])
        envs, snaps, pools = [], [], []
        for r in results:
            envs.append(r["cand_env"] + offset)
            snaps.extend(r["cand_snapshots"])
            offset += len(r["rewards"])
            if r["pool"] is not None:
                pools.append(r["pool"])
        out["cand_env"] = np.concatenate(envs)
        for name in ("cand_step", "cand_cell", "cand_score", "cand_length"):
            out[name] = np.concatenate([r[name] for r in results])
        out["cand_snapshots"] = snaps
        out["pool"] = np.concatenate(pools) if pools else None
        if results[0]["observations"] is not None:
            firsts = [r["observations"][0] for r in results]
            nexts = [r["observations"][1] for r in results]
            out["observations"] = (
                {k: np.concatenate([f[k] for f in firsts]) for k in firsts[0]},
                {k: np.concatenate([n[k] for n in nexts]) for k in nexts[0]},
            )
        return out

    def _update(self, rows: np.ndarray, batch: dict[str, Any]) -> list[tuple[int, float, int]]:
        archive = self.archive
        log = archive.log
        b = len(rows)
        start_entry = archive.traj_entry[rows].copy()
        start_score = archive.score[rows].copy()
        start_length = archive.length[rows].copy()
        last_entry = start_entry.copy()
        appended = np.full(b, -1, dtype=np.int64)  # last rollout step already in the log
        found_new = np.zeros(b, dtype=bool)
        changes: list[tuple[int, float, int]] = []
        actions, rewards = batch["actions"], batch["rewards"]

        def extend_log(env: int, t: int) -> int:
            """Appends rollout ``env``'s steps up to ``t`` (once); returns the entry of ``t``."""
            if t > appended[env]:
                lo = appended[env] + 1
                last_entry[env] = log.append_chain(
                    int(last_entry[env]), actions[env, lo : t + 1], rewards[env, lo : t + 1]
                )
                appended[env] = t
            return int(last_entry[env])

        order = np.lexsort((batch["cand_step"], batch["cand_env"]))
        for j in order:
            env, t = int(batch["cand_env"][j]), int(batch["cand_step"][j])
            cell = int(batch["cand_cell"][j])
            score, length = float(batch["cand_score"][j]), int(batch["cand_length"][j])
            if not archive.would_accept(cell, score, length):
                continue
            entry = extend_log(env, t)
            is_new = cell not in archive
            stored = archive.offer(
                cell, score, length, batch["cand_snapshots"][j], entry, self.frames
            )
            if stored:
                changes.append((cell, score, length))
                found_new[env] |= is_new
        if self.record_finished_min_score is not None:
            for env, t in zip(*np.nonzero(batch["done"])):
                score = float(start_score[env] + rewards[env, : t + 1].sum(dtype=np.float64))
                if score < self.record_finished_min_score:
                    continue
                entry = extend_log(int(env), int(t))
                archive.add_finished(entry, score, int(start_length[env] + t + 1))
        archive.mark_chosen(rows, found_new)
        self._add_seen(batch["cells"], batch["valid"])
        if archive.weights.reset_on_improve and changes:
            # as the reference does: cells stored this iteration start again from zero
            # counts, including the visits of the rollouts that stored them
            archive.reset_counters(np.unique([c for c, _, _ in changes]))
        if batch["pool"] is not None and self.dynamic is not None:
            self.pool.add(batch["pool"])
        return changes

    def _add_seen(self, cells: np.ndarray, valid: np.ndarray) -> None:
        sentinel = np.iinfo(np.int64).min
        s = np.sort(np.where(valid, cells, sentinel), axis=1)
        first = np.ones_like(s, dtype=bool)
        first[:, 1:] = s[:, 1:] != s[:, :-1]
        first &= s != sentinel
        keys, counts = np.unique(s[first], return_counts=True)
        present = np.fromiter((int(k) in self.archive for k in keys), dtype=bool, count=len(keys))
        self.archive.add_seen(keys[present], counts[present])

    def _to_tensordict(self, batch: dict[str, Any], rows: np.ndarray) -> TensorDictBase:
        b, steps = batch["rewards"].shape
        valid = batch["valid"]
        start_cells = self.archive.cells[rows]
        next_cells = batch["cells"]
        cells = np.concatenate([start_cells[:, None], next_cells[:, :-1]], axis=1)
        start_scores = batch["start_scores"][:, None]  # as selected, before this update
        score = start_scores + np.cumsum(batch["rewards"], axis=1, dtype=np.float64)
        done = batch["done"]
        # a rollout the step budget cuts is abandoned by the collector: truncated, as a
        # TorchRL collector marks the end of a trajectory it will not continue
        last = valid.sum(1) - 1
        cut = np.zeros_like(done)
        ends = np.flatnonzero((last >= 0) & ~done[np.arange(b), np.maximum(last, 0)])
        cut[ends, last[ends]] = True
        terminated = batch["terminated"]
        truncated = (done & ~terminated) | cut
        traj_ids = self.iterations * self.num_cells - self.num_cells + np.arange(b)
        td = TensorDict(
            {
                "action": torch.from_numpy(batch["actions"]),
                "cell": torch.from_numpy(cells),
                "start_cell": torch.from_numpy(start_cells).unsqueeze(-1).expand(b, steps),
                "next": {
                    "reward": torch.from_numpy(batch["rewards"]).unsqueeze(-1),
                    "done": torch.from_numpy(done | cut).unsqueeze(-1),
                    "terminated": torch.from_numpy(terminated).unsqueeze(-1),
                    "truncated": torch.from_numpy(truncated).unsqueeze(-1),
                    "cell": torch.from_numpy(next_cells),
                    "score": torch.from_numpy(score),
                },
                "collector": {
                    "mask": torch.from_numpy(valid),
                    "traj_ids": torch.from_numpy(traj_ids).unsqueeze(-1).expand(b, steps),
                },
            },
            batch_size=[b, steps],
        )
        if "observations" in batch:
            first, nxt = batch["observations"]
            for key, values in nxt.items():
                before = np.concatenate([first[key][:, None], values[:, :-1]], axis=1)
                td.set(key, torch.from_numpy(before))
                td.set(("next", key), torch.from_numpy(values))
        td.set_non_tensor("stats", self.stats())
        return td

    # -- dynamic representation ------------------------------------------------------
    def _maybe_recompute(self) -> None:
        dyn = self.dynamic
        if dyn is None:
            return
        if not (self.env_steps >= self.next_recompute or len(self.archive) > dyn.max_cells):
            return
        if self.pool.size < 2:
            self.next_recompute = self.env_steps + dyn.first_recompute_steps
            return
        self.recompute_representation()

    def recompute_representation(self) -> tuple[int, int, int]:
        """Searches new (w, h, d) on the pool, re-keys the archive, clears the pool."""
        dyn = self.dynamic
        old = self.cell_repr.params
        params, info = self.search.search(self.pool.data(), old, self.rng)
        self.cell_repr.set_params(*params)
        keys = self._rekey_archive()
        self.archive = self.archive.rebuild(keys)
        self.pool.clear()
        self.next_recompute = self.env_steps + dyn.recompute_interval_steps
        self._pending_reset = True
        self._pending_params = self.cell_repr.state_dict()
        record = {
            "frames": self.frames,
            "steps": self.env_steps,
            "w": params[0],
            "h": params[1],
            "d": params[2],
            "cells_after": len(self.archive) - int((self.archive.cells == DONE_CELL).sum()),
            **info,
        }
        self.representation_history.append(record)
        return params

    def _rekey_archive(self) -> np.ndarray:
        archive = self.archive
        keys = archive.cells.copy()
        rows = np.flatnonzero(keys != DONE_CELL)
        shape = (210, 160)
        for chunk in np.array_split(rows, max(1, len(rows) // 512)):
            if len(chunk) == 0:
                continue
            frames = np.stack(
                [ALEBackend.screen_of(decode_snapshot(archive.snapshots[r]), shape) for r in chunk]
            )
            keys[chunk] = self.cell_repr.cells(torch.from_numpy(frames)).numpy()
        return keys

    # -- reporting / persistence -----------------------------------------------------
    def stats(self) -> dict[str, Any]:
        """Frames, time, throughput and the archive statistics."""
        out = {
            "frames": self.frames,
            "env_steps": self.env_steps,
            "iterations": self.iterations,
            "seconds": self.seconds,
            "frames_per_second": self.frames / self.seconds if self.seconds > 0 else 0.0,
            **self.archive.stats(),
        }
        if isinstance(self.cell_repr, DownscaleCells):
            out["representation"] = list(self.cell_repr.params)
        return out

    def counters(self) -> dict[str, Any]:
        """Counters, RNG state and representation parameters (JSON-serialisable)."""
        return {
            "frames": self.frames,
            "env_steps": self.env_steps,
            "iterations": self.iterations,
            "seconds": self.seconds,
            "rng": self.rng.bit_generator.state,
            "cell_repr": self.cell_repr.state_dict(),
            "representation_history": self.representation_history,
            "score_milestones": self.score_milestones,
            "next_recompute": getattr(self, "next_recompute", None),
        }

    def load_counters(self, state: dict[str, Any]) -> None:
        """Restores :meth:`counters`."""
        self.frames = state["frames"]
        self.env_steps = state["env_steps"]
        self.iterations = state["iterations"]
        self.seconds = state["seconds"]
        self.rng.bit_generator.state = state["rng"]
        self.cell_repr.load_state_dict(state["cell_repr"])
        self._pending_params = self.cell_repr.state_dict()
        self._pending_reset = True
        self.representation_history = state.get("representation_history", [])
        self.score_milestones = [tuple(m) for m in state.get("score_milestones", [])]
        if state.get("next_recompute") is not None:
            self.next_recompute = state["next_recompute"]

    def state_dict(self) -> dict[str, Any]:
        """Everything a resume needs: :meth:`counters`, the archive and the frame pool."""
        state: dict[str, Any] = {
            "counters": self.counters(),
            "archive": self.archive.state_dict(),
        }
        if self.dynamic is not None:
            state["pool"] = self.pool.data()
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restores :meth:`state_dict` (the workers get the whole archive view next)."""
        self.archive = Archive.from_state_dict(state_dict["archive"], self.cell_repr.decode)
        self.load_counters(state_dict["counters"])
        if self.dynamic is not None and state_dict.get("pool") is not None:
            self.pool.clear()
            self.pool.add(state_dict["pool"])

    def save(self, out_dir: str | os.PathLike, config: dict[str, Any] | None = None) -> None:
        """Writes ``archive.npz``, ``collector.json`` (and the frame pool) under ``out_dir``."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        if self.dynamic is not None:
            tmp = out / "pool.npz.tmp"
            with open(tmp, "wb") as fh:
                np.savez(fh, frames=self.pool.data())
            os.replace(tmp, out / "pool.npz")
        self.archive.save(out / "archive.npz")
        state = {"collector": self.counters(), "config": config or {}}
        if self.dynamic is not None:
            state["dynamic"] = asdict(self.dynamic)
        tmp = out / "collector.json.tmp"
        tmp.write_text(json.dumps(state, indent=1, default=_json_default))
        os.replace(tmp, out / "collector.json")

    def restore_from(self, out_dir: str | os.PathLike) -> None:
        """Loads the archive and counters saved by :meth:`save` (resume).

        Raises:
            CheckpointError: a file missing, truncated or corrupt (named in the message).
        """
        out = Path(out_dir)
        state = read_json(out / "collector.json", required=("collector", "config"))
        try:
            self.archive = Archive.load(
                out / "archive.npz", fields_fn=self.cell_repr.decode, weights=self.archive.weights
            )
        except ArchiveError as err:
            raise CheckpointError(str(err)) from err
        try:
            self.load_counters(state["collector"])
        except (KeyError, TypeError, ValueError) as err:
            raise CheckpointError(
                f"{out / 'collector.json'}: collector state unreadable ({err!r})"
            ) from err
        if self.dynamic is not None and (out / "pool.npz").exists():
            try:
                with np.load(out / "pool.npz", allow_pickle=False) as pool:
                    frames = pool["frames"]
            except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile) as err:
                raise CheckpointError(f"{out / 'pool.npz'} is truncated or corrupt") from err
            self.pool.clear()
            self.pool.add(frames)

    def close(self) -> None:
        """Stops the workers and closes the envs (and a Ray instance it started)."""
        for worker in self._workers:
            worker.close()
        if self._started_ray:
            import ray

            ray.shutdown()
            self._started_ray = False


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj)}")
