"""Generic cells from downscaled frames, and the dynamic representation search.

A grey frame (``obs_type="grayscale"``, 210x160) is resized to ``w x h`` with area
interpolation and quantised to ``d`` levels as ``floor(p / 255 * d)``; the cell key is a
64-bit hash of the quantised image (Methods "Downscaling on Atari").

Per-step cells use two small matrix products with area-interpolation weights
(:func:`area_weights`). The search, which evaluates 3,000 candidates on a pool of 10,000
frames, computes the same area averages from one summed-area table: the integral of a
piecewise constant image over ``[0, y) x [0, x)`` is bilinear inside each pixel, so
bilinear interpolation of the table at fractional cell borders gives the exact area average
(what OpenCV's ``INTER_AREA`` computes when shrinking).

The search (SI 3.3-3.5): each candidate ``(w, h, d)`` draws every parameter from a geometric
distribution whose mean is the current best value, floored at the minimum means (8, 10.5,
12) and clipped to the bounds (w 1-159, h 1-209, d 2-255). The objective is the normalised
entropy of the frame-to-cell distribution over the pool, divided by
``sqrt(|n - T| / T + 1)`` with ``n`` the number of cells and ``T = 0.125 * len(pool)``; a
candidate is kept when its objective is at least the best.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from torchrl_goexplore.cells.base import CellRepresentation

__all__ = [
    "DownscaleCells",
    "DynamicDownscaleSearch",
    "DynamicRepresentationConfig",
    "FramePool",
    "area_downscale",
    "area_from_rows",
    "area_rows",
    "area_weights",
    "downscale_objective",
    "quantised_keys",
    "summed_area_table",
]

_MASK63 = (1 << 63) - 1


def summed_area_table(frames: torch.Tensor, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """``[N, H, W]`` uint8 frames -> ``[N, H + 1, W + 1]`` summed-area tables.

    ``float32`` is exact here: a 210x160 sum of bytes stays below 2**24.
    """
    f = frames.to(dtype)
    sat = torch.zeros((f.shape[0], f.shape[1] + 1, f.shape[2] + 1), dtype=dtype)
    sat[:, 1:, 1:] = f.cumsum(1).cumsum(2)
    return sat


def area_weights(n_in: int, n_out: int) -> torch.Tensor:
    """``[n_out, n_in]`` matrix of area interpolation along one axis.

    Row ``i`` averages the input over ``[i * n_in / n_out, (i + 1) * n_in / n_out)``, each
    input pixel weighted by the fraction of it that the interval covers.

    Examples:
        >>> area_weights(3, 2)
        tensor([[0.6667, 0.3333, 0.0000],
                [0.0000, 0.3333, 0.6667]])
    """
    scale = n_in / n_out
    lo = torch.arange(n_out, dtype=torch.float64).unsqueeze(1) * scale
    hi = lo + scale
    j = torch.arange(n_in, dtype=torch.float64).unsqueeze(0)
    overlap = (torch.minimum(hi, j + 1) - torch.maximum(lo, j)).clamp(min=0)
    return (overlap / scale).to(torch.float32)


def _edges(n_in: int, n_out: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    pos = torch.arange(n_out + 1, dtype=torch.float64) * (n_in / n_out)
    lo = pos.floor().clamp(max=n_in - 1).to(torch.int64)
    return pos, lo, pos - lo.to(torch.float64)


def area_rows(sat: torch.Tensor, h: int) -> torch.Tensor:
    """Summed-area tables interpolated at the ``h + 1`` row edges: ``[N, h + 1, W + 1]``.

    The first half of :func:`area_downscale`; the search caches it per ``h``.
    """
    _, ly, fy = _edges(sat.shape[1] - 1, h)
    rows0 = sat.index_select(1, ly)
    rows1 = sat.index_select(1, ly + 1)
    return torch.lerp(rows0, rows1, fy.to(sat.dtype).view(1, -1, 1))


def area_from_rows(
    rows: torch.Tensor, n_h: int, w: int, h: int, transposed: bool = False
) -> torch.Tensor:
    """The second half of :func:`area_downscale`: column edges, then the area averages.

    ``transposed=True`` takes ``rows`` as ``[N, W + 1, h + 1]`` (contiguous), which makes the
    column gather a copy of contiguous rows: several times faster for large pools.
    """
    py, _, _ = _edges(n_h, h)
    n_w = (rows.shape[1] if transposed else rows.shape[2]) - 1
    px, lx, fx = _edges(n_w, w)
    if transposed:
        c0 = rows.index_select(1, lx)
        c1 = rows.index_select(1, lx + 1)
        grid = torch.lerp(c0, c1, fx.to(rows.dtype).view(1, -1, 1)).transpose(1, 2)
    else:
        c0 = rows.index_select(2, lx)
        c1 = rows.index_select(2, lx + 1)
        grid = torch.lerp(c0, c1, fx.to(rows.dtype).view(1, 1, -1))
    area = (py[1:] - py[:-1]).view(-1, 1) * (px[1:] - px[:-1]).view(1, -1)
    sums = grid[:, 1:, 1:] - grid[:, :-1, 1:] - grid[:, 1:, :-1] + grid[:, :-1, :-1]
    return sums / area.to(rows.dtype)


def area_downscale(sat: torch.Tensor, w: int, h: int) -> torch.Tensor:
    """Area-interpolated ``[N, h, w]`` mean intensities from summed-area tables.

    Examples:
        >>> frames = torch.arange(16, dtype=torch.uint8).reshape(1, 4, 4)
        >>> area_downscale(summed_area_table(frames), 2, 2)
        tensor([[[ 2.5000,  4.5000],
                 [10.5000, 12.5000]]], dtype=torch.float64)
    """
    return area_from_rows(area_rows(sat, h), sat.shape[1] - 1, w, h)


def _hash_coefficients(n: int) -> torch.Tensor:
    gen = np.random.default_rng(0x60E7)
    coeffs = gen.integers(1, 2**62, size=n, dtype=np.int64) * 2 + 1
    return torch.from_numpy(coeffs)


def quantised_keys(means: torch.Tensor, d: int) -> torch.Tensor:
    """Quantises ``[N, h, w]`` means to ``d`` levels and hashes each image to an int64 key."""
    # (means * d) / 255 is exact for whole-number means; the small tolerance keeps means that
    # float rounding left a hair below a level boundary (e.g. 2.9999998) on the right level
    # float32 is enough: whole-number means times d stay exact below 2**24
    levels = means.to(torch.float32) * d / 255.0 + 1e-4
    q = torch.floor(levels).clamp_(0, d - 1).to(torch.int64).flatten(1)
    coeffs = _hash_coefficients(q.shape[1])
    key = (q * coeffs).sum(1)  # int64 arithmetic wraps: a linear hash mod 2^64
    key = key ^ (key >> 29)
    return key & _MASK63


def downscale_objective(keys: torch.Tensor, target_fraction: float = 0.125) -> tuple[float, int]:
    """Objective of SI 3.4: normalised entropy over ``sqrt(abs(n - T) / T + 1)``, and ``n``.

    Examples:
        >>> keys = torch.arange(8).repeat(8)   # 64 frames, 8 equally likely cells
        >>> downscale_objective(keys)
        (1.0, 8)
    """
    _, counts = torch.unique(keys, return_counts=True)
    n = int(counts.numel())
    target = target_fraction * keys.numel()
    if n <= 1:
        return 0.0, n
    p = counts.to(torch.float64) / keys.numel()
    entropy = float(-(p * p.log()).sum() / math.log(n))
    return entropy / math.sqrt(abs(n - target) / target + 1.0), n


class DownscaleCells(CellRepresentation):
    """Cells from grey frames downscaled to ``w x h`` with ``d`` intensity levels.

    Args:
        w, h, d: the representation parameters (changed by the dynamic search).
        in_key: key of the grey frames ``[B, 210, 160]``.

    Examples:
        >>> frames = torch.randint(0, 256, (4, 210, 160), dtype=torch.uint8)
        >>> cells = DownscaleCells(w=11, h=8, d=8)
        >>> keys = cells.cells(frames)
        >>> keys.shape, bool((keys >= 0).all())
        (torch.Size([4]), True)
        >>> torch.equal(keys, cells.cells(frames.clone()))
        True
    """

    def __init__(self, w: int = 1, h: int = 1, d: int = 2, in_key: str = "observation") -> None:
        self.set_params(w, h, d)
        self.in_key = in_key

    def set_params(self, w: int, h: int, d: int) -> None:
        """Changes the representation (validated against the frame size)."""
        if not 1 <= w <= 160:
            raise ValueError(f"w must be in 1..160, got {w}")
        if not 1 <= h <= 210:
            raise ValueError(f"h must be in 1..210, got {h}")
        if not 1 <= d <= 256:
            raise ValueError(f"d must be in 1..256, got {d}")
        self.w, self.h, self.d = int(w), int(h), int(d)

    @property
    def params(self) -> tuple[int, int, int]:
        """The current ``(w, h, d)``."""
        return self.w, self.h, self.d

    def cells(self, obs: torch.Tensor) -> torch.Tensor:
        # float64 means: a float32 sum over a whole frame (33,600 pixels for 1 x 1 cells)
        # drifts by ~1e-4, enough to put a whole-number mean on the level below, and by how
        # much depends on the CPU's matrix kernels
        if obs.dim() == 4:  # [B, H, W, C] RGB: the mean channel, summed exactly in integers
            channels = obs.shape[-1]
            frames = obs.sum(-1, dtype=torch.int32).to(torch.float64)
        else:
            channels, frames = 1, obs.to(torch.float64)
        n, n_h, n_w = frames.shape
        rows, cols = self._weights(n_h, n_w)
        # one 2-D product (a batched one is several times slower for these shapes)
        narrow = (frames.reshape(n * n_h, n_w) @ cols.T).reshape(n, n_h, self.w)
        means = torch.einsum("hr,brw->bhw", rows, narrow)
        if channels > 1:
            means /= channels
        return quantised_keys(means, self.d)

    def _weights(self, n_h: int, n_w: int) -> tuple[torch.Tensor, torch.Tensor]:
        key = (n_h, n_w, self.h, self.w)
        if getattr(self, "_cache_key", None) != key:
            self._cache = (
                area_weights(n_h, self.h).double(),
                area_weights(n_w, self.w).double(),
            )
            self._cache_key = key
        return self._cache

    def state_dict(self) -> dict[str, Any]:
        return {"w": self.w, "h": self.h, "d": self.d}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.set_params(state["w"], state["h"], state["d"])


class FramePool:
    """Ring buffer of recent grey frames, each offered frame kept with probability ``p``.

    Args:
        capacity: frames kept (10,000); the oldest is evicted first.
        p: probability of keeping an offered frame (0.01).
        frame_shape: shape of one frame.
    """

    def __init__(
        self, capacity: int = 10_000, p: float = 0.01, frame_shape: tuple[int, int] = (210, 160)
    ) -> None:
        if capacity < 1:
            raise ValueError(f"capacity must be >= 1, got {capacity}")
        if not 0.0 <= p <= 1.0:
            raise ValueError(f"p must be in [0, 1], got {p}")
        self.capacity, self.p = capacity, p
        self.frames = np.zeros((capacity, *frame_shape), dtype=np.uint8)
        self.size = 0
        self.cursor = 0

    def add(self, frames: np.ndarray) -> None:
        """Adds already-sampled frames (``[n, H, W]``)."""
        for f in frames:
            self.frames[self.cursor] = f
            self.cursor = (self.cursor + 1) % self.capacity
            self.size = min(self.size + 1, self.capacity)

    def clear(self) -> None:
        """Empties the pool."""
        self.size = 0
        self.cursor = 0

    def data(self) -> np.ndarray:
        """The frames held, ``[size, H, W]``."""
        return self.frames[: self.size]


@dataclass
class DynamicDownscaleSearch:
    """The randomised search for downscaling parameters (RECOMPUTEREPRESENTATION).

    Attributes:
        proposals: candidates evaluated per search (3,000).
        target_fraction: target number of cells as a fraction of the pool (0.125).
        min_means: minimum means of the geometric proposals for (w, h, d).
        bounds: inclusive bounds of (w, h, d).
    """

    proposals: int = 3000
    target_fraction: float = 0.125
    min_means: tuple[float, float, float] = (8.0, 10.5, 12.0)
    bounds: tuple[tuple[int, int], ...] = ((1, 159), (1, 209), (2, 255))

    def __post_init__(self) -> None:
        if self.proposals < 1:
            raise ValueError(f"proposals must be >= 1, got {self.proposals}")
        if not 0.0 < self.target_fraction <= 1.0:
            raise ValueError(f"target_fraction must be in (0, 1], got {self.target_fraction}")

    def _propose(self, best: tuple[int, int, int], rng: np.random.Generator) -> tuple[int, ...]:
        out = []
        for value, min_mean, (lo, hi) in zip(best, self.min_means, self.bounds):
            mean = max(float(value), min_mean)
            out.append(int(np.clip(rng.geometric(1.0 / mean), lo, hi)))
        return tuple(out)

    def search(
        self,
        frames: np.ndarray | torch.Tensor,
        start: tuple[int, int, int],
        rng: np.random.Generator,
    ) -> tuple[tuple[int, int, int], dict[str, float]]:
        """Returns the best ``(w, h, d)`` for the pool and a summary of the search."""
        frames = torch.as_tensor(np.asarray(frames))
        if frames.shape[0] < 2:
            raise ValueError("the frame pool needs at least 2 frames to search a representation")
        sat = summed_area_table(frames, torch.float32)
        n_h = sat.shape[1] - 1
        rows_cache: dict[int, torch.Tensor] = {}  # per h: the costly half of the downscale
        means_cache: dict[tuple[int, int], torch.Tensor] = {}
        results: dict[tuple[int, int, int], tuple[float, int]] = {}
        budget = 2 * 1024**3  # bytes of cached intermediates

        def cached_bytes() -> int:
            tensors = list(rows_cache.values()) + list(means_cache.values())
            return sum(t.numel() * t.element_size() for t in tensors)

        def evaluate(params: tuple[int, int, int]) -> tuple[float, int]:
            if params in results:
                return results[params]
            w, h, d = params
            if (w, h) not in means_cache:
                if h not in rows_cache:
                    if cached_bytes() > budget:
                        rows_cache.clear()
                        means_cache.clear()
                    rows_cache[h] = area_rows(sat, h).transpose(1, 2).contiguous()
                means_cache[(w, h)] = area_from_rows(rows_cache[h], n_h, w, h, transposed=True)
            keys = quantised_keys(means_cache[(w, h)], d)
            results[params] = downscale_objective(keys, self.target_fraction)
            return results[params]

        best = tuple(int(np.clip(v, lo, hi)) for v, (lo, hi) in zip(start, self.bounds))
        best_score, best_n = evaluate(best)
        for _ in range(self.proposals):
            cand = self._propose(best, rng)
            score, n = evaluate(cand)
            if score >= best_score:
                best, best_score, best_n = cand, score, n
        return best, {"objective": best_score, "cells_in_pool": best_n, "pool": len(frames)}


@dataclass
class DynamicRepresentationConfig:
    """When and how the downscaling representation is recomputed (Algorithm 1, line 9).

    Attributes:
        first_recompute_steps: steps before the first search (F, 10,000).
        recompute_interval_steps: steps between searches (I, 10 million).
        max_cells: recompute when the archive outgrows this (M, 50,000).
        pool_size: frames in the pool (10,000).
        sample_prob: probability that a visited frame enters the pool (p_s, 0.01).
        proposals, target_fraction, min_means: see
            :class:`~torchrl_goexplore.cells.downscale.DynamicDownscaleSearch`.
    """

    first_recompute_steps: int = 10_000
    recompute_interval_steps: int = 10_000_000
    max_cells: int = 50_000
    pool_size: int = 10_000
    sample_prob: float = 0.01
    proposals: int = 3000
    target_fraction: float = 0.125
    min_means: tuple[float, float, float] = (8.0, 10.5, 12.0)
