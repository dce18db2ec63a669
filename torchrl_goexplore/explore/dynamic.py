"""DynamicRepresentation: the downscaling representation recomputed during exploration.

SI 3.2-3.5: the workers sample frames into a pool; when the exploration has taken enough
steps since the last search, or the archive outgrew its cap, the collector searches new
downscaling parameters ``(w, h, d)`` on the pool, re-keys every archived cell from the
screen of its snapshot and rebuilds the archive under the new keys.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cells.base import DONE_CELL
from torchrl_goexplore.cells.downscale import (
    DownscaleCells,
    DynamicDownscaleSearch,
    DynamicRepresentationConfig,
    FramePool,
)
from torchrl_goexplore.envs.snapshot import decode_snapshot
from torchrl_goexplore.envs.snapshot_backends import ALEBackend

__all__ = ["DynamicRepresentation"]

#: the ALE screen the archived snapshots hold
_SCREEN = (210, 160)


class DynamicRepresentation:
    """The frame pool, the parameter search and its schedule for one exploration run.

    Args:
        config: when and how to search.
        cell_repr: the downscaling cells whose parameters the search sets.

    Attributes:
        pool: the frames sampled by the workers since the last search.
        next_recompute: the env step count at which the next search is due.
        history: one record per search (frames, steps, the new ``w``, ``h``, ``d``, the
            cells after re-keying, and the search's own figures).
    """

    def __init__(self, config: DynamicRepresentationConfig, cell_repr: DownscaleCells) -> None:
        if not isinstance(cell_repr, DownscaleCells):
            raise ValueError("dynamic representations need cell_repr=DownscaleCells(...)")
        self.config, self.cell_repr = config, cell_repr
        self.pool = FramePool(config.pool_size, config.sample_prob)
        self.search = DynamicDownscaleSearch(
            config.proposals, config.target_fraction, config.min_means
        )
        self.next_recompute = config.first_recompute_steps
        self.history: list[dict[str, Any]] = []

    def due(self, env_steps: int, archive_size: int) -> bool:
        """Whether to search now: the step count reached, or the archive over its cap, and
        a pool of at least two frames (otherwise the next try is postponed)."""
        cfg = self.config
        if not (env_steps >= self.next_recompute or archive_size > cfg.max_cells):
            return False
        if self.pool.size < 2:
            self.next_recompute = env_steps + cfg.first_recompute_steps
            return False
        return True

    def recompute(
        self, archive: Archive, frames: int, env_steps: int, rng: np.random.Generator
    ) -> tuple[Archive, tuple[int, int, int]]:
        """Searches new parameters on the pool, sets them, clears the pool; returns the
        archive re-keyed under them and the parameters."""
        params, info = self.search.search(self.pool.data(), self.cell_repr.params, rng)
        self.cell_repr.set_params(*params)
        archive = archive.rebuild(self._rekey(archive))
        self.pool.clear()
        self.next_recompute = env_steps + self.config.recompute_interval_steps
        self.history.append(
            {
                "frames": frames,
                "steps": env_steps,
                "w": params[0],
                "h": params[1],
                "d": params[2],
                "cells_after": len(archive) - int((archive.cells == DONE_CELL).sum()),
                **info,
            }
        )
        return archive, params

    def _rekey(self, archive: Archive) -> np.ndarray:
        """The key of every archived row under the current parameters, from its screen."""
        keys = archive.cells.copy()
        rows = np.flatnonzero(keys != DONE_CELL)
        for chunk in np.array_split(rows, max(1, len(rows) // 512)):
            if len(chunk) == 0:
                continue
            screens = [
                ALEBackend.screen_of(decode_snapshot(archive.snapshots[r]), _SCREEN) for r in chunk
            ]
            keys[chunk] = self.cell_repr.cells(torch.from_numpy(np.stack(screens))).numpy()
        return keys
