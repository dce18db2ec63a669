"""GoExploreCollector: Supplementary Algorithm 1 as a TorchRL collector (a ``BaseCollector``).

Each iteration:

1. samples ``num_cells`` rows of the :class:`~torchrl_goexplore.archive.Archive` by weight;
2. restores a batch of envs to them (``reset`` with the ``sim_state`` of
   :class:`~torchrl_goexplore.envs.StateRestoreTransform`);
3. explores ``steps`` steps (or to the episode's end) with a repeated-random policy, maps
   every new state to its cell, and snapshots a state only where its cell is new or better
   (ISBETTER) than what is known;
4. merges the candidates into the archive
   (:func:`~torchrl_goexplore.explore.updates.update_archive`);
5. yields a ``TensorDict[num_cells, steps]`` in TorchRL's layout
   (:func:`~torchrl_goexplore.explore.batches.exploration_batch`), the archive statistics in
   its non-tensor ``"stats"`` entry.

With ``num_workers > 1`` the batch is split across workers (processes or Ray actors, see
:mod:`~torchrl_goexplore.collectors.workers`), each with its own
batched env; the archive stays in the collector's process and workers receive the archive
changes of the previous iteration, so they snapshot only what may be new or better.
The dynamic downscaling representation (SI 3.2-3.5) is recomputed in the collector's
process (:class:`~torchrl_goexplore.explore.dynamic.DynamicRepresentation`); checkpoint files:
:mod:`~torchrl_goexplore.explore.checkpoint`.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from typing import Any

import numpy as np
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.collectors import BaseCollector
from torchrl.envs import EnvBase

from torchrl_goexplore.archive import Archive, SelectionWeights
from torchrl_goexplore.cells.base import CellRepresentation
from torchrl_goexplore.cells.downscale import DownscaleCells, DynamicRepresentationConfig
from torchrl_goexplore.collectors.workers import BACKENDS, WorkerGroup, policy_weights
from torchrl_goexplore.explore.batches import exploration_batch, merge_results
from torchrl_goexplore.explore.dynamic import DynamicRepresentation
from torchrl_goexplore.explore.env import EnvSource
from torchrl_goexplore.explore.kernel import ExplorationKernel
from torchrl_goexplore.explore.updates import update_archive
from torchrl_goexplore.seeds import stream_seed, worker_seed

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
        frames_per_batch: env steps an iteration explores and a batch holds, ``K x steps``
            for ``K`` cells an iteration (10,000: 100 cells of 100 steps, the paper's); steps
            after an episode's end are masked (``("collector", "mask")``), count no frames.
        total_frames: stop after this many frames (``-1``: never), ``frames_per_step`` a step.
        steps: exploration steps per rollout (L, 100).
        frames_per_step: emulator frames per env step; ``None`` reads it from the env: the
            ALE's frame skip (4 for :class:`~torchrl_goexplore.envs.AtariExploreEnvFactory`),
            a torchrl ``GymEnv``'s ``frame_skip`` elsewhere, else 1.
        num_workers: workers; the cells of an iteration are split among them.
        weights: the cell-selection rule.
        archive: continue from an existing archive (resume).
        max_cells, max_snapshot_bytes: archive caps.
        dynamic: recompute the downscaling representation (needs :class:`DownscaleCells`).
        repeat_prob: action-repeat probability (0.95 discrete, 0.9 continuous if None).
        continuous_std: std of the Gaussian before ``tanh`` for continuous actions.
        snapshot_size: fixed snapshot size in bytes (a default per backend if None).
        record_finished_min_score: also keep every finished episode scoring at least this
            (robotics: all successes, diverse demonstrations); ``None``: only the best one.
        seed: seed of selection, policies and envs.
        backend: where workers run: ``"process"`` (spawned processes of this machine; one
            worker runs in the collector's own process) or ``"ray"`` (Ray actors, see
            :mod:`~torchrl_goexplore.collectors.workers`).
        worker_timeout: seconds to wait for a worker's iteration before raising
            :class:`~torchrl_goexplore.collectors.workers.WorkerError`.
        keep_observations: put the observations in the batches (root: before each action,
            ``"next"``: after it), for learners that train on them; off by default, as
            exploration reads only cells.
        ray_address: the Ray cluster to join (``"auto"``, ``"ray://host:10001"``); ``None``:
            a local Ray instance unless Ray is already initialised.

    Examples:
        >>> from torchrl_goexplore.envs import AtariExploreEnvFactory
        >>> from torchrl_goexplore.tasks.montezuma import MontezumaCells
        >>> collector = GoExploreCollector(
        ...     AtariExploreEnvFactory("ALE/MontezumaRevenge-v5"), cell_repr=MontezumaCells(),
        ...     frames_per_batch=40, steps=10, total_frames=400)
        >>> {tuple(batch.shape) for batch in collector}
        {(4, 10)}
        >>> collector.frames >= 400  # 4 frames a step; rollouts end early on a lost life
        True
        >>> collector.close()

        A TorchRL env of a gymnasium MuJoCo task, cells of one's own (the torso's height):

        >>> from torchrl.envs import GymEnv
        >>> from torchrl_goexplore.cells import CellRepresentation
        >>> class HeightCells(CellRepresentation):
        ...     def cells(self, obs):
        ...         return (obs[..., 0] * 10).floor().long()
        >>> collector = GoExploreCollector(lambda: GymEnv("Hopper-v5"),
        ...     cell_repr=HeightCells(), frames_per_batch=20, steps=10, total_frames=40)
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
        frames_per_step: int | None = None,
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
        if frames_per_step is not None and frames_per_step < 1:
            raise ValueError(f"frames_per_step must be >= 1 or None, got {frames_per_step}")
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
        self.dynamic = dynamic
        self.dynamic_repr = None if dynamic is None else DynamicRepresentation(dynamic, cell_repr)
        self.record_finished_min_score = record_finished_min_score
        self.seed = seed
        self.rng = np.random.default_rng(seed)
        self.frames = 0
        self.env_steps = 0
        self.iterations = 0
        self.seconds = 0.0
        self.history: list[dict[str, Any]] = []
        self.score_milestones: list[tuple[int, float]] = []
        split = np.array_split(np.arange(num_cells), num_workers)
        self._splits = [(int(s[0]), int(s[-1]) + 1) for s in split]
        self.policy = policy
        base_kwargs = dict(env_fn=create_env_fn, policy=policy, cell_repr=cell_repr,
                           keep_observations=keep_observations, repeat_prob=repeat_prob,
                           continuous_std=continuous_std, snapshot_size=snapshot_size)  # fmt: skip
        self.backend = backend
        self._workers = WorkerGroup(
            backend,
            ExplorationKernel,
            [
                dict(base_kwargs, num_envs=b - a, seed=worker_seed(seed, w), env_seed=seed)
                for w, (a, b) in enumerate(self._splits)
            ],
            worker_timeout,
            in_process=in_process,
            ray_address=ray_address,
        )
        self.num_workers = num_workers
        start = self._workers.call("start_cell")[0]
        start_cell, start_snap, action_shape, action_dtype, env_frames = start
        self.frames_per_step = frames_per_step or env_frames
        self.start_snapshot = start_snap
        if archive is None:
            archive = Archive(
                weights,
                max_cells=max_cells,
                max_snapshot_bytes=max_snapshot_bytes,
                action_shape=action_shape,
                action_dtype=action_dtype,
            )
            archive.add_start(start_cell, start_snap)
        archive.fields_fn = cell_repr.decode
        self.archive = archive
        self._pending_reset = True  # the workers get the whole archive view first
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
        self._workers.reseed(seed)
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
        ids = [worker_ids] if isinstance(worker_ids, int) else worker_ids
        ids = list(range(len(self._workers))) if ids is None else list(ids)
        self._workers.call("load_policy_weights", [(source,)] * len(ids), ids)

    def __len__(self) -> int:
        # masked steps (after an episode's end) count no frames: no count of batches holds
        raise TypeError(
            "GoExploreCollector has no len(): the batches until total_frames depend on how "
            "often episodes end; follow collector.frames against collector.total_frames"
        )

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
        results = self._workers.call("iterate", requests)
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
        batch = merge_results(results)
        batch["start_scores"] = self.archive.score[rows].astype(np.float64)
        self._pending_changes = self._update(rows, batch)
        steps = int(batch["valid"].sum())
        self.env_steps += steps
        self.frames += steps * self.frames_per_step
        self._track_milestones()
        self.iterations += 1
        # the trajectories of this iteration: ids that continue those of earlier batches
        first_id = (self.iterations - 1) * self.num_cells
        td = exploration_batch(batch, self.archive.cells[rows], first_id)
        td.set_non_tensor("stats", self.stats())
        return td

    def _track_milestones(self) -> None:
        """Records the frame count at which the best finished score first reached a value."""
        best = self.archive.done_score
        if best is not None and (not self.score_milestones or best > self.score_milestones[-1][1]):
            self.score_milestones.append((self.frames, best))

    def _update(self, rows: np.ndarray, batch: dict[str, Any]) -> list[tuple[int, float, int]]:
        changes = update_archive(
            self.archive, rows, batch, self.frames, self.record_finished_min_score
        )
        if batch["pool"] is not None and self.dynamic_repr is not None:
            self.dynamic_repr.pool.add(batch["pool"])
        return changes

    # -- dynamic representation ------------------------------------------------------
    def _maybe_recompute(self) -> None:
        dyn = self.dynamic_repr
        if dyn is not None and dyn.due(self.env_steps, len(self.archive)):
            self.recompute_representation()

    def recompute_representation(self) -> tuple[int, int, int]:
        """Searches new (w, h, d) on the pool, re-keys the archive, clears the pool."""
        if self.dynamic_repr is None:
            raise RuntimeError("this collector has no dynamic representation (dynamic=None)")
        self.archive, params = self.dynamic_repr.recompute(
            self.archive, self.frames, self.env_steps, self.rng
        )
        self._pending_reset = True
        self._pending_params = self.cell_repr.state_dict()
        return params

    @property
    def representation_history(self) -> list[dict[str, Any]]:
        """One record per recomputation of the dynamic representation (none without it)."""
        return [] if self.dynamic_repr is None else self.dynamic_repr.history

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
        """Counters, RNG states (the collector's, each worker's), representation parameters."""
        return {
            "frames": self.frames,
            "env_steps": self.env_steps,
            "iterations": self.iterations,
            "seconds": self.seconds,
            "rng": self.rng.bit_generator.state,
            "cell_repr": self.cell_repr.state_dict(),
            "representation_history": self.representation_history,
            "score_milestones": self.score_milestones,
            "next_recompute": getattr(self.dynamic_repr, "next_recompute", None),
            "worker_random_states": self._workers.random_states(),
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
        self.score_milestones = [tuple(m) for m in state.get("score_milestones", [])]
        if self.dynamic_repr is not None:
            self.dynamic_repr.history = list(state.get("representation_history", []))
            if state.get("next_recompute") is not None:
                self.dynamic_repr.next_recompute = state["next_recompute"]
        # another number of workers splits an iteration's cells otherwise: fresh streams
        fresh = stream_seed(self.seed, "resumed_workers") + self.iterations
        self._workers.load_random_states(state.get("worker_random_states"), fresh)

    def state_dict(self) -> dict[str, Any]:
        """Everything a resume needs: :meth:`counters`, the archive and the frame pool."""
        state: dict[str, Any] = {"counters": self.counters(), "archive": self.archive.state_dict()}
        if self.dynamic_repr is not None:
            state["pool"] = self.dynamic_repr.pool.data()
        return state

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        """Restores :meth:`state_dict` (the workers get the whole archive view next)."""
        self.archive = Archive.from_state_dict(state_dict["archive"], self.cell_repr.decode)
        self.load_counters(state_dict["counters"])
        if self.dynamic_repr is not None and state_dict.get("pool") is not None:
            self.dynamic_repr.pool.clear()
            self.dynamic_repr.pool.add(state_dict["pool"])

    def close(self) -> None:
        """Stops the workers and closes the envs (and a Ray instance it started)."""
        self._workers.close()
