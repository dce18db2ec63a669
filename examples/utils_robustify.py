"""Factories the robustification examples share (as TorchRL's sota-implementations keep
theirs in ``utils_*.py``): the training parts built from a task, its demonstrations and a
config, and the summary the scripts write. Each script keeps its own loop in the open."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDictBase
from torch import nn
from torchrl.collectors import Collector

from torchrl_goexplore.learning import make_loss
from torchrl_goexplore.objectives import PPOSILLoss
from torchrl_goexplore.robustify import (
    BackwardCurriculum,
    RobustifyConfig,
    RobustifyTask,
    make_networks,
    make_robustify_env,
)


@dataclass
class TrainingParts:
    """What a robustification loop uses: the curriculum and the tensors the envs read it
    through, the networks, the loss and its optimiser, and the TorchRL collector."""

    curriculum: BackwardCurriculum
    start_points: torch.Tensor
    virtual_prob: torch.Tensor
    actor: nn.Module
    critic: nn.Module
    loss: PPOSILLoss
    optimizer: torch.optim.Optimizer
    collector: Collector

    def hook(self, batch: TensorDictBase, num_envs: int) -> list[float]:
        """The curriculum hook: the batch's finished training episodes move the start
        points, which the envs read at their next reset; returns the true-start scores."""
        scores = self.curriculum.report_batch(batch, num_rows=num_envs)
        self.start_points.copy_(self.curriculum.start_points)
        self.virtual_prob.fill_(self.curriculum.virtual_prob())
        return scores


def make_training(
    task: RobustifyTask, demos: list[TensorDictBase], config: RobustifyConfig, total_frames: int
) -> TrainingParts:
    """The backward curriculum over ``demos``, the env of ``config.num_envs`` training envs
    and the SIL actors (they read the start points at reset), the task's networks, clipped
    PPO + SIL with TorchRL's GAE inside, Adam, and a TorchRL ``Collector`` of
    ``config.ppo.rollout_len`` steps per env a batch."""
    curriculum = BackwardCurriculum.from_config(demos, config)
    start_points = curriculum.start_points.clone()
    virtual_prob = torch.tensor([curriculum.virtual_prob()])
    env = make_robustify_env(task, demos, start_points, virtual_prob, config)
    actor, critic, policy = make_networks(task)
    loss = make_loss(actor, critic, config.ppo)
    optimizer = torch.optim.Adam(loss.parameters(), lr=config.ppo.lr, eps=config.ppo.adam_eps)
    collector = Collector(
        env,
        policy,
        frames_per_batch=env.batch_size[0] * config.ppo.rollout_len,
        total_frames=total_frames,
    )
    return TrainingParts(
        curriculum, start_points, virtual_prob, actor, critic, loss, optimizer, collector
    )


def write_summary(out: Path, parts: TrainingParts, result: dict[str, Any], **extra: Any) -> None:
    """Writes and prints ``summary.json``: ``extra``, the curriculum's start points and the
    evaluation's figures (its per-episode scores left out)."""
    summary = {
        **extra,
        "start_points": parts.curriculum.start_points.tolist(),
        **{k: v for k, v in result.items() if k != "scores"},
    }
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    print(json.dumps(summary))
