"""Cell-selection rules: the weight of each archive row, as a pluggable object.

A rule is called with the archive and returns one unnormalised weight per row (0 for the
end-of-episode cell, which is never selected). :class:`SelectionWeights` is the generic
rule of the Methods ("Exploration phase"): ``sum_k w_k / sqrt(n_k + 1)`` over the counters
``seen``, ``chosen`` and ``chosen_since_new``. Domain rules subclass it beside the cells
they know (the Montezuma's Revenge rule of SI 3.6 is
:class:`~torchrl_goexplore.cells.domain.MontezumaSelectionWeights`); a rule saves as a dict
with its ``kind`` and loads back with :meth:`SelectionWeights.from_dict`.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:
    from torchrl_goexplore.archive.table import Archive

__all__ = ["SelectionWeights"]


@dataclass
class SelectionWeights:
    """The generic selection rule: count-based weights.

    Attributes:
        seen, chosen, chosen_since_new: ``w_k`` of ``sum_k w_k / sqrt(n_k + 1)``.
        reset_on_improve: reset a cell's counters when its entry is improved.

    Examples:
        >>> from torchrl_goexplore.archive import Archive
        >>> a = Archive(SelectionWeights(seen=1.0))
        >>> _ = a.add_start(1, b"s"); _ = a.offer(2, 0.0, 1, b"t", -1)
        >>> a.add_seen(a.cells, np.array([3, 0]))
        >>> SelectionWeights(seen=1.0)(a).round(3).tolist()
        [0.5, 1.0]
        >>> SelectionWeights.from_dict(SelectionWeights(seen=2.0).to_dict())
        SelectionWeights(seen=2.0, chosen=0.0, chosen_since_new=0.0, reset_on_improve=False)
    """

    kind: ClassVar[str] = "counts"

    seen: float = 1.0
    chosen: float = 0.0
    chosen_since_new: float = 0.0
    reset_on_improve: bool = False

    def __post_init__(self) -> None:
        for name in ("seen", "chosen", "chosen_since_new"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} weight must be >= 0, got {getattr(self, name)}")

    def counts(self, archive: Archive) -> np.ndarray:
        """``sum_k w_k / sqrt(n_k + 1)`` of every row."""
        return (
            self.seen / np.sqrt(archive.seen + 1.0)
            + self.chosen / np.sqrt(archive.chosen + 1.0)
            + self.chosen_since_new / np.sqrt(archive.chosen_since_new + 1.0)
        )

    def __call__(self, archive: Archive) -> np.ndarray:
        """The weight of every row of ``archive`` (0 for the end-of-episode cell)."""
        # imported here: the cells package imports this module for its domain rules
        from torchrl_goexplore.cells.base import DONE_CELL

        return np.where(archive.cells == DONE_CELL, 0.0, self.counts(archive))

    def to_dict(self) -> dict[str, Any]:
        """The rule as JSON-able data (its ``kind`` and fields)."""
        return {"kind": self.kind, **asdict(self)}

    @staticmethod
    def from_dict(data: dict[str, Any]) -> SelectionWeights:
        """The rule of :meth:`to_dict`.

        Raises:
            ValueError: an unknown ``kind`` (naming the known ones).
        """
        import torchrl_goexplore.cells.domain  # noqa: F401 - registers the domain rules

        data = dict(data)
        kind = data.pop("kind", "counts")
        rules = {cls.kind: cls for cls in _subclasses(SelectionWeights)}
        if kind not in rules:
            raise ValueError(f"selection rule kind must be one of {sorted(rules)}, got {kind!r}")
        return rules[kind](**data)


def _subclasses(cls: type) -> list[type]:
    out = [cls]
    for sub in cls.__subclasses__():
        out += _subclasses(sub)
    return out
