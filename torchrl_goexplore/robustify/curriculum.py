"""The backward curriculum of Salimans & Chen (2018) as extended in SI 15.1.

Each demonstration ``d`` of length ``T_d`` has a current start point ``S_d``, initially at
its end. Episodes start from a point drawn around it:

* with probability ``later_prob`` (0.2) uniformly later in the demo, in ``[S_d, T_d)``;
* otherwise uniformly in the spread ``[S_d - spread, S_d]`` (160 frames on Atari, 40 steps on
  Fetch).

Outcomes are reported per start index. Every ``check_every`` reported steps (200 x the
number of demos) each demo's start moves back to the first index ``j`` of the spread such
that the success rate of the episodes started in ``[j, S_d]`` reaches ``threshold`` (0.1;
Salimans & Chen used 0.2). The statistics of the indices it leaves behind are kept, so
episodes sampled later in the demo keep counting. Old outcomes fade: at every check the
counts are multiplied by ``0.5 ** (check_every / half_life)``, so an outcome weighs half
after ``half_life`` reported steps. Without it the failures of the early, untrained policy
at an index outweigh the later successes there for a long time and hold the start point
back (the SI does not say how old outcomes count; ``half_life=None`` keeps them all).

The virtual demonstration (a normal reset from the true start, Algorithm 2 lines 7-9) is
chosen with probability ``p_v = w_v / (w_d + w_v)``, ``w_d = |D| / mean(frames of demo
episodes)`` and ``w_v = 1 / mean(frames of virtual episodes)``; before any episode both means
are 1, and until a virtual episode ends its mean is taken equal to the demos' one.

The state is a handful of tensors (:meth:`state_dict`), so it lives in the trainer process,
goes into checkpoints, and workers only need the current start points.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from tensordict.utils import NestedKey

__all__ = ["BackwardCurriculum", "VIRTUAL_DEMO", "sample_start"]

VIRTUAL_DEMO = -1
"""Demo index of the virtual demonstration (start of the env, ordinary reset)."""

_BATCH_KEYS: dict[str, NestedKey] = {
    "done": "done",
    "demo_id": "demo_id",
    "demo_start": "demo_start",
    "demo_success": "demo_success",
    "episode_steps": "episode_steps",
    "episode_score": "episode_score",
}


def sample_start(
    start_points: torch.Tensor,
    lengths: list[int] | torch.Tensor,
    spread: int,
    later_prob: float,
    virtual_prob: float,
    rng: np.random.Generator,
) -> tuple[int, int]:
    """Draws ``(demo, start index)`` around the current start points (or the virtual demo).

    Shared by :class:`BackwardCurriculum` and the env-side
    :class:`~torchrl_goexplore.robustify.transforms.BackwardStartTransform`, which reads the
    start points from shared tensors.
    """
    if rng.random() < virtual_prob:
        return VIRTUAL_DEMO, 0
    d = int(rng.integers(len(start_points)))
    s, n = int(start_points[d]), int(lengths[d])
    if s < n - 1 and rng.random() < later_prob:
        return d, int(rng.integers(s, n))
    return d, int(rng.integers(max(0, s - spread), s + 1))


class BackwardCurriculum:
    """Start points per demonstration, moved back as success at them is reported.

    Args:
        lengths: length (steps) of each demonstration.
        spread: width of the window of starts behind the start point.
        threshold: success rate over the window that moves the start point back.
        later_prob: share of starts drawn later in the demo than the start point.
        check_every: reported steps between moves (default ``200 * len(lengths)``).
        half_life: reported steps after which an outcome counts half (``None``: outcomes
            never fade).
        use_virtual: whether the virtual demonstration can be chosen.
        seed: seed of the draws.

    Examples:
        >>> cur = BackwardCurriculum([100], spread=10, threshold=0.5, check_every=1, seed=0)
        >>> int(cur.start_points[0])
        99
        >>> cur.report(0, 95, success=False, steps=5)
        >>> int(cur.start_points[0])  # no success in the window yet
        99
        >>> cur.report(0, 93, success=True, steps=5)
        >>> int(cur.start_points[0])  # [89, 99] holds 1 success in 2 starts: back to 89
        89
    """

    def __init__(
        self,
        lengths: list[int],
        spread: int = 40,
        threshold: float = 0.1,
        later_prob: float = 0.2,
        check_every: int | None = None,
        half_life: float | None = 20_000,
        use_virtual: bool = True,
        seed: int = 0,
    ) -> None:
        if not lengths or min(lengths) < 1:
            raise ValueError(f"lengths must be a non-empty list of positive ints, got {lengths}")
        if spread < 0:
            raise ValueError(f"spread must be >= 0, got {spread}")
        if not 0.0 < threshold <= 1.0:
            raise ValueError(f"threshold must be in (0, 1], got {threshold}")
        if not 0.0 <= later_prob < 1.0:
            raise ValueError(f"later_prob must be in [0, 1), got {later_prob}")
        self.lengths = torch.tensor(lengths, dtype=torch.int64)
        self.spread, self.threshold, self.later_prob = spread, threshold, later_prob
        self.check_every = check_every if check_every is not None else 200 * len(lengths)
        if self.check_every < 1:
            raise ValueError(f"check_every must be >= 1, got {self.check_every}")
        if half_life is not None and half_life <= 0:
            raise ValueError(f"half_life must be > 0 or None, got {half_life}")
        self.half_life = half_life
        self.use_virtual = use_virtual
        self.start_points = self.lengths - 1
        width = int(self.lengths.max())
        self.successes = torch.zeros(len(lengths), width, dtype=torch.float64)
        self.trials = torch.zeros(len(lengths), width, dtype=torch.float64)
        self.demo_frames = torch.zeros(2, dtype=torch.float64)  # sum, count
        self.virtual_frames = torch.zeros(2, dtype=torch.float64)
        self.steps_since_check = 0
        self.rng = np.random.default_rng(seed)

    @property
    def num_demos(self) -> int:
        return len(self.lengths)

    @classmethod
    def from_config(cls, demos: list[Any], config: Any) -> BackwardCurriculum:
        """The curriculum over ``demos`` (``TensorDict[T]`` each) with the settings of a
        resolved :class:`~torchrl_goexplore.robustify.RobustifyConfig` (spread, threshold,
        share of later starts, check interval, half-life, virtual demo, seed)."""
        return cls(
            [d.batch_size[0] for d in demos],
            spread=config.spread,
            threshold=config.threshold,
            later_prob=config.later_prob,
            check_every=config.check_every,
            half_life=config.half_life,
            use_virtual=config.use_virtual,
            seed=config.seed,
        )

    def virtual_prob(self) -> float:
        """``p_v`` of Algorithm 2 (0 when the virtual demonstration is not used)."""
        if not self.use_virtual:
            return 0.0
        l_d = self._mean(self.demo_frames, default=1.0)
        # until a virtual episode ends, take it as long as a demo one (p_v = 1 / (|D| + 1)):
        # a default of 1 step would hand most early episodes to the virtual demo
        l_v = self._mean(self.virtual_frames, default=l_d)
        w_d, w_v = self.num_demos / l_d, 1.0 / l_v
        return w_v / (w_d + w_v)

    @staticmethod
    def _mean(acc: torch.Tensor, default: float) -> float:
        return float(acc[0] / acc[1]) if acc[1] > 0 else default

    def sample(self) -> tuple[int, int]:
        """Draws ``(demo, start index)``; ``(VIRTUAL_DEMO, 0)`` for the virtual one."""
        return sample_start(
            self.start_points,
            self.lengths,
            self.spread,
            self.later_prob,
            self.virtual_prob(),
            self.rng,
        )

    def report(self, demo: int, start: int, success: bool, steps: int) -> None:
        """Records the outcome of an episode started at ``start`` of ``demo`` (``steps``
        long: policy steps, for the virtual-demo balance and the check interval)."""
        if demo == VIRTUAL_DEMO:
            self.virtual_frames += torch.tensor([float(steps), 1.0], dtype=torch.float64)
        else:
            if not 0 <= demo < self.num_demos:
                raise IndexError(f"demo {demo} outside 0..{self.num_demos - 1}")
            if not 0 <= start < int(self.lengths[demo]):
                raise IndexError(f"start {start} outside demo {demo}")
            self.trials[demo, start] += 1
            self.successes[demo, start] += int(bool(success))
            self.demo_frames += torch.tensor([float(steps), 1.0], dtype=torch.float64)
        self.steps_since_check += int(steps)
        if self.steps_since_check >= self.check_every:
            self.steps_since_check = 0
            self.update()
            self._fade()

    def report_batch(
        self,
        batch: TensorDictBase,
        num_rows: int | None = None,
        keys: dict[str, NestedKey] | None = None,
    ) -> list[float]:
        """Reports every episode that ended in a collected batch; the curriculum hook of a
        training loop.

        Args:
            batch: a ``[B, T]`` batch of the robustification env (TorchRL layout: the
                episode entries under ``"next"``, as
                :class:`~torchrl_goexplore.robustify.transforms.BackwardStartTransform` and
                ``RewardSum`` write them).
            num_rows: only the first rows report (the training envs; the SIL actors'
                rows follow them and report nothing); ``None``: every row.
            keys: other names for ``"done"``, ``"demo_id"``, ``"demo_start"``,
                ``"demo_success"``, ``"episode_steps"``, ``"episode_score"``.

        Returns:
            The scores of the episodes that started from the virtual demonstration (the
            true start).
        """
        names = dict(_BATCH_KEYS, **(keys or {}))
        nxt = batch.get("next")
        done = nxt.get(names["done"]).reshape(batch.shape).clone()
        if num_rows is not None:
            done[num_rows:] = False
        scores = []
        for b, t in torch.nonzero(done).tolist():
            step = nxt[b, t]
            demo = int(step.get(names["demo_id"]))
            if demo == VIRTUAL_DEMO:
                scores.append(float(step.get(names["episode_score"]).sum()))
            self.report(
                demo,
                int(step.get(names["demo_start"])),
                bool(step.get(names["demo_success"])),
                int(step.get(names["episode_steps"])),
            )
        return scores

    def _fade(self) -> None:
        if self.half_life is not None:
            factor = 0.5 ** (self.check_every / self.half_life)
            self.successes *= factor
            self.trials *= factor

    def update(self) -> None:
        """Moves each start point back where the window's success rate allows."""
        for d in range(self.num_demos):
            s = int(self.start_points[d])
            lo = max(0, s - self.spread)
            # success rate of [j, s] for every j of the window, from the cumulative sums
            succ = self.successes[d, lo : s + 1].flip(0).cumsum(0).flip(0)
            tries = self.trials[d, lo : s + 1].flip(0).cumsum(0).flip(0)
            ok = (tries > 0) & (succ >= self.threshold * tries)
            if ok.any():
                self.start_points[d] = lo + int(torch.nonzero(ok)[0])

    def done(self) -> bool:
        """Whether every demonstration's start point reached the true start."""
        return bool((self.start_points == 0).all())

    def state_dict(self) -> dict[str, Any]:
        return {
            "lengths": self.lengths.clone(),
            "start_points": self.start_points.clone(),
            "successes": self.successes.clone(),
            "trials": self.trials.clone(),
            "demo_frames": self.demo_frames.clone(),
            "virtual_frames": self.virtual_frames.clone(),
            "steps_since_check": self.steps_since_check,
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if not torch.equal(state["lengths"], self.lengths):
            raise ValueError("the checkpoint's curriculum is for demonstrations of other lengths")
        for key in ("start_points", "demo_frames", "virtual_frames"):
            setattr(self, key, state[key].clone())
        for key in ("successes", "trials"):  # version-1 checkpoints hold int64 counts
            setattr(self, key, state[key].to(torch.float64))
        self.steps_since_check = int(state["steps_since_check"])
        self.rng.bit_generator.state = state["rng"]
