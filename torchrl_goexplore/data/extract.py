"""Extraction of demonstrations from exploration archives (SI 15.1).

* Atari: among all trajectories that reached an end-of-episode state, the shortest of those
  with the highest score, i.e. the trajectory of the virtual end-of-episode cell; one
  demonstration per exploration run.
* Robotics: from one run, the shortest successful trajectory first, then repeatedly the
  successful trajectory with the highest mean difference of actions from those already
  chosen, where the difference of two trajectories is
  ``sum_i I(a_i != b_i) / L`` over their first ``L = min(|a|, |b|)`` actions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cells.base import DONE_CELL

__all__ = [
    "ArchiveTrajectory",
    "action_difference",
    "extract_atari_demo",
    "extract_robotics_demos",
]


@dataclass
class ArchiveTrajectory:
    """A trajectory read from an archive's log: what a demonstration is replayed from.

    Attributes:
        actions: ``[T, ...]`` actions from the episode start.
        rewards: ``[T]`` rewards as the exploration recorded them.
        score: the score the archive holds for it.
        source: where it comes from (an archive path, for reports).
    """

    actions: np.ndarray
    rewards: np.ndarray
    score: float
    source: str = ""

    def __len__(self) -> int:
        return len(self.actions)


def extract_atari_demo(archive: Archive, source: str = "") -> ArchiveTrajectory:
    """The best finished trajectory of one run (the end-of-episode cell of SI 16).

    Raises:
        ValueError: the archive is empty or no episode ever ended in it.

    Examples:
        >>> import numpy as np
        >>> from torchrl_goexplore.archive import Archive
        >>> a = Archive()
        >>> _ = a.add_start(0, b"")
        >>> e = a.log.append_chain(-1, np.array([3, 3, 1]), np.array([0.0, 100.0, 0.0]))
        >>> _ = a.offer(-1, 100.0, 3, b"", e)
        >>> demo = extract_atari_demo(a)
        >>> demo.actions.tolist(), demo.score
        ([3, 3, 1], 100.0)
    """
    if len(archive) == 0:
        raise ValueError("the archive is empty: run the exploration phase first")
    if DONE_CELL not in archive:
        raise ValueError(
            "no trajectory in this archive reached the end of an episode; explore longer"
        )
    actions, rewards = archive.actions_and_rewards(DONE_CELL)
    return ArchiveTrajectory(actions, rewards, float(archive.done_score), source)


def action_difference(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of differing actions over the common prefix length (SI 15.1).

    Examples:
        >>> action_difference(np.array([1, 2, 3, 4]), np.array([1, 2, 0]))
        0.3333333333333333
    """
    n = min(len(a), len(b))
    if n == 0:
        return 0.0
    a, b = np.asarray(a[:n]), np.asarray(b[:n])
    differs = (a != b).reshape(n, -1).any(axis=1)
    return float(differs.mean())


def extract_robotics_demos(
    archive: Archive, count: int = 10, success_score: float = 1.0, source: str = ""
) -> list[ArchiveTrajectory]:
    """Up to ``count`` diverse successful trajectories of one run.

    Successful trajectories are the finished episodes the archive kept
    (``record_finished_min_score`` of the collector) scoring at least ``success_score``.

    Raises:
        ValueError: empty archive, ``count < 1``, or no successful trajectory.
    """
    if count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    if len(archive) == 0:
        raise ValueError("the archive is empty: run the exploration phase first")
    fin = archive.finished
    ok = np.flatnonzero(fin["score"] >= success_score)
    if len(ok) == 0:
        raise ValueError(
            f"no successful trajectory (score >= {success_score}) in this archive; "
            "explore longer, or explore with record_finished_min_score set"
        )
    trajectories = [archive.log.trajectory(int(fin["entry"][i])) for i in ok]
    scores = fin["score"][ok]
    lengths = np.array([len(t[0]) for t in trajectories])
    chosen = [int(np.argmin(lengths))]
    # mean difference from the chosen ones, updated incrementally
    total = np.zeros(len(trajectories))
    while len(chosen) < min(count, len(trajectories)):
        last = trajectories[chosen[-1]][0]
        total += np.array([action_difference(t[0], last) for t in trajectories])
        mean = total / len(chosen)
        mean[chosen] = -1.0
        chosen.append(int(np.argmax(mean)))
    return [
        ArchiveTrajectory(trajectories[i][0], trajectories[i][1], float(scores[i]), source)
        for i in chosen
    ]
