"""The loop both learning systems share: batches, logs and checkpoints by the wall clock.

:class:`LearningLoop` runs :meth:`~LearningLoop.iteration` (one batch: collect, the
system's bookkeeping, the PPO + SIL update) until a frame target or a time limit, shows a
tqdm bar, logs every scalar of an iteration's statistics through the TorchRL logger and
commits a checkpoint (:meth:`~LearningLoop.save`) every ``config.checkpoint_every_s``
seconds and at the end: into :attr:`~LearningLoop.run`, a
:class:`~torchrl_goexplore.runs.RunFolder` (one unit with a manifest of digests, as the
command line runs it), or else straight into the output folder. It also holds what both
keep alike: the learner's part of a checkpoint (networks, optimiser, counters, history:
:meth:`~LearningLoop.learner_state`), the rebuild of a trainer from one
(:meth:`~LearningLoop.resume_from_state`), the throughput figures of a summary and the
shutdown of collector and env. Robustification
(:class:`~torchrl_goexplore.robustify.Robustifier`) and policy-based Go-Explore
(:class:`~torchrl_goexplore.policy_explore.PolicyExplorer`) subclass it.
"""

from __future__ import annotations

import abc
import gc
import math
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, ClassVar

from tensordict import TensorDictBase

from torchrl_goexplore.envs.threads import keep_torch_threads
from torchrl_goexplore.learning.update import load_learner_state, next_batch
from torchrl_goexplore.runs import CheckpointError, RunFolder

__all__ = ["LearningLoop", "frozen_heap"]


@contextmanager
def frozen_heap() -> Iterator[None]:
    """Runs the block with the objects that exist at its start left out of Python's
    cyclic garbage collection (``gc.freeze``), then puts them back.

    A trainer's setup leaves some 400k tracked objects (simulators, demonstrations,
    networks, specs) that live as long as the run; without this, every full collection
    walks them again (on Fetch, 16 + 2 envs: 0.28-0.34 s once every 3-6 batches; 0.374 s
    of collection over six iterations without, 0.031 s with).
    Objects made inside the block are collected as usual.

    Examples:
        >>> import gc
        >>> with frozen_heap():
        ...     gc.get_freeze_count() > 0
        True
        >>> gc.get_freeze_count()
        0
    """
    frozen_before = gc.get_freeze_count() > 0  # someone else's freeze is theirs to undo
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        if not frozen_before:
            gc.unfreeze()


