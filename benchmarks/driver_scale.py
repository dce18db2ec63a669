"""How fast the exploration driver absorbs worker results, by workers and archive size.

``python benchmarks/driver_scale.py`` times the driver's side of one iteration of
:class:`~torchrl_goexplore.explore.GoExploreCollector` with synthetic worker results in
place of real workers, on a Montezuma's Revenge archive with the domain selection weights
(the most expensive selection rule) filled with ``--cells`` synthetic cells:

* ``plan``: cell selection (weights over the whole archive) and the workers' requests;
* ``send``: pickling each worker's request (archive changes and start snapshots), as the
  process backend does for every worker;
* ``receive``: unpickling the workers' results;
* ``absorb``: merging them, offering the candidates to the archive, extending the trajectory
  log, the seen counts, and the batch tensordict.

A worker's result is what :class:`~torchrl_goexplore.explore.kernel.ExplorationKernel`
returns: ``steps`` steps for each of its cells, with ``--candidate-rate`` of the steps
offered as new or better cells (each with a snapshot of ``--snapshot-bytes``), a tenth of
them new. It prints one JSON line: for each (workers, archive cells, cells an iteration),
the seconds of each part and ``driver_frames_per_second`` = frames an iteration / driver
seconds an iteration (4 frames a step): the worker throughput the driver can keep up with.
"""

from __future__ import annotations

import argparse
import json
import pickle
import time

import numpy as np

from torchrl_goexplore.archive import Archive
from torchrl_goexplore.cells import DONE_CELL
from torchrl_goexplore.envs import AtariExploreEnvFactory
from torchrl_goexplore.explore import GoExploreCollector
from torchrl_goexplore.tasks.montezuma import MontezumaCells, MontezumaSelectionWeights


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--workers", type=int, nargs="+", default=[8, 64, 256])
    p.add_argument("--cells", type=int, nargs="+", default=[10_000, 100_000])
    p.add_argument(
        "--cells-per-worker",
        type=int,
        nargs="+",
        default=[0, 16],
        help="cells an iteration per worker; 0 = the default 100 cells split among them",
    )
    p.add_argument("--steps", type=int, default=100)
    p.add_argument("--iterations", type=int, default=5)
    p.add_argument("--candidate-rate", type=float, default=0.01)
    p.add_argument("--snapshot-bytes", type=int, default=9_340)
    p.add_argument("--seed", type=int, default=0)
    return p.parse_args(argv)


