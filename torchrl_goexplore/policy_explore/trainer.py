"""The trainer of policy-based Go-Explore: collect with the goal env, update the archive, PPO.

Each iteration a TorchRL :class:`~torchrl.collectors.Collector` gathers ``[B, T]`` steps of
the goal envs (:func:`~torchrl_goexplore.policy_explore.envs.make_goal_env`) with the
goal-conditioned network (:func:`~torchrl_goexplore.modules.goal_policy.
make_goal_conditioned_actor_critic`); then

1. every step updates the :class:`~torchrl_goexplore.policy_explore.goals.archive.PolicyArchive`
   (Algorithm 3, lines 43-46), the score being the episode's game score;
2. each finished return attempt (an episode whose final goal was not its start) counts as
   reached or not (``return_success``: the share of the last ``success_window``; a return
   to the end-of-episode cell reached it by scoring the task's success, also from beside
   the goal's cell);
3. PPO (:class:`~torchrl_goexplore.objectives.PPOSILLoss`, its SIL term on the SIL actors'
   rows) trains on the returning steps only: exploration steps are masked out
   (``loss_mask``) and left out of the update's network passes (:func:`pack_for_update`),
   and the step that reaches the final goal ends the return for GAE.

The plain-PPO control (``config.plain_ppo``) runs the same loop on goal envs with one fixed
goal and the game reward (:class:`~torchrl_goexplore.policy_explore.plain.FixedGoal`):
no state explores and there are no return attempts, so PPO trains on every step.

Everything a run needs to go on is in ``checkpoint.pt`` (networks, optimiser, counters,
history; tensors and plain containers only, read with ``weights_only=True``) and
``policy_archive.npz``, written every ``checkpoint_every_s`` seconds and at the end.
"""

from __future__ import annotations

import copy
import json
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.collectors import Collector

from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.collectors.rollouts import RolloutCollector
from torchrl_goexplore.learning.checkpoint import (
    CheckpointError,
    checkpoint_file,
    save_checkpoint,
)
from torchrl_goexplore.learning.config import merge_settings
from torchrl_goexplore.learning.trainer import LearningLoop
from torchrl_goexplore.learning.update import (
    collection_policy,
    compute_advantages,
    make_loss,
    ppo_sil_update,
    stale_actor_keys,
)
from torchrl_goexplore.policy_explore.checkpoint import (
    ARCHIVE_FILE,
    CHECKPOINT_KIND,
    CHECKPOINT_VERSION,
    NEXT_STEP,
    load_policy_checkpoint,
)
from torchrl_goexplore.policy_explore.config import PolicyExploreConfig
from torchrl_goexplore.policy_explore.envs import goal_env_factories, make_goal_env
from torchrl_goexplore.policy_explore.goals.archive import PolicyArchive
from torchrl_goexplore.policy_explore.learning import (
    end_returns_at_goal,
    make_policy_networks,
    pack_for_update,
)
from torchrl_goexplore.policy_explore.tasks import archive_settings, make_cells, run_task

__all__ = ["PolicyExplorer"]


