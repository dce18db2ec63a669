"""Archive memory: bytes per cell at given archive sizes, from a real exploration.

Runs the collector on the chosen cells until the archive holds each requested size (or
reads a saved archive with ``--archive``) and reports ``Archive.nbytes()`` per cell: the
snapshots (trimmed of padding), the numpy columns, the index and the trajectory log.

    python benchmarks/archive_memory.py --cells fetch --sizes 1000 10000
"""

from __future__ import annotations

import argparse
import json

import torch

import torchrl_goexplore.tasks  # noqa: F401 - the tasks' selection rules, named in archive files
from torchrl_goexplore.archive import Archive
from torchrl_goexplore.envs import AtariExploreEnvFactory, FetchExploreEnvFactory
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.tasks.fetch import FetchCells
from torchrl_goexplore.tasks.montezuma import MontezumaCells


def measure(archive: Archive) -> dict:
    cells = len(archive)
    return {
        "cells": cells,
        "bytes": archive.nbytes(),
        "bytes_per_cell": archive.nbytes() / cells,
        "snapshot_bytes_per_cell": archive.snapshot_bytes / cells,
        "log_entries": len(archive.log),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cells", choices=("montezuma", "fetch"), default="fetch")
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000])
    parser.add_argument("--archive", help="measure this saved archive instead")
    parser.add_argument("--max-frames", type=int, default=50_000_000)
    args = parser.parse_args()
    torch.set_num_threads(1)
    if args.archive:
        print(json.dumps({"archive": args.archive, **measure(Archive.load(args.archive))}))
        return
    if args.cells == "fetch":
        collector = GoExploreCollector(
            FetchExploreEnvFactory(),
            cell_repr=FetchCells(),
            frames_per_batch=480,
            steps=30,
            frames_per_step=1,
        )
    else:
        collector = GoExploreCollector(
            AtariExploreEnvFactory("ALE/MontezumaRevenge-v5"), cell_repr=MontezumaCells()
        )
    results = []
    sizes = sorted(args.sizes)
    for _ in collector:
        while sizes and len(collector.archive) >= sizes[0]:
            results.append(
                {"target": sizes.pop(0), "frames": collector.frames, **measure(collector.archive)}
            )
        if not sizes or collector.frames >= args.max_frames:
            break
    collector.close()
    print(json.dumps({"cells_kind": args.cells, "sizes": results}))


if __name__ == "__main__":
    main()
