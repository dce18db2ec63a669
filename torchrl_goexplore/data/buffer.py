"""The demonstration buffer: a TorchRL replay buffer of whole demonstrations.

Demonstrations of different lengths are stored back to back in one TorchRL storage
(memory-mapped by default), each step tagged with its ``demo_id``. Robustification reads
them three ways, each with TorchRL's parts:

* single steps uniformly over all demonstrations: the buffer's own sampler (TorchRL's
  ``RandomSampler`` unless one is given), :meth:`DemoBuffer.sample_steps`;
* contiguous segments of ``slice_len`` steps inside one demonstration (SIL actors replaying
  segments): TorchRL's ``SliceSampler`` on ``demo_id``, :meth:`DemoBuffer.sample_slices`;
* one whole demonstration, :meth:`DemoBuffer.sample_demo`.

The buffer keeps the demonstrations' boundaries as they are added (and reads them from the
stored ``demo_id`` entries once on load), so sampling never rescans the storage. Saving the
buffer (``dumps``) and loading it (``loads``) round-trips everything, and
:func:`reward_multiplier` (SI 15.2) reads the stored returns.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.data import LazyMemmapStorage, LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers.samplers import RandomSampler, Sampler, SliceSampler
from torchrl.envs import RewardScaling

from torchrl_goexplore.runs import MANIFEST, read_json, verify_manifest, write_manifest

__all__ = [
    "DemoBuffer",
    "DemoBufferError",
    "DemoBufferFileMissing",
    "demo_ranges",
    "reward_multiplier",
    "reward_scaling_transform",
]


def demo_ranges(demo_ids: torch.Tensor) -> torch.Tensor:
    """``[n_demos, 2]`` start (inclusive) and end (exclusive) index of each run of equal
    ``demo_ids`` (the demonstrations stored back to back).

    Examples:
        >>> demo_ranges(torch.tensor([0, 0, 0, 1, 2, 2])).tolist()
        [[0, 3], [3, 4], [4, 6]]
    """
    ids = demo_ids.reshape(-1)
    if ids.numel() == 0:
        return torch.zeros(0, 2, dtype=torch.int64)
    change = torch.nonzero(ids[1:] != ids[:-1]).reshape(-1) + 1
    starts = torch.cat([torch.zeros(1, dtype=torch.int64), change])
    ends = torch.cat([change, torch.tensor([ids.numel()])])
    return torch.stack([starts, ends], 1)


class DemoBufferError(OSError):
    """A saved buffer that cannot be read; the message (one line) starts with the file."""


class DemoBufferFileMissing(DemoBufferError, FileNotFoundError):
    """A file of a saved buffer is missing."""


def _read_json(file: Path, required: tuple[str, ...] = ()) -> dict[str, Any]:
    return read_json(file, required, error=DemoBufferError, missing_error=DemoBufferFileMissing)


def _check_memmap_folder(folder: Path) -> None:
    """Every tensor ``meta.json`` lists has its ``.memmap`` file, of the listed size.

    A short file would otherwise be read as zeros past its end; a pickled field (which
    tensordict would unpickle, running code) is refused.
    """
    pickled = sorted(str(p) for p in folder.rglob("*") if p.suffix in (".pickle", ".pkl"))
    if pickled:
        raise DemoBufferError(f"{pickled[0]}: pickled data is never loaded (it could run code)")
    meta = _read_json(folder / "meta.json")
    for key, entry in meta.items():
        if isinstance(entry, dict) and "dtype" in entry and "shape" in entry:
            file = folder / f"{key}.memmap"
            dtype = getattr(torch, str(entry["dtype"]).removeprefix("torch."), None)
            if not isinstance(dtype, torch.dtype):
                raise DemoBufferError(f"{folder / 'meta.json'}: unknown dtype {entry['dtype']!r}")
            expected = math.prod(int(n) for n in entry["shape"]) * dtype.itemsize
            if not file.is_file():
                raise DemoBufferFileMissing(f"{file}: missing")
            if file.stat().st_size != expected:
                raise DemoBufferError(
                    f"{file}: {file.stat().st_size} bytes where {expected} are expected "
                    "(truncated or corrupt)"
                )
        elif isinstance(entry, dict):
            _check_memmap_folder(folder / key)


class DemoBuffer(TensorDictReplayBuffer):
    """A replay buffer holding whole demonstrations.

    Args:
        max_steps: capacity in steps.
        scratch_dir: folder of the memory-mapped storage (a temporary one if None).
        memmap: memory-mapped storage (default) or an in-memory one.
        sampler: the sampler of :meth:`sample` and :meth:`sample_steps` (TorchRL's
            ``RandomSampler`` by default).
        batch_size: the default batch size of :meth:`sample`.
        demo_key: the entry that tags each step with its demonstration.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> buf = DemoBuffer(100, memmap=False)
        >>> demo = TensorDict({"action": torch.arange(10), "returns": torch.ones(10, 1)}, [10])
        >>> buf.add_demo(demo, source="runs/a")
        0
        >>> buf.add_demo(demo[:4], source="runs/b")
        1
        >>> buf.num_demos, len(buf)
        (2, 14)
        >>> buf.sample_slices(2, slice_len=4)["demo_id"].shape
        torch.Size([8])
        >>> buf.demo(1)["action"].tolist()
        [0, 1, 2, 3]
    """

    def __init__(
        self,
        max_steps: int,
        scratch_dir: str | os.PathLike | None = None,
        memmap: bool = True,
        sampler: Sampler | None = None,
        batch_size: int | None = None,
        demo_key: str = "demo_id",
    ) -> None:
        if max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        storage = (
            LazyMemmapStorage(max_steps, scratch_dir=scratch_dir)
            if memmap
            else LazyTensorStorage(max_steps)
        )
        super().__init__(storage=storage, sampler=sampler or RandomSampler(), batch_size=batch_size)
        self.demo_key = demo_key
        self.sources: list[str] = []
        self._ranges = torch.zeros(0, 2, dtype=torch.int64)
        self._slice_samplers: dict[int, SliceSampler] = {}

    @property
    def num_demos(self) -> int:
        """Number of demonstrations held."""
        return len(self._ranges)

    def add_demo(self, demo: TensorDictBase, source: str = "") -> int:
        """Appends one demonstration (a ``TensorDict[T]``); returns its id."""
        if demo.batch_dims != 1 or demo.batch_size[0] == 0:
            raise ValueError(f"a demonstration is a non-empty TensorDict[T], got {demo.batch_size}")
        if len(self) + demo.batch_size[0] > self._storage.max_size:
            raise ValueError(
                f"the buffer holds {self._storage.max_size} steps: {len(self)} used, "
                f"{demo.batch_size[0]} more requested"
            )
        demo_id, start = len(self.sources), len(self)
        demo = demo.clone(False)
        demo.set(self.demo_key, torch.full((demo.batch_size[0],), demo_id, dtype=torch.int64))
        self.extend(demo)
        self.sources.append(source)
        span = torch.tensor([[start, start + demo.batch_size[0]]], dtype=torch.int64)
        self._ranges = torch.cat([self._ranges, span])
        self._slice_samplers.clear()  # their cached trajectory boundaries are stale
        return demo_id

    def _read_ranges(self) -> None:
        """The demonstrations' boundaries from the stored ``demo_key`` entries."""
        n = len(self._storage)
        ids = self._storage[:n].get(self.demo_key) if n else torch.zeros(0)
        self._ranges = demo_ranges(ids)
        self._slice_samplers.clear()

    def demo(self, demo_id: int) -> TensorDictBase:
        """The whole demonstration ``demo_id``."""
        if not 0 <= demo_id < self.num_demos:
            raise IndexError(f"demo_id {demo_id} outside 0..{self.num_demos - 1}")
        a, b = (int(x) for x in self._ranges[demo_id])
        return self._storage[a:b]

    def sample_steps(self, n: int) -> TensorDictBase:
        """``n`` single steps, uniformly over all demonstrations (the buffer's sampler)."""
        return self.sample(n)

    def sample_slices(self, num: int, slice_len: int) -> TensorDictBase:
        """``num`` segments of ``slice_len`` consecutive steps inside one demonstration each
        (flattened, slice by slice), drawn by TorchRL's ``SliceSampler``: a demonstration
        uniformly among those at least ``slice_len`` long, then a start uniformly in it.

        Raises:
            ValueError: ``num`` or ``slice_len`` below 1, or no demonstration that long.
        """
        if num < 1 or slice_len < 1:
            raise ValueError(f"num and slice_len must be >= 1, got {num}, {slice_len}")
        if self.num_demos == 0:
            raise RuntimeError("the demonstration buffer is empty")
        lengths = self._ranges[:, 1] - self._ranges[:, 0]
        if not bool((lengths >= slice_len).any()):
            raise ValueError(
                f"no demonstration is at least slice_len={slice_len} long "
                f"(the longest has {int(lengths.max())} steps)"
            )
        sampler = self._slice_samplers.get(slice_len)
        if sampler is None:
            sampler = self._slice_samplers[slice_len] = SliceSampler(
                slice_len=slice_len,
                traj_key=self.demo_key,
                cache_values=True,
                strict_length=True,
                truncated_key=None,
            )
        index, _ = sampler.sample(self._storage, num * slice_len)
        return self._storage[index]

    def sample_demo(self) -> TensorDictBase:
        """One whole demonstration, chosen uniformly."""
        if self.num_demos == 0:
            raise RuntimeError("the demonstration buffer is empty")
        return self.demo(int(torch.randint(0, self.num_demos, ())))

    def lengths(self) -> list[int]:
        """Length of each demonstration."""
        return (self._ranges[:, 1] - self._ranges[:, 0]).tolist()

    def save(self, path: str | os.PathLike) -> None:
        """Writes the storage (memory-mapped tensors) and the sources under ``path``, then
        ``manifest.json``: the size and SHA-256 of every file, which :meth:`load` checks."""
        path = Path(path)
        self.dumps(path)
        meta = {"sources": self.sources, "max_steps": int(self._storage.max_size)}
        (path / "demos.json").write_text(json.dumps(meta))
        files = [f for f in path.rglob("*") if f.is_file() and f.name != MANIFEST]
        write_manifest(path, files)

    def loads(self, path: str | os.PathLike) -> None:
        """Reads the storage, sampler and writer that :meth:`dumps` wrote.

        Unlike TorchRL's ``loads`` it never unpickles the prefetch queue (a
        ``DemoBuffer`` does not prefetch, and a pickle could run code).
        """
        path = Path(path)
        self._storage.loads(path / "storage")
        self._sampler.loads(path / "sampler")
        self._writer.loads(path / "writer")
        self._read_ranges()

    @classmethod
    def load(cls, path: str | os.PathLike, memmap: bool = True) -> DemoBuffer:
        """Reads a buffer written by :meth:`save`.

        Raises:
            DemoBufferError: a file is missing, empty, truncated or corrupt (its size or
                SHA-256 is not the manifest's), misses entries, or holds pickled data (the
                message names the file).
        """
        path = Path(path)
        if not (path / MANIFEST).is_file():
            raise DemoBufferFileMissing(
                f"{path / MANIFEST}: missing, so the buffer's files cannot be checked "
                "(written by an older release, or cut short): extract the demonstrations "
                "again with `goexplore demos`"
            )
        verify_manifest(path, error=DemoBufferError)
        meta = _read_json(path / "demos.json", ("sources", "max_steps"))
        _read_json(path / "storage" / "storage_metadata.json")
        _check_memmap_folder(path / "storage")
        if not isinstance(meta["max_steps"], int) or meta["max_steps"] < 1:
            raise DemoBufferError(f"{path / 'demos.json'}: max_steps must be a positive int")
        buf = cls(meta["max_steps"], scratch_dir=None, memmap=memmap)
        try:
            buf.loads(path)
        except (OSError, ValueError, KeyError, TypeError, RuntimeError) as err:
            first = str(err).strip().splitlines()[0][:160] if str(err).strip() else ""
            raise DemoBufferError(
                f"{path}: the saved buffer cannot be read ({type(err).__name__}: {first})"
            ) from None
        buf.sources = list(meta["sources"])
        if len(buf.sources) != buf.num_demos:
            raise DemoBufferError(
                f"{path / 'demos.json'}: {len(buf.sources)} sources for {buf.num_demos} "
                "demonstrations in the storage"
            )
        return buf