class PolicyExplorer(LearningLoop):
    """Policy-based Go-Explore on a task's env (an ALE game, a robot maze): goal envs,
    archive, PPO (+ SIL).

    What depends on the task (env, observation transforms, networks, goal cells, frames a
    step, task statistics such as rooms or success, the cells' picture) comes from its
    hooks (:mod:`~torchrl_goexplore.policy_explore.tasks`).

    Args:
        config: the run's settings.
        out: folder of the checkpoint, archive, logs, plots and ``summary.json`` (nothing
            is written when ``None``).
        logger: a TorchRL logger (a ``CSVLogger`` under ``out`` by default).

    Examples:
        >>> from torchrl_goexplore.policy_explore.config import PolicyExplorePPOConfig
        >>> config = PolicyExploreConfig(num_envs=2, num_sil_envs=0, hidden=8, widths=(2, 2, 2),
        ...                              ppo=PolicyExplorePPOConfig(rollout_len=8))
        >>> explorer = PolicyExplorer(config)
        >>> stats = explorer.train(frames=128)  # 2 batches of 2 envs x 8 steps x 4 frames
        >>> explorer.frames, explorer.summary()["cells"] >= 1
        (128, True)
        >>> explorer.close()
    """

    frames_are_total = True  # train(frames=N): N emulator frames in all
    progress_name = "policy-explore"
    counter_names = (
        "frames", "steps", "sil_steps", "ppo_steps", "seconds", "collect_seconds",
        "archive_seconds", "optim_seconds", "iterations", "return_attempts", "max_score",
    )  # fmt: skip

    def __init__(
        self, config: PolicyExploreConfig, out: str | Path | None = None, logger: Any = None
    ) -> None:
        config.validate()
        self.config = cfg = config
        torch.manual_seed(cfg.seed)
        self.out = Path(out) if out is not None else None
        self.task = run_task(cfg)
        self.cells = make_cells(cfg.cells, cfg.env_id)
        self._success = self.task.goal_success_score()
        self.archive = PolicyArchive(**archive_settings(cfg))
        self._task_keys: tuple[str, ...] = ()  # the task's own statistics (goal_progress)
        self.device = torch.device(cfg.device)
        self.actor, self.critic, self.gru = make_policy_networks(cfg)
        self.actor.to(self.device)
        self.critic.to(self.device)
        self.policy = collection_policy(self.actor, self.critic)
        self.loss = make_loss(self.actor, self.critic, cfg.ppo).to(self.device)
        self.optimizer = torch.optim.Adam(
            self.loss.parameters(), lr=cfg.ppo.lr, eps=cfg.ppo.adam_eps
        )
        self.num_sil = cfg.num_sil_envs if cfg.ppo.sil_coef > 0 else 0
        self.env: Any = None
        self._row_order: torch.Tensor | None = None
        self.collector = self._make_collector()
        self._iterator: Any = None
        self.frames = 0  # emulator frames of the exploring envs (SIL steps count none)
        self.steps = 0
        self.sil_steps = 0
        self.ppo_steps = 0
        self.seconds = 0.0
        self.collect_seconds = 0.0
        self.archive_seconds = 0.0
        self.optim_seconds = 0.0
        self.iterations = 0
        self.max_score: float | None = None
        self.returns: deque[bool] = deque(maxlen=cfg.success_window)
        self.return_attempts = 0
        self.history: list[dict[str, Any]] = []
        self._last_checkpoint = time.monotonic()
        self.logger = logger
        if self.logger is None and self.out is not None:
            from torchrl.record.loggers import CSVLogger

            self.out.mkdir(parents=True, exist_ok=True)
            self.logger = CSVLogger("policy_explore", log_dir=str(self.out))

    def _make_collector(self) -> Collector | RolloutCollector:
        """A TorchRL ``Collector`` of the goal env in this process, or, with
        ``config.workers``, a :class:`~torchrl_goexplore.collectors.RolloutCollector` whose
        workers' archives load this one's before every batch."""
        cfg = self.config
        primers = [self.gru.make_tensordict_primer()]
        on_cpu = self.device.type == "cpu"
        if cfg.workers == 0:
            self.env = make_goal_env(cfg, self.archive, primers, num_sil_envs=self.num_sil)
            # the envs stay on the CPU; a learner elsewhere gets each step's data moved to it
            devices = {}
            if not on_cpu:
                devices = dict(policy_device=self.device, env_device="cpu", storing_device="cpu")
            return Collector(
                self.env,
                self.policy,
                frames_per_batch=self.env.batch_size[0] * cfg.ppo.rollout_len,
                total_frames=-1,
                **devices,
            )
        fns, sizes, self._row_order = goal_env_factories(
            cfg, self.archive, primers, cfg.workers, self.num_sil
        )
        return RolloutCollector(
            fns,
            self.policy if on_cpu else copy.deepcopy(self.policy).cpu(),
            frames_per_batch=[n * cfg.ppo.rollout_len for n in sizes],
            shared={"archive": self.archive},
            backend=cfg.backend,
            ray_address=cfg.ray_address,
            seed=cfg.seed,
        )

    # -- training ------------------------------------------------------------------
    def postfix(self, stats: dict[str, Any]) -> dict[str, Any]:
        task = {k: stats[k] for k in self._task_keys if stats.get(k) is not None}
        return {"cells": stats["cells"], **task, "score": stats["max_score"]}

    def iteration(self) -> dict[str, Any]:
        """One batch: collect, update the archive and the return statistics, optimise."""
        t0 = time.monotonic()
        batch = self.collect()
        t1 = time.monotonic()
        before = self.archive.frames
        self._bookkeep(batch)
        t2 = time.monotonic()
        stats = self._optimise(batch)
        t3 = time.monotonic()
        new_frames = self.archive.frames - before
        self.frames = self.archive.frames
        self.steps += batch.numel()
        self.collect_seconds += t1 - t0
        self.archive_seconds += t2 - t1
        self.optim_seconds += t3 - t2
        self.seconds += t3 - t0
        self.iterations += 1
        stats.update(self._progress())
        stats.update(
            new_frames=new_frames,
            collect_fps=new_frames / max(t1 - t0, 1e-9),
            optim_fps=new_frames / max(t3 - t2, 1e-9),
            exploring=float(batch[: self.config.num_envs].get("exploring").float().mean()),
        )
        self.history.append({k: v for k, v in stats.items() if not k.startswith("loss_")})
        self.log(stats)
        return stats

    def _bookkeep(self, batch: TensorDictBase) -> None:
        """The archive update from every step, return outcomes, the best score."""
        cells = self.cells
        # the representation reads what it needs (Fetch's cells read the target too)
        batch.set("cell", cells(batch.exclude("next")))
        batch.set(("next", "cell"), cells(batch.get("next")))
        train = batch[: self.config.num_envs]  # the SIL actors' rows explore nothing
        self.archive.update_from_batch(train)
        nxt = train.get("next")
        done = nxt.get("done").reshape(train.shape)
        attempts = nxt.get("return_attempt")[done].tolist()
        reached = nxt.get("exploring")[done]
        if self._success is not None:  # the success is the end-of-episode cell, reached
            scored = nxt.get("episode_score").reshape(train.shape)[done] >= self._success
            reached = reached | (scored & (nxt.get("final_goal")[done] == DONE_CELL))
        for attempt, ok in zip(attempts, reached.tolist()):
            if attempt:
                self.returns.append(bool(ok))
                self.return_attempts += 1
        best = float(nxt.get("episode_score").max())
        self.max_score = best if self.max_score is None else max(self.max_score, best)

    def mask_returns(self, batch: TensorDictBase) -> TensorDictBase:
        """Marks, in place, what the update learns from: each return ends where it reaches
        its final goal (:func:`end_returns_at_goal`), and ``loss_mask`` holds the exploring
        envs' returning steps (the SIL actors' rows train the SIL term only)."""
        end_returns_at_goal(batch)
        mask = ~batch.get("exploring")
        mask[self.config.num_envs :] = False
        batch.set("loss_mask", mask)
        return batch

    def update_batch(
        self, batch: TensorDictBase, pack: bool = True
    ) -> tuple[TensorDictBase, TensorDictBase | None]:
        """A masked batch (:meth:`mask_returns`) as the update reads it, the exploring envs'
        rows and the SIL actors' (``None`` without): on the learner's device, without the
        actor's stale outputs, with advantages, and with ``pack`` only the steps the update
        reads (:func:`pack_for_update`)."""
        batch = batch.exclude(*stale_actor_keys(self.actor)).to(self.device)
        compute_advantages(batch, self.loss, self.critic)
        if pack:
            return pack_for_update(batch, self.config.num_envs)
        num_envs = self.config.num_envs
        return batch[:num_envs], batch[num_envs:] if batch.shape[0] > num_envs else None

    def update(
        self, ppo_rows: TensorDictBase, sil_rows: TensorDictBase | None = None
    ) -> dict[str, float]:
        """PPO + SIL on the rows of an update batch (:meth:`update_batch`) with the run's
        epochs and minibatches; the mean of each loss term."""
        cfg = self.config
        return ppo_sil_update(
            self.loss,
            self.optimizer,
            ppo_rows,
            cfg.num_envs,
            epochs=cfg.ppo.epochs,
            minibatches=cfg.ppo.minibatches,
            max_grad_norm=cfg.ppo.max_grad_norm,
            sil_rows=sil_rows,
        )

    def _optimise(self, batch: TensorDictBase) -> dict[str, Any]:
        cfg = self.config
        mask = self.mask_returns(batch).get("loss_mask")
        returning = int(mask[: cfg.num_envs].sum())
        self.ppo_steps += returning
        self.sil_steps += max(0, batch.shape[0] - cfg.num_envs) * batch.shape[1]
        replayed = int(batch.get("sil_mask")[cfg.num_envs :].sum())
        if returning == 0 and replayed == 0:
            return {"ppo_steps": 0, "sil_replayed": 0}  # nothing to learn from: every step explored
        losses = self.update(*self.update_batch(batch))
        if self._row_order is not None:  # the workers act with the new weights
            self.collector.update_policy_weights_(self.policy)
        return {
            "ppo_steps": returning,
            "sil_replayed": replayed,
            **{k: v for k, v in losses.items() if k.startswith("loss_")},
        }

    def _progress(self) -> dict[str, Any]:
        stats = self.archive.stats()
        task = self.task.goal_progress(self.config, self.cells, self.archive)
        self._task_keys = tuple(task)
        return {
            "frames": self.frames,
            "cells": stats["cells"],
            **task,
            "max_score": self.max_score,
            "max_cell_score": stats["max_score"],
            "return_success": float(np.mean(self.returns)) if self.returns else None,
            "return_attempts": self.return_attempts,
        }

    # -- checkpoints ---------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything but the archive (saved beside it, :meth:`save`)."""
        return {
            "version": CHECKPOINT_VERSION,
            "kind": CHECKPOINT_KIND,
            "config": self.config.to_dict(),
            **self.learner_state(),
            "returns": list(self.returns),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.load_learner(state)
        self.returns = deque((bool(r) for r in state.get("returns", [])), self.returns.maxlen)

    def write_checkpoint(self, folder: Path) -> Path:
        """Writes ``policy_archive.npz``, ``checkpoint.pt`` (each atomically),
        ``summary.json``, ``progress.png`` and ``cells.png`` (the task's picture of the
        archive's cells: position grids, a maze map); returns the checkpoint's path."""
        self.archive.save(folder / ARCHIVE_FILE)
        file = save_checkpoint(self.state_dict(), folder / "checkpoint.pt")
        (folder / "summary.json").write_text(json.dumps(self.summary(), indent=1))
        if self.history:
            from torchrl_goexplore.plot import plot_policy_explore

            plot_policy_explore(self.history, folder / "progress.png")
        self.task.draw_goal_cells(self.archive, self.cells, self.config, folder / "cells.png")
        return file

    @classmethod
    def from_checkpoint(
        cls, path: str | Path, out: str | Path | None = None, **config_overrides: Any
    ) -> PolicyExplorer:
        """Rebuilds a trainer from a run folder (``checkpoint.pt`` and the archive beside).

        ``config_overrides`` replace settings of the stored config; a nested ``ppo`` dict
        replaces only the PPO settings it names (``ppo={"lr": 1e-3}``).

        Raises:
            CheckpointError: the checkpoint cannot be read or does not fit this package.
            ArchiveError: the archive beside it cannot be read.
        """
        file = checkpoint_file(path)
        state = load_policy_checkpoint(file)
        try:
            config = PolicyExploreConfig.from_dict(
                merge_settings(state["config"], config_overrides)
            )
            config.validate()
        except (TypeError, ValueError) as err:
            raise CheckpointError(
                f"{file}: the stored config is not one of this package ({err}); {NEXT_STEP}"
            ) from None
        loaded = PolicyArchive.load(file.parent / ARCHIVE_FILE, **archive_settings(config))
        trainer = cls(config, out=out if out is not None else file.parent)

        def load() -> None:
            trainer.load_state_dict(state)
            trainer.archive.load_state_dict(loaded.state_dict())

        trainer.resume_from_state(load, file, f"this package's networks; {NEXT_STEP}")
        return trainer

    def summary(self) -> dict[str, Any]:
        progress = self._progress()
        return {
            **progress,
            **self.rates(),
            "archive_share_of_collection": self.archive_seconds
            / max(self.collect_seconds + self.archive_seconds, 1e-9),
            "steps": self.steps,
            "ppo_steps": self.ppo_steps,
            "sil_steps": self.sil_steps,
            "iterations": self.iterations,
            "success_window": self.config.success_window,
            "config": self.config.to_dict(),
        }
