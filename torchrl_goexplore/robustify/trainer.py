"""The robustification trainer: backward curriculum + clipped PPO + SIL (Algorithm 2, SI 14-15).

One batched env (:func:`~torchrl_goexplore.robustify.envs.make_robustify_env`) holds
``num_envs`` training envs and ``num_sil_envs`` SIL actors with sticky actions / noise on
policy steps, starts from the demonstrations (warm-up replay, budget, lag test), no-ops, the
task's observation transforms, an episode score, the reward scaling of SI 15.2 and the
recurrent-state primers.
An ordinary TorchRL :class:`~torchrl.collectors.Collector` gathers ``[B, T]`` batches; the
trainer reports finished episodes to its
:class:`~torchrl_goexplore.robustify.curriculum.BackwardCurriculum`, copies the new start
points into the tensors the envs read, computes GAE (TorchRL's
:class:`~torchrl.objectives.value.GAE`) from the values the collector recorded
(:func:`next_state_values`) and optimises :class:`~torchrl_goexplore.objectives.PPOSILLoss`
(PPO on the training rows, SIL on the SIL actors' rows), with the recurrent modules in
recurrent mode.

Everything a run needs to go on is in ``checkpoint.pt`` (networks, optimiser, curriculum,
counters), written every ``checkpoint_every_s`` seconds and at the end; a run resumes from it.
It holds only tensors and plain containers and is read with ``weights_only=True``
(:mod:`~torchrl_goexplore.learning.checkpoint`).
"""

from __future__ import annotations

import copy
import json
import tempfile
import time
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import MemoryMappedTensor, TensorDict, TensorDictBase
from torchrl.collectors import Collector, MultiSyncCollector
from torchrl.envs import (
    TransformedEnv,
)

from torchrl_goexplore.collectors.rollouts import RolloutCollector
from torchrl_goexplore.learning.checkpoint import (
    CHECKPOINT_VERSION,
    checkpoint_file,
    load_checkpoint,
    save_checkpoint,
)
from torchrl_goexplore.learning.config import merge_settings
from torchrl_goexplore.learning.trainer import LearningLoop
from torchrl_goexplore.learning.update import (
    compute_advantages,
    make_loss,
    ppo_sil_update,
    stale_actor_keys,
)
from torchrl_goexplore.robustify.config import RobustifyConfig
from torchrl_goexplore.robustify.curriculum import BackwardCurriculum
from torchrl_goexplore.robustify.envs import make_robustify_env, worker_env_factories
from torchrl_goexplore.robustify.evaluation import checkpoint_task_and_config, evaluate_actor
from torchrl_goexplore.robustify.single_env import num_sil_envs
from torchrl_goexplore.robustify.tasks import RobustifyTask, make_networks

__all__ = ["Robustifier"]


