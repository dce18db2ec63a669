"""The demonstration buffer: a TorchRL replay buffer of whole demonstrations.

Demonstrations of different lengths are stored back to back in one TorchRL storage
(memory-mapped by default), each step tagged with its ``demo_id``. One sampler,
:class:`DemoSampler`, serves the three ways robustification reads them:

* ``"steps"``: single steps uniformly over all demonstrations;
* ``"slices"``: contiguous segments of ``slice_len`` steps inside one demonstration (SIL
  actors replaying segments);
* ``"demos"``: one whole demonstration.

The demonstration boundaries are derived from the stored ``demo_id`` entries, so the storage
is the only structure: saving the buffer (``dumps``) and loading it (``loads``) round-trips
everything, and :func:`reward_multiplier` (SI 15.2) reads the stored returns.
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
from torchrl.data.replay_buffers.samplers import Sampler
from torchrl.data.replay_buffers.storages import Storage
from torchrl.envs import RewardScaling

from torchrl_goexplore.runs import read_json

__all__ = [
    "DemoBuffer",
    "DemoBufferError",
    "DemoBufferFileMissing",
    "DemoSampler",
    "reward_multiplier",
    "reward_scaling_transform",
]

_MODES = ("steps", "slices", "demos")


class DemoSampler(Sampler):
    """Samples steps, slices or whole demonstrations from a :class:`DemoBuffer` storage.

    Args:
        mode: ``"steps"``, ``"slices"`` or ``"demos"``.
        slice_len: length of the slices (``"slices"`` mode); the batch size must be a
            multiple of it.
        demo_key: the key that tags each step with its demonstration.
        generator: optional ``torch.Generator``.
    """

    def __init__(
        self,
        mode: str = "steps",
        slice_len: int = 32,
        demo_key: str = "demo_id",
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        self.set_mode(mode, slice_len)
        self.demo_key = demo_key
        self.generator = generator

    def set_mode(self, mode: str, slice_len: int | None = None) -> None:
        """Switches the sampling mode (and the slice length)."""
        if mode not in _MODES:
            raise ValueError(f"mode must be one of {_MODES}, got {mode!r}")
        if slice_len is not None:
            if slice_len < 1:
                raise ValueError(f"slice_len must be >= 1, got {slice_len}")
            self.slice_len = slice_len
        self.mode = mode

    @staticmethod
    def ranges(storage: Storage, demo_key: str = "demo_id") -> torch.Tensor:
        """``[n_demos, 2]`` start (inclusive) and end (exclusive) storage index of each demo."""
        n = len(storage)
        if n == 0:
            return torch.zeros(0, 2, dtype=torch.int64)
        ids = storage[:n].get(demo_key).reshape(-1)
        change = torch.nonzero(ids[1:] != ids[:-1]).reshape(-1) + 1
        starts = torch.cat([torch.zeros(1, dtype=torch.int64), change])
        ends = torch.cat([change, torch.tensor([n])])
        return torch.stack([starts, ends], 1)

    def sample(self, storage: Storage, batch_size: int) -> tuple[torch.Tensor, dict]:
        n = len(storage)
        if n == 0:
            raise RuntimeError("the demonstration buffer is empty")
        g = self.generator
        if self.mode == "steps":
            return torch.randint(0, n, (batch_size,), generator=g), {}
        ranges = self.ranges(storage, self.demo_key)
        if self.mode == "demos":
            d = int(torch.randint(0, len(ranges), (1,), generator=g))
            return torch.arange(int(ranges[d, 0]), int(ranges[d, 1])), {}
        if batch_size % self.slice_len:
            raise ValueError(
                f"batch_size {batch_size} must be a multiple of slice_len {self.slice_len}"
            )
        lengths = ranges[:, 1] - ranges[:, 0]
        ok = torch.nonzero(lengths >= self.slice_len).reshape(-1)
        if len(ok) == 0:
            raise ValueError(f"no demonstration is at least slice_len={self.slice_len} long")
        num = batch_size // self.slice_len
        demos = ok[torch.randint(0, len(ok), (num,), generator=g)]
        room = lengths[demos] - self.slice_len + 1
        offsets = (torch.rand(num, generator=g) * room).long()
        starts = ranges[demos, 0] + offsets
        index = (starts.unsqueeze(1) + torch.arange(self.slice_len)).reshape(-1)
        return index, {}

    def _empty(self) -> None:
        return None

    def dumps(self, path: str | os.PathLike) -> None:
        Path(path).mkdir(parents=True, exist_ok=True)
        (Path(path) / "sampler.json").write_text(json.dumps(self.state_dict()))

    def loads(self, path: str | os.PathLike) -> None:
        self.load_state_dict(json.loads((Path(path) / "sampler.json").read_text()))

    def state_dict(self) -> dict[str, Any]:
        return {"mode": self.mode, "slice_len": self.slice_len, "demo_key": self.demo_key}

    def load_state_dict(self, state_dict: dict[str, Any]) -> None:
        self.set_mode(state_dict["mode"], state_dict["slice_len"])
        self.demo_key = state_dict["demo_key"]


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
        sampler: a :class:`DemoSampler` (``"steps"`` mode by default).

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
        sampler: DemoSampler | None = None,
        batch_size: int | None = None,
    ) -> None:
        if max_steps < 1:
            raise ValueError(f"max_steps must be >= 1, got {max_steps}")
        storage = (
            LazyMemmapStorage(max_steps, scratch_dir=scratch_dir)
            if memmap
            else LazyTensorStorage(max_steps)
        )
        super().__init__(storage=storage, sampler=sampler or DemoSampler(), batch_size=batch_size)
        self.sources: list[str] = []

    @property
    def num_demos(self) -> int:
        """Number of demonstrations held."""
        return len(DemoSampler.ranges(self._storage, self._sampler.demo_key))

    def add_demo(self, demo: TensorDictBase, source: str = "") -> int:
        """Appends one demonstration (a ``TensorDict[T]``); returns its id."""
        if demo.batch_dims != 1 or demo.batch_size[0] == 0:
            raise ValueError(f"a demonstration is a non-empty TensorDict[T], got {demo.batch_size}")
        if len(self) + demo.batch_size[0] > self._storage.max_size:
            raise ValueError(
                f"the buffer holds {self._storage.max_size} steps: {len(self)} used, "
                f"{demo.batch_size[0]} more requested"
            )
        demo_id = len(self.sources)
        demo = demo.clone(False)
        demo.set("demo_id", torch.full((demo.batch_size[0],), demo_id, dtype=torch.int64))
        self.extend(demo)
        self.sources.append(source)
        return demo_id

    def demo(self, demo_id: int) -> TensorDictBase:
        """The whole demonstration ``demo_id``."""
        ranges = DemoSampler.ranges(self._storage, self._sampler.demo_key)
        if not 0 <= demo_id < len(ranges):
            raise IndexError(f"demo_id {demo_id} outside 0..{len(ranges) - 1}")
        a, b = (int(x) for x in ranges[demo_id])
        return self._storage[a:b]

    def sample_steps(self, n: int) -> TensorDictBase:
        """``n`` single steps, uniformly over all demonstrations."""
        self._sampler.set_mode("steps")
        return self.sample(n)

    def sample_slices(self, num: int, slice_len: int) -> TensorDictBase:
        """``num`` segments of ``slice_len`` consecutive steps (flattened, demo by demo)."""
        self._sampler.set_mode("slices", slice_len)
        return self.sample(num * slice_len)

    def sample_demo(self) -> TensorDictBase:
        """One whole demonstration, chosen uniformly."""
        self._sampler.set_mode("demos")
        return self.sample(1)

    def lengths(self) -> list[int]:
        """Length of each demonstration."""
        ranges = DemoSampler.ranges(self._storage, self._sampler.demo_key)
        return (ranges[:, 1] - ranges[:, 0]).tolist()

    def save(self, path: str | os.PathLike) -> None:
        """Writes the storage (memory-mapped tensors) and the sources under ``path``."""
        path = Path(path)
        self.dumps(path)
        meta = {"sources": self.sources, "max_steps": int(self._storage.max_size)}
        (path / "demos.json").write_text(json.dumps(meta))

    def loads(self, path: str | os.PathLike) -> None:
        """Reads the storage, sampler and writer that :meth:`dumps` wrote.

        Unlike TorchRL's ``loads`` it never unpickles the prefetch queue (a
        ``DemoBuffer`` does not prefetch, and a pickle could run code).
        """
        path = Path(path)
        self._storage.loads(path / "storage")
        self._sampler.loads(path / "sampler")
        self._writer.loads(path / "writer")

    @classmethod
    def load(cls, path: str | os.PathLike, memmap: bool = True) -> DemoBuffer:
        """Reads a buffer written by :meth:`save`.

        Raises:
            DemoBufferError: a file is missing, empty, truncated or corrupt, misses
                entries, or holds pickled data (the message names the file).
        """
        path = Path(path)
        meta = _read_json(path / "demos.json", ("sources", "max_steps"))
        _read_json(path / "sampler" / "sampler.json", ("mode", "slice_len", "demo_key"))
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
