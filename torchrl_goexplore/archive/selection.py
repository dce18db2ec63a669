"""Cell-selection rules: the weight of each archive row, as a pluggable object.

A rule (:class:`SelectionRule`) is called with an archive and returns one unnormalised
weight per row (0 for the end-of-episode cell, which is never selected). Both archives take
one: :class:`SelectionWeights` is the generic rule of the exploration phase (the Methods'
"Exploration phase"): ``sum_k w_k / sqrt(n_k + 1)`` over the counters ``seen``,
``chosen`` and ``chosen_since_new``; :class:`ActionCountWeights` is policy-based
Go-Explore's ``1 / (1 + w n)`` over the actions taken in a cell. Domain rules subclass a
rule beside the cells they know (the Montezuma's Revenge rule of SI 3.6 is
:class:`~torchrl_goexplore.tasks.montezuma.MontezumaSelectionWeights`); a rule saves as a
dict with its ``kind`` and loads back with :meth:`SelectionRule.from_dict`.
"""

from __future__ import annotations

import abc
from dataclasses import asdict, dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

from torchrl_goexplore.cells.base import DONE_CELL

__all__ = ["ActionCountWeights", "CountedCells", "SelectionRule", "SelectionWeights"]


class CountedCells(Protocol):
    """What the generic rule reads of an archive (an
    :class:`~torchrl_goexplore.archive.Archive`): the cell keys and the visit counters."""

    cells: np.ndarray
    seen: np.ndarray
    chosen: np.ndarray
    chosen_since_new: np.ndarray


class SelectionRule(abc.ABC):
    """A selection rule: ``rule(archive)`` is the unnormalised weight of every row.

    Subclasses are dataclasses with a class attribute ``kind`` naming them in saved files.
    """

    kind: ClassVar[str] = ""

    @abc.abstractmethod
    def __call__(self, archive: Any) -> np.ndarray:
        """The weight of every row of ``archive`` (0 for the end-of-episode cell)."""

    def to_dict(self) -> dict[str, Any]:
        """The rule as JSON-able data (its ``kind`` and fields)."""
        return {"kind": self.kind, **asdict(self)}  # type: ignore[call-overload]

    @staticmethod
    def from_dict(data: dict[str, Any]) -> SelectionRule:
        """The rule of :meth:`to_dict`.

        A domain rule is known once its module is imported (the tasks' rules are, with
        :mod:`torchrl_goexplore.tasks`).

        Raises:
            ValueError: an unknown ``kind`` (naming the known ones).
        """
        data = dict(data)
        kind = data.pop("kind", "counts")
        rules = {cls.kind: cls for cls in _subclasses(SelectionRule) if cls.kind}
        if kind not in rules:
            raise ValueError(
                f"selection rule kind must be one of {sorted(rules)}, got {kind!r} (a task's "
                "rule is known once its module is imported: import torchrl_goexplore.tasks)"
            )
        return rules[kind](**data)


@dataclass
class SelectionWeights(SelectionRule):
    """The generic selection rule: count-based weights.

    Attributes:
        seen, chosen, chosen_since_new: ``w_k`` of ``sum_k w_k / sqrt(n_k + 1)``.
        reset_on_improve: reset a cell's counters when its entry is improved.
        reset_after_iteration: with ``reset_on_improve``, reset the counters of the cells an
            exploration iteration stored once more after the iteration's visits are counted,
            as the published runs do (``False``: only when stored, so the visits of the
            rollouts that stored a cell count).

    Examples:
        >>> from torchrl_goexplore.archive import Archive
        >>> a = Archive(SelectionWeights(seen=1.0))
        >>> _ = a.add_start(1, b"s"); _ = a.offer(2, 0.0, 1, b"t", -1)
        >>> a.add_seen(a.cells, np.array([3, 0]))
        >>> SelectionWeights(seen=1.0)(a).round(3).tolist()
        [0.5, 1.0]
        >>> rule = SelectionWeights(seen=2.0, reset_on_improve=True)
        >>> SelectionWeights.from_dict(rule.to_dict()) == rule
        True
    """

    kind: ClassVar[str] = "counts"

    seen: float = 1.0
    chosen: float = 0.0
    chosen_since_new: float = 0.0
    reset_on_improve: bool = False
    reset_after_iteration: bool = True

    def __post_init__(self) -> None:
        for name in ("seen", "chosen", "chosen_since_new"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} weight must be >= 0, got {getattr(self, name)}")

    def counts(self, archive: CountedCells) -> np.ndarray:
        """``sum_k w_k / sqrt(n_k + 1)`` of every row."""
        return (
            self.seen / np.sqrt(archive.seen + 1.0)
            + self.chosen / np.sqrt(archive.chosen + 1.0)
            + self.chosen_since_new / np.sqrt(archive.chosen_since_new + 1.0)
        )

    def __call__(self, archive: CountedCells) -> np.ndarray:
        """The weight of every row of ``archive`` (0 for the end-of-episode cell)."""
        return np.where(archive.cells == DONE_CELL, 0.0, self.counts(archive))


@dataclass
class ActionCountWeights(SelectionRule):
    """Policy-based Go-Explore's rule: ``1 / (1 + count_weight * n)``, with ``n`` the
    actions taken from states in the cell (outside SIL); 0 for the end-of-episode cell.

    Examples:
        >>> from types import SimpleNamespace
        >>> archive = SimpleNamespace(cells=np.array([3, 4]), action_count=np.array([0, 2]))
        >>> ActionCountWeights(0.5)(archive).tolist()
        [1.0, 0.5]
        >>> SelectionRule.from_dict(ActionCountWeights(2.0).to_dict())
        ActionCountWeights(count_weight=2.0)
    """

    kind: ClassVar[str] = "action_counts"

    count_weight: float = 0.5

    def __post_init__(self) -> None:
        if not self.count_weight >= 0:
            raise ValueError(f"count_weight must be >= 0, got {self.count_weight}")
        self.count_weight = float(self.count_weight)

    def __call__(self, archive: Any) -> np.ndarray:
        weights = 1.0 / (1.0 + self.count_weight * archive.action_count.astype(np.float64))
        return np.where(archive.cells == DONE_CELL, 0.0, weights)


def _subclasses(cls: type) -> list[type]:
    out = [cls]
    for sub in cls.__subclasses__():
        out += _subclasses(sub)
    return out