def montezuma_keys(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` distinct Montezuma cell keys (level, room, keys, x, y fields in range).

    One level holds at most 24 rooms x 4 key counts x 20 columns x 16 rows = 30,720 cells,
    so 100,000 cells span the first five levels.
    """
    cells = MontezumaCells()
    levels = 5
    if n > levels * 24 * 4 * 20 * 16:
        raise ValueError(f"at most {levels * 24 * 4 * 20 * 16} distinct cells, asked {n}")
    keys: set[int] = set()
    while len(keys) < n:
        level = rng.integers(0, levels, n)
        room = rng.integers(0, 24, n)
        held = rng.integers(0, 4, n) * 2  # key bits 0x0E
        x = rng.integers(0, 20, n)
        y = rng.integers(0, 16, n)
        packed = (((level * 256 + room) * 256 + held) * 256 + x) * 256 + y
        keys.update(packed.tolist())
    out = np.array(sorted(keys)[:n], dtype=np.int64)
    assert set(cells.decode(out)) == set(cells.fields)
    return out


def synthetic_archive(n: int, snapshot_bytes: int, rng: np.random.Generator) -> Archive:
    archive = Archive(
        MontezumaSelectionWeights(reset_on_improve=True),
        fields_fn=MontezumaCells().decode,
    )
    block = rng.integers(0, 256, snapshot_bytes + 64, dtype=np.uint8).tobytes()
    keys = montezuma_keys(n, rng)
    archive.add_start(int(keys[0]), block[:snapshot_bytes])
    entry = -1
    for i, key in enumerate(keys[1:], start=1):
        entry = archive.log.append_chain(entry, rng.integers(0, 18, 20), np.zeros(20))
        snap = block[i % 64 : i % 64 + snapshot_bytes]
        archive.offer(int(key), float(rng.integers(0, 50) * 100), int(rng.integers(10, 3000)),
                      snap, entry)  # fmt: skip
    archive.add_seen(archive.cells, rng.integers(0, 1000, len(archive)))
    return archive


def synthetic_result(
    archive: Archive, cells: int, steps: int, rate: float, snapshot_bytes: int, rng
) -> dict:
    """What one worker returns for ``cells`` rollouts of ``steps`` steps."""
    keys = archive.cells[rng.integers(0, len(archive), (cells, steps))]
    done = np.zeros((cells, steps), dtype=bool)
    ends = rng.random(cells) < 0.05
    done[ends, -1] = True
    keys = np.where(done, DONE_CELL, keys)
    n_cand = rng.binomial(cells * steps, rate)
    cand_env = rng.integers(0, cells, n_cand)
    cand_step = rng.integers(0, steps, n_cand)
    cand_cell = keys[cand_env, cand_step].copy()
    new = rng.random(n_cand) < 0.1
    cand_cell[new] = rng.integers(2**40, 2**41, int(new.sum()))
    block = rng.integers(0, 256, snapshot_bytes, dtype=np.uint8).tobytes()
    return {
        "actions": rng.integers(0, 18, (cells, steps)),
        "rewards": np.zeros((cells, steps), dtype=np.float32),
        "cells": keys,
        "valid": np.ones((cells, steps), dtype=bool),
        "done": done,
        "terminated": done.copy(),
        "observations": None,
        "cand_env": cand_env,
        "cand_step": cand_step,
        "cand_cell": cand_cell,
        "cand_score": rng.integers(0, 60, n_cand).astype(np.float64) * 100,
        "cand_length": rng.integers(1, 100, n_cand),
        "cand_snapshots": [bytes(block) for _ in range(n_cand)],
        "pool": None,
        "steps": cells * steps,
    }


def driver(cells_per_iteration: int, workers: int, steps: int) -> GoExploreCollector:
    """A collector whose own single env is never stepped: the benchmark plays its workers."""
    collector = GoExploreCollector(
        AtariExploreEnvFactory("ALE/MontezumaRevenge-v5"), cell_repr=MontezumaCells(),
        frames_per_batch=steps, steps=steps,
        weights=MontezumaSelectionWeights(reset_on_improve=True),
    )  # fmt: skip
    collector.num_cells = cells_per_iteration
    split = np.array_split(np.arange(cells_per_iteration), workers)
    collector._splits = [(int(s[0]), int(s[-1]) + 1) for s in split if len(s)]
    return collector


def measure(args: argparse.Namespace, workers: int, cells: int, per_worker: int) -> dict:
    rng = np.random.default_rng(args.seed)
    k = per_worker * workers if per_worker else 100
    collector = driver(k, min(workers, k), args.steps)
    try:
        collector.archive = synthetic_archive(cells, args.snapshot_bytes, rng)
        collector._pending_reset = False
        parts = {"plan": 0.0, "send": 0.0, "receive": 0.0, "absorb": 0.0}
        sent = 0
        for _ in range(args.iterations):
            t0 = time.perf_counter()
            rows, requests = collector.plan_iteration()
            t1 = time.perf_counter()
            payloads = [pickle.dumps(r, protocol=pickle.HIGHEST_PROTOCOL) for r in requests]
            t2 = time.perf_counter()
            sent += sum(len(p) for p in payloads)
            raw = [
                pickle.dumps(
                    synthetic_result(
                        collector.archive,
                        b - a,
                        args.steps,
                        args.candidate_rate,
                        args.snapshot_bytes,
                        rng,
                    ),
                    protocol=pickle.HIGHEST_PROTOCOL,
                )  # fmt: skip
                for a, b in collector._splits
            ]
            t3 = time.perf_counter()
            results = [pickle.loads(r) for r in raw]
            t4 = time.perf_counter()
            collector.absorb_results(rows, results)
            t5 = time.perf_counter()
            for name, dt in zip(parts, (t1 - t0, t2 - t1, t4 - t3, t5 - t4)):
                parts[name] += dt
        per_iteration = {n: v / args.iterations for n, v in parts.items()}
        total = sum(per_iteration.values())
        frames = k * args.steps * 4
        return {
            "workers": workers,
            "archive_cells": len(collector.archive),
            "cells_per_iteration": k,
            "frames_per_iteration": frames,
            **{f"{n}_s": round(v, 5) for n, v in per_iteration.items()},
            "driver_s": round(total, 5),
            "sent_bytes_per_iteration": sent // args.iterations,
            "driver_frames_per_second": round(frames / total),
        }
    finally:
        collector.close()


def main(argv: list[str] | None = None) -> dict:
    args = parse_args(argv)
    rows = [
        measure(args, w, n, c)
        for n in args.cells
        for c in args.cells_per_worker
        for w in args.workers
        if not (c == 0 and w > 100)
    ]
    best = max(
        (r for r in rows if r["archive_cells"] >= max(args.cells)),
        key=lambda r: r["driver_frames_per_second"],
    )
    result = {
        "benchmark": "driver_scale",
        "steps": args.steps,
        "candidate_rate": args.candidate_rate,
        "snapshot_bytes": args.snapshot_bytes,
        "runs": rows,
        "best_frames_per_second_at_largest_archive": best["driver_frames_per_second"],
    }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