class Robustifier(LearningLoop):
    """Trains a policy from demonstrations with the backward curriculum, PPO and SIL.

    Args:
        task: the task (envs, observation pipeline, networks).
        demos: the demonstrations (``TensorDict[T]`` each, from a
            :class:`~torchrl_goexplore.data.DemoBuffer`).
        config: the run's settings.
        out: folder of the checkpoint, logs and plots (nothing is written when None).
        logger: a TorchRL logger (a ``CSVLogger`` under ``out`` by default).

    Examples:
        >>> import numpy as np
        >>> from torchrl_goexplore.data import replay_demonstration
        >>> from torchrl_goexplore.data.extract import ArchiveTrajectory
        >>> task = RobustifyTask("corridor", "corridor", corridor={"length": 4})
        >>> env = task.gym_env()
        >>> traj = ArchiveTrajectory(env.code.copy(), np.array([0, 0, 0, 1.0]), 1.0)
        >>> demo = replay_demonstration(task.gym_env, traj, snapshot_every=1)
        >>> from torchrl_goexplore.learning import PPOConfig
        >>> config = RobustifyConfig(num_envs=2, num_sil_envs=1, ppo=PPOConfig(rollout_len=16))
        >>> trainer = Robustifier(task, [demo], config)
        >>> stats = trainer.train(frames=96)  # 2 batches of (2 + 1 SIL) envs x 16 steps
        >>> trainer.frames
        96
        >>> trainer.close()
    """

    progress_name = "robustify"  # train(frames=N): N more frames
    counter_names = (
        "frames", "policy_frames", "seconds", "iterations", "collect_seconds", "optim_seconds",
    )  # fmt: skip

    def __init__(
        self,
        task: RobustifyTask,
        demos: list[TensorDictBase],
        config: RobustifyConfig | None = None,
        out: str | Path | None = None,
        logger: Any = None,
    ) -> None:
        if not demos:
            raise ValueError("demos must hold at least one demonstration")
        self.task = task
        self.config = (config or RobustifyConfig()).resolved(task)
        self.config.validate()
        self.demos = demos
        cfg = self.config
        torch.manual_seed(cfg.seed)
        self.out = Path(out) if out is not None else None
        self.curriculum = BackwardCurriculum.from_config(demos, cfg)
        self._shared_dir = None
        self.start_points = self._shared(self.curriculum.start_points.clone(), "start_points")
        self.virtual_prob = self._shared(torch.tensor([self._virtual_prob()]), "virtual_prob")
        self.device = torch.device(cfg.device)
        self.actor, self.critic, self.policy = make_networks(task)
        self.actor.to(self.device)
        self.critic.to(self.device)
        self.loss = make_loss(self.actor, self.critic, cfg.ppo).to(self.device)
        self.optimizer = torch.optim.Adam(
            self.loss.parameters(), lr=cfg.ppo.lr, eps=cfg.ppo.adam_eps
        )
        self.num_sil = num_sil_envs(cfg)
        self.env: TransformedEnv | None = None
        self._row_order: torch.Tensor | None = None
        if cfg.workers > 0:
            self.collector = self._worker_collector()
        else:
            self.env = make_robustify_env(task, demos, self.start_points, self.virtual_prob, cfg)
            # the envs stay on the CPU; a learner elsewhere gets each step's data moved to it
            devices = {}
            if self.device.type != "cpu":
                devices = dict(policy_device=self.device, env_device="cpu", storing_device="cpu")
            self.collector = Collector(
                self.env,
                self.policy,
                frames_per_batch=self.env.batch_size[0] * cfg.ppo.rollout_len,
                total_frames=-1,
                return_same_td=True,
                **devices,
            )
            self._yields_buffer = True
        self._iterator: Any = None
        self.frames = 0
        self.policy_frames = 0
        self.seconds = 0.0
        self.iterations = 0
        self.collect_seconds = 0.0
        self.optim_seconds = 0.0
        self.history: list[dict[str, Any]] = []
        self.evaluations: list[dict[str, Any]] = []
        self.episode_scores: list[float] = []
        self._last_checkpoint = time.monotonic()
        self.logger = logger
        if self.logger is None and self.out is not None:
            from torchrl.record.loggers import CSVLogger

            self.out.mkdir(parents=True, exist_ok=True)
            self.logger = CSVLogger("robustify", log_dir=str(self.out))

    @property
    def frames_per_batch(self) -> int:
        """Env steps per collected batch: every env (training and SIL) times ``T``."""
        return (self.config.num_envs + self.num_sil) * self.config.ppo.rollout_len

    # -- setup ---------------------------------------------------------------------
    def _worker_collector(self) -> MultiSyncCollector | RolloutCollector:
        """The collector of ``workers`` workers, each with a share of the envs
        (:func:`~torchrl_goexplore.robustify.envs.worker_env_factories`) and a CPU copy of
        the collection policy: TorchRL's ``MultiSyncCollector`` of processes, or a
        :class:`~torchrl_goexplore.collectors.RolloutCollector` of Ray actors that get the
        curriculum's tensors with every batch request."""
        cfg = self.config
        fns, self._row_order = worker_env_factories(
            self.task, self.demos, self.start_points, self.virtual_prob, cfg, cfg.workers
        )
        policy = self.policy
        if self.device.type != "cpu":
            policy = copy.deepcopy(policy).cpu()
        if cfg.backend == "ray":
            return RolloutCollector(
                fns,
                policy,
                frames_per_batch=[len(f.roles) * cfg.ppo.rollout_len for f in fns],
                shared={"start_points": self.start_points, "virtual_prob": self.virtual_prob},
                backend="ray",
                ray_address=cfg.ray_address,
                seed=cfg.seed,
            )
        return MultiSyncCollector(
            fns,
            policy,
            frames_per_batch=[len(f.roles) * cfg.ppo.rollout_len for f in fns],
            total_frames=-1,
            cat_results=0,
        )

    def _shared(self, tensor: torch.Tensor, name: str) -> torch.Tensor:
        """A tensor the env workers read and the trainer writes.

        Worker processes get file-backed memory maps (``ParallelEnv`` pickles its env
        factories by value, which would copy a shared-memory tensor); in-process envs
        share the tensor itself, and so do Ray actors' factories, whose copies the
        :class:`~torchrl_goexplore.collectors.RolloutCollector` updates with every batch.
        """
        cfg = self.config
        if cfg.backend == "ray" or (cfg.env_workers <= 0 and cfg.workers <= 0):
            return tensor
        if self._shared_dir is None:
            self._shared_dir = tempfile.TemporaryDirectory(prefix="goexplore-curriculum-")
        path = Path(self._shared_dir.name) / f"{name}.memmap"
        return MemoryMappedTensor.from_tensor(tensor, filename=path)

    def _virtual_prob(self) -> float:
        return self.curriculum.virtual_prob() if self.config.curriculum else 1.0

    # -- training ------------------------------------------------------------------
    def iteration(self) -> dict[str, Any]:
        """One batch: collect, report the episodes to the curriculum, optimise, evaluate
        when due."""
        t0 = time.monotonic()
        batch = self.collect(reuse=True)
        t1 = time.monotonic()
        self._report_outcomes(batch)
        stats = self._optimise(batch)
        t2 = time.monotonic()
        self.collect_seconds += t1 - t0
        self.optim_seconds += t2 - t1
        self.seconds += t2 - t0
        n = batch.numel()
        self.frames += n
        self.policy_frames += int(batch.get("loss_mask").sum())
        self.iterations += 1
        stats.update(self._curriculum_stats())
        stats.update(
            frames=self.frames,
            collect_fps=n / max(t1 - t0, 1e-9),
            optim_fps=n / max(t2 - t1, 1e-9),
        )
        self.history.append(stats)
        self.log(stats)
        if self._eval_due(n):
            self.evaluate(self.config.eval_episodes)
        return {**stats, "new_frames": n}

    def postfix(self, stats: dict[str, Any]) -> dict[str, Any]:
        return {
            "start": ",".join(str(int(s)) for s in self.curriculum.start_points[:4]),
            "pv": f"{self.virtual_prob.item():.2f}",
        }

    def _eval_due(self, n: int) -> bool:
        every = self.config.eval_every_frames
        return bool(every) and (self.frames // every) != ((self.frames - n) // every)

    def _report_outcomes(self, batch: TensorDictBase) -> None:
        """Reports every finished training episode of the batch to the curriculum."""
        self.episode_scores += self.curriculum.report_batch(batch, self.config.num_envs)
        self.start_points.copy_(self.curriculum.start_points)
        self.virtual_prob.fill_(self._virtual_prob())

    def _optimise(self, batch: TensorDictBase) -> dict[str, Any]:
        cfg = self.config
        batch = batch.exclude(*stale_actor_keys(self.actor)).to(self.device)
        compute_advantages(batch, self.loss, self.critic)
        stats = ppo_sil_update(
            self.loss,
            self.optimizer,
            batch,
            cfg.num_envs,
            epochs=cfg.ppo.epochs,
            minibatches=cfg.ppo.minibatches,
            max_grad_norm=cfg.ppo.max_grad_norm,
        )
        self._send_weights()
        return stats

    def _send_weights(self) -> None:
        """Gives the collector workers the learner's weights (nothing to do in-process)."""
        if self._row_order is not None:
            self.collector.update_policy_weights_(TensorDict.from_module(self.policy).data.cpu())

    def _curriculum_stats(self) -> dict[str, Any]:
        starts = self.curriculum.start_points.double()
        lengths = self.curriculum.lengths.double()
        stats = {
            "start_mean": float(starts.mean()),
            "start_fraction": float((starts / lengths).mean()),
            "virtual_prob": float(self.virtual_prob),
        }
        for d, s in enumerate(self.curriculum.start_points.tolist()[:10]):
            stats[f"start_{d}"] = s
        if self.episode_scores:
            stats["virtual_score"] = float(np.mean(self.episode_scores[-20:]))
        return stats

    # -- evaluation ----------------------------------------------------------------
    def evaluate(
        self,
        episodes: int = 100,
        num_envs: int = 10,
        max_steps: int | None = None,
        stop_score: float | None = None,
        seed: int = 12345,
        progress: bool = False,
    ) -> dict[str, Any]:
        """Episodes from the true start under the task's stochasticity; logs the result."""
        cfg = self.config
        summary = evaluate_actor(
            self.task,
            cfg,
            self.actor,
            episodes,
            num_envs=num_envs,
            max_steps=max_steps or cfg.eval_max_steps,
            stop_score=stop_score if stop_score is not None else cfg.eval_stop_score,
            seed=seed,
            progress=progress,
        )
        summary["frames"] = self.frames
        self.evaluations.append({k: v for k, v in summary.items() if k != "scores"})
        if self.logger is not None:
            self.logger.log_scalar("eval_mean_score", summary["mean_score"], step=self.frames)
            if "success_rate" in summary:
                self.logger.log_scalar("eval_success_rate", summary["success_rate"], self.frames)
        return summary

    # -- checkpoints ---------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "version": CHECKPOINT_VERSION,
            "task": self.task.to_dict(),
            "config": asdict(self.config),
            **self.learner_state(),
            "curriculum": self.curriculum.state_dict(),
            "evaluations": self.evaluations,
            "episode_scores": self.episode_scores,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.load_learner(state)
        self.curriculum.load_state_dict(state["curriculum"])
        self.evaluations = list(state["evaluations"])
        self.episode_scores = list(state["episode_scores"])
        self.start_points.copy_(self.curriculum.start_points)
        self.virtual_prob.fill_(self._virtual_prob())

    def write_checkpoint(self, folder: Path) -> Path:
        """Writes ``checkpoint.pt`` (atomically), ``summary.json`` and the plots."""
        save_checkpoint(self.state_dict(), folder / "checkpoint.pt")
        (folder / "summary.json").write_text(json.dumps(self.summary(), indent=1))
        from torchrl_goexplore.plot import plot_robustify

        plot_robustify(self.history, self.evaluations, folder, self.curriculum.lengths.tolist())
        return folder / "checkpoint.pt"

    @classmethod
    def from_checkpoint(
        cls,
        path: str | Path,
        demos: list[TensorDictBase],
        out: str | Path | None = None,
        **config_overrides: Any,
    ) -> Robustifier:
        """Rebuilds a trainer from ``checkpoint.pt`` (a file or its folder).

        ``config_overrides`` replace settings of the stored config; a nested ``ppo`` dict
        replaces only the PPO settings it names (``ppo={"lr": 1e-5}``).

        Raises:
            CheckpointError: the checkpoint cannot be read or does not fit ``demos``
                (see :func:`~torchrl_goexplore.learning.checkpoint.load_checkpoint`).
            ValueError: an override that is not a setting.
        """
        names = {f.name for f in fields(RobustifyConfig)}
        unknown = set(config_overrides) - names
        if unknown:
            raise ValueError(f"unknown config entries {sorted(unknown)}; allowed: {sorted(names)}")
        state = load_checkpoint(path)
        file = checkpoint_file(path)
        task, config = checkpoint_task_and_config(state, file)
        config = RobustifyConfig.from_dict(merge_settings(config.to_dict(), config_overrides))
        trainer = cls(task, demos, config, out=out if out is not None else file.parent)
        what = "this run or its demonstrations; resume with the demonstrations it was trained on"
        trainer.resume_from_state(lambda: trainer.load_state_dict(state), file, what)
        return trainer

    def summary(self) -> dict[str, Any]:
        cur = self.curriculum
        return {
            "task": self.task.to_dict(),
            "config": asdict(self.config),
            **self.rates(),
            "policy_frames": self.policy_frames,
            "iterations": self.iterations,
            "demo_lengths": cur.lengths.tolist(),
            "start_points": cur.start_points.tolist(),
            "reached_start": cur.done(),
            "virtual_prob": float(self.virtual_prob),
            "recent_virtual_score": (
                float(np.mean(self.episode_scores[-20:])) if self.episode_scores else None
            ),
            "evaluations": self.evaluations,
        }

    def close(self) -> None:
        super().close()
        if self._shared_dir is not None:
            self._shared_dir.cleanup()
