"""The cell-representation interface: a tensordict in, one integer cell key per batch entry out.

A representation maps the observation of a batch of states to ``int64`` keys (``>= 0``).
:data:`DONE_CELL` is reserved for the virtual end-of-episode cell (SI 16). Representations
that know the game (Montezuma's Revenge, Pitfall) can also decode keys into named fields
(``level``, ``room``, ...) used for statistics and selection weights.
"""

from __future__ import annotations

import abc
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase

__all__ = ["DONE_CELL", "CellRepresentation"]

DONE_CELL = -1
"""Key of the virtual end-of-episode cell; never produced by a representation."""


class CellRepresentation(abc.ABC):
    """Base class of cell representations.

    Subclasses implement :meth:`cells` on the observation tensor named by :attr:`in_key`;
    the default ``__call__`` reads it from a tensordict (its ``"next"`` entry when present).

    Attributes:
        in_key: the observation key the representation reads.
        fields: names of the decoded fields, empty when keys are opaque hashes.
    """

    in_key: str = "observation"
    fields: tuple[str, ...] = ()
    games: tuple[str, ...] = ()
    """Envs whose id contains one of these names (domain cells); empty: any env."""
    reads: str = "the observation"
    """What the :attr:`in_key` entry must hold, in the error for an env without it."""

    @classmethod
    def check_env(cls, env_id: str | None) -> None:
        """Refuses an env that domain-knowledge cells do not know (their cells would mean
        nothing there); representations without :attr:`games` accept any env.

        Raises:
            ValueError: naming the env and the games the representation supports.
        """
        if not cls.games or env_id is None:
            return
        if not any(game in env_id for game in cls.games):
            raise ValueError(
                f"{cls.__name__} reads the memory layout of {', '.join(cls.games)}; "
                f"env {env_id!r} is not one of them (use cells made for that game, or "
                "DownscaleCells, which work on any Atari game)"
            )

    def __call__(self, tensordict: TensorDictBase) -> torch.Tensor:
        """The cells of a tensordict's states (its ``"next"`` states when it has them).

        Raises:
            KeyError: the tensordict has no :attr:`in_key` entry (the message says what the
                representation reads and which entries there are).
        """
        obs = tensordict.get(("next", self.in_key), None)
        if obs is None:
            obs = tensordict.get(self.in_key, None)
        if obs is None:
            present = sorted(str(k) for k in tensordict.keys() if k != "next")
            raise KeyError(
                f"{type(self).__name__} reads {self.reads} from the {self.in_key!r} entry, "
                f"which the env does not write (its entries: {present})"
            )
        return self.cells(obs)

    @abc.abstractmethod
    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        """Maps a batch of observations ``[B, ...]`` to cell keys ``[B]`` (int64)."""

    def decode(self, keys: np.ndarray) -> dict[str, np.ndarray]:
        """Named integer fields of each key (empty for opaque keys)."""
        return {}

    def state_dict(self) -> dict[str, Any]:
        """Parameters that change during a run (saved in checkpoints)."""
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:  # noqa: B027 - optional hook
        """Restores :meth:`state_dict` (nothing to restore for fixed representations)."""