def reward_multiplier(returns: list[np.ndarray] | DemoBuffer, c: float = 10.0) -> float:
    """``m = C / mu_V`` of SI 15.2: ``mu_V`` is the mean absolute discounted return over all
    steps of all demonstrations (equations 11-12).

    Examples:
        >>> reward_multiplier([np.array([2.0, 1.0]), np.array([-4.0])])
        4.285714285714286
    """
    if isinstance(returns, DemoBuffer):
        values = returns._storage[: len(returns)].get("returns").reshape(-1).double().abs()
        mu = float(values.mean()) if len(values) else 0.0
    else:
        allv = np.concatenate([np.abs(np.asarray(r, dtype=np.float64)).ravel() for r in returns])
        mu = float(allv.mean()) if len(allv) else 0.0
    if mu == 0.0:
        raise ValueError("the demonstrations have no reward: the multiplier C / mu_V is undefined")
    return c / mu


def reward_scaling_transform(buffer: DemoBuffer, c: float = 10.0) -> RewardScaling:
    """TorchRL's ``RewardScaling`` with the multiplier of SI 15.2 for these demonstrations.

    Examples:
        >>> import torch
        >>> from tensordict import TensorDict
        >>> buf = DemoBuffer(10, memmap=False)
        >>> _ = buf.add_demo(TensorDict({"returns": torch.full((4, 1), 2.0)}, [4]))
        >>> reward_scaling_transform(buf).scale
        tensor(5.)
    """
    return RewardScaling(loc=0.0, scale=reward_multiplier(buffer, c))
