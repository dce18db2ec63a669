"""Files of an exploration checkpoint: the archive, the collector's counters, the frame pool.

:func:`save_collector` writes ``archive.npz``, ``collector.json`` (the counters, the RNG, the
representation and the run's configuration) and, with a dynamic representation, ``pool.npz``;
:func:`restore_collector` reads them into a collector built with the same settings (resume).
Each file is written to a temporary name and renamed, so a kill leaves the old one or the
new one.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from torchrl_goexplore.archive import Archive, ArchiveError
from torchrl_goexplore.explore.collector import GoExploreCollector
from torchrl_goexplore.runs import CheckpointError, read_json

__all__ = ["restore_collector", "save_collector"]


def save_collector(
    collector: GoExploreCollector, out_dir: str | os.PathLike, config: dict[str, Any] | None = None
) -> None:
    """Writes ``archive.npz``, ``collector.json`` (and the frame pool) under ``out_dir``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if collector.dynamic_repr is not None:
        tmp = out / "pool.npz.tmp"
        with open(tmp, "wb") as fh:
            np.savez(fh, frames=collector.dynamic_repr.pool.data())
        os.replace(tmp, out / "pool.npz")
    collector.archive.save(out / "archive.npz")
    state = {"collector": collector.counters(), "config": config or {}}
    if collector.dynamic is not None:
        state["dynamic"] = asdict(collector.dynamic)
    tmp = out / "collector.json.tmp"
    tmp.write_text(json.dumps(state, indent=1, default=_json_default))
    os.replace(tmp, out / "collector.json")


def restore_collector(collector: GoExploreCollector, out_dir: str | os.PathLike) -> None:
    """Loads the archive and counters saved by :func:`save_collector` into ``collector`` (resume).

    Raises:
        CheckpointError: a file missing, truncated or corrupt (named in the message).
    """
    out = Path(out_dir)
    state = read_json(out / "collector.json", required=("collector", "config"))
    try:
        collector.archive = Archive.load(
            out / "archive.npz",
            fields_fn=collector.cell_repr.decode,
            weights=collector.archive.weights,
        )
    except ArchiveError as err:
        raise CheckpointError(str(err)) from err
    try:
        collector.load_counters(state["collector"])
    except (KeyError, TypeError, ValueError) as err:
        raise CheckpointError(
            f"{out / 'collector.json'}: collector state unreadable ({err!r})"
        ) from err
    if collector.dynamic_repr is not None and (out / "pool.npz").exists():
        try:
            with np.load(out / "pool.npz", allow_pickle=False) as pool:
                frames = pool["frames"]
        except (ValueError, OSError, EOFError, KeyError, zipfile.BadZipFile) as err:
            raise CheckpointError(f"{out / 'pool.npz'} is truncated or corrupt") from err
        collector.dynamic_repr.pool.clear()
        collector.dynamic_repr.pool.add(frames)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON serialisable: {type(obj)}")