class LearningLoop(abc.ABC):
    """The train loop of a learner; subclasses set the attributes below and implement
    :meth:`iteration`, :meth:`write_checkpoint` and :meth:`postfix`.

    Attributes:
        config: the run's config (``checkpoint_every_s``, ``collect_threads``, ``ppo.lr``).
        collector: a TorchRL collector (or a ``RolloutCollector``) of the training batches.
        env: the training env of the driver's process, or ``None``.
        actor, critic, optimizer: the learner.
        out: the run folder (``None``: nothing is written).
        run: the :class:`~torchrl_goexplore.runs.RunFolder` at ``out`` whose lock the
            caller holds (the command line's), or ``None``: checkpoints then go straight
            into ``out``.
        logger: a TorchRL logger, or ``None``.
        frames: the frames trained on so far (what ``train(frames=...)`` counts).
        seconds, collect_seconds, optim_seconds: time spent in all, collecting, optimising.
        history: one record of statistics per iteration.
        frames_are_total: ``train(frames=N)`` runs to ``N`` frames in all (``True``) or
            ``N`` more (``False``).
        progress_name: the progress bar's label.
        counter_names: the counters a checkpoint keeps (attributes of the trainer).
    """

    frames_are_total: ClassVar[bool] = False
    progress_name: ClassVar[str] = "train"
    counter_names: ClassVar[tuple[str, ...]] = ()

    config: Any
    collector: Any
    env: Any
    actor: Any
    critic: Any
    optimizer: Any
    out: Path | None
    run: RunFolder | None = None
    logger: Any
    frames: int
    seconds: float
    collect_seconds: float
    optim_seconds: float
    history: list[dict[str, Any]]
    _iterator: Iterator[TensorDictBase] | None
    _row_order: Any
    #: the collector yields its own buffer (TorchRL's ``return_same_td``), which its next
    #: batch overwrites
    _yields_buffer: bool = False
    _last_checkpoint: float

    @abc.abstractmethod
    def iteration(self) -> dict[str, Any]:
        """One batch; returns its statistics, with ``new_frames`` (the frames it added)."""

    @abc.abstractmethod
    def summary(self) -> dict[str, Any]:
        """The run's figures (``summary.json``)."""

    @abc.abstractmethod
    def write_checkpoint(self, folder: Path) -> Path:
        """Writes the system's checkpoint files into ``folder``; returns the checkpoint."""

    def save(self, path: str | Path | None = None) -> Path:
        """Commits a checkpoint to ``path`` (default: the run folder); returns its file.

        Raises:
            ValueError: no ``path`` and no run folder.
        """
        if path is None and self.run is not None:
            written: list[Path] = []
            committed = self.run.commit(
                lambda folder: written.append(self.write_checkpoint(folder))
            )
            self._last_checkpoint = time.monotonic()
            return committed / written[0].name
        folder = Path(path) if path is not None else self.out
        if folder is None:
            raise ValueError("no output folder: give path or construct with out=")
        folder.mkdir(parents=True, exist_ok=True)
        file = self.write_checkpoint(folder)
        self._last_checkpoint = time.monotonic()
        return file

    # -- checkpoints ---------------------------------------------------------------
    def learner_state(self) -> dict[str, Any]:
        """The learner's part of a checkpoint: networks, optimiser, counters, history."""
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "counters": {name: getattr(self, name) for name in self.counter_names},
            "history": self.history,
        }

    def load_learner(self, state: dict[str, Any]) -> None:
        """Loads :meth:`learner_state` (the optimiser at this run's learning rate)."""
        load_learner_state(state, self.actor, self.critic, self.optimizer, self.config.ppo.lr)
        for key, value in state["counters"].items():
            setattr(self, key, value)
        self.history = list(state["history"])

    def resume_from_state(self, load: Callable[[], None], file: Path, what: str) -> None:
        """Runs ``load`` (the checkpoint's state into this new trainer); a state that does
        not fit closes the trainer and raises :class:`~torchrl_goexplore.runs.CheckpointError`
        naming ``file`` and ``what`` it must fit, instead of a traceback from the networks.
        """
        try:
            load()
        except (KeyError, ValueError, TypeError, RuntimeError) as err:
            self.close()
            first = str(err).strip().splitlines()[0][:200] if str(err).strip() else ""
            raise CheckpointError(
                f"{file}: the checkpoint does not fit {what} ({type(err).__name__}: {first})"
            ) from None

    def rates(self) -> dict[str, Any]:
        """Frames and seconds so far, and frames per second overall, of collection and of
        optimisation (the figures of a summary; ``None`` for a phase that has not run, such
        as the optimisation of a policy-based run whose steps all explored)."""

        def per_second(seconds: float) -> float | None:
            return self.frames / seconds if seconds > 0 else None

        return {
            "frames": self.frames,
            "seconds": self.seconds,
            "frames_per_second": per_second(self.seconds),
            "collect_frames_per_second": per_second(self.collect_seconds),
            "optim_frames_per_second": per_second(self.optim_seconds),
        }

    def close(self) -> None:
        """Stops the collector and closes the driver's env."""
        with keep_torch_threads():  # TorchRL's env close raises torch's thread count
            self.collector.shutdown()
            if self.env is not None and not self.env.is_closed:
                self.env.close()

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

    def train_and_close(
        self, frames: int | None = None, minutes: float | None = None, progress: bool = False
    ) -> dict[str, Any]:
        """:meth:`train` as a command runs it: Ctrl-C still commits a checkpoint, the
        collector and env are closed in any case; returns :meth:`summary`."""
        try:
            try:
                with frozen_heap():
                    self.train(frames=frames, minutes=minutes, progress=progress)
            except KeyboardInterrupt:
                print("interrupted: writing the checkpoint")
                self.save()
            return self.summary()
        finally:
            self.close()

    def collect(self, *, reuse: bool = False) -> TensorDictBase:
        """The next training batch, its rows in the one-process order (workers' batches
        come concatenated in their own).

        Args:
            reuse: the batch may be the collector's own buffer, valid until the next
                collection overwrites it (what :meth:`iteration` takes: it is done with a
                batch before the next; it saves the copy of every batch that TorchRL's
                collector makes by default); ``False``: a batch the caller may keep.
        """
        if self._iterator is None:
            self._iterator = iter(self.collector)
        batch = next_batch(self._iterator, self.config.collect_threads)
        if self._row_order is not None:
            batch = batch[self._row_order]
        elif self._yields_buffer and not reuse:
            batch = batch.clone()
        return batch

    def log(self, stats: dict[str, Any]) -> None:
        """Every number of ``stats`` through the logger, at the frame count."""
        if self.logger is None:
            return
        for key, value in stats.items():
            if isinstance(value, (int, float)) and key != "frames":
                self.logger.log_scalar(key, float(value), step=self.frames)
