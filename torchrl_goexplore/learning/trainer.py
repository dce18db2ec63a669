"""The loop both learning systems share: batches, logs and checkpoints by the wall clock.

:class:`LearningLoop` runs :meth:`~LearningLoop.iteration` (one batch: collect, the
system's bookkeeping, the PPO + SIL update) until a frame target or a time limit, shows a
tqdm bar, logs every scalar of an iteration's statistics through the TorchRL logger and
commits a checkpoint (:meth:`~LearningLoop.save`) every ``config.checkpoint_every_s``
seconds and at the end. Robustification
(:class:`~torchrl_goexplore.robustify.Robustifier`) and policy-based Go-Explore
(:class:`~torchrl_goexplore.policy_explore.PolicyExplorer`) subclass it.
"""

from __future__ import annotations

import abc
import math
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, ClassVar

from tensordict import TensorDictBase

from torchrl_goexplore.learning.update import next_batch

__all__ = ["LearningLoop"]


class LearningLoop(abc.ABC):
    """The train loop of a learner; subclasses set the attributes below and implement
    :meth:`iteration`, :meth:`save` and :meth:`postfix`.

    Attributes:
        config: the run's config (``checkpoint_every_s``, ``collect_threads``).
        collector: a TorchRL collector (or a ``RolloutCollector``) of the training batches.
        out: the run folder (``None``: nothing is written).
        logger: a TorchRL logger, or ``None``.
        frames: the frames trained on so far (what ``train(frames=...)`` counts).
        frames_are_total: ``train(frames=N)`` runs to ``N`` frames in all (``True``) or
            ``N`` more (``False``).
        progress_name: the progress bar's label.
    """

    frames_are_total: ClassVar[bool] = False
    progress_name: ClassVar[str] = "train"

    config: Any
    collector: Any
    out: Path | None
    logger: Any
    frames: int
    _iterator: Iterator[TensorDictBase] | None
    _row_order: Any
    _last_checkpoint: float

    @abc.abstractmethod
    def iteration(self) -> dict[str, Any]:
        """One batch; returns its statistics, with ``new_frames`` (the frames it added)."""

    @abc.abstractmethod
    def save(self, path: str | Path | None = None) -> Path:
        """Commits a checkpoint to ``path`` (default: the run folder); returns its file."""

    def postfix(self, stats: dict[str, Any]) -> dict[str, Any]:
        """The progress bar's postfix after an iteration."""
        return {}

    def train(
        self, frames: int | None = None, minutes: float | None = None, progress: bool = False
    ) -> dict[str, Any]:
        """Trains until ``frames`` (see :attr:`frames_are_total`) or ``minutes`` more
        minutes (whichever first); returns the last iteration's statistics."""
        if frames is None and minutes is None:
            raise ValueError("give frames or minutes (or both)")
        if frames is None:
            target: float = math.inf
        else:
            target = frames if self.frames_are_total else self.frames + frames
        deadline = time.monotonic() + 60.0 * minutes if minutes is not None else math.inf
        bar = None
        if progress:
            from tqdm import tqdm

            initial = self.frames if self.frames_are_total else 0
            bar = tqdm(total=frames, initial=initial, unit="frame", desc=self.progress_name)
        stats: dict[str, Any] = {}
        while self.frames < target and time.monotonic() < deadline:
            stats = self.iteration()
            if bar is not None:
                bar.update(stats["new_frames"])
                bar.set_postfix(self.postfix(stats))
            if self.out is not None and (
                time.monotonic() - self._last_checkpoint >= self.config.checkpoint_every_s
            ):
                self.save()
        if bar is not None:
            bar.close()
        if self.out is not None:
            self.save()
        return stats

    def collect(self) -> TensorDictBase:
        """The next training batch, its rows in the one-process order (workers' batches
        come concatenated in their own)."""
        if self._iterator is None:
            self._iterator = iter(self.collector)
        batch = next_batch(self._iterator, self.config.collect_threads)
        if self._row_order is not None:
            batch = batch[self._row_order]
        return batch

    def log(self, stats: dict[str, Any]) -> None:
        """Every number of ``stats`` through the logger, at the frame count."""
        if self.logger is None:
            return
        for key, value in stats.items():
            if isinstance(value, (int, float)) and key != "frames":
                self.logger.log_scalar(key, float(value), step=self.frames)
