"""Exploration quality over seeds: rooms, best scores, cells (median over seeds).

Runs ``goexplore explore`` for each seed (sequentially, or reads finished runs with
``--read``) and prints one JSON line with the per-seed summaries and their medians. Options
it does not know go to ``goexplore explore`` unchanged (e.g. ``--x-repeat 2``).

    python benchmarks/explore_quality.py --env ALE/MontezumaRevenge-v5 --cells montezuma \
        --frames 12000000 --seeds 0 1 2 --out runs/quality
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

from torchrl_goexplore.cli.commands import main as cli_main

FIGURES = ("frames", "cells", "rooms", "levels", "max_score", "max_cell_score", "seconds")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", required=True)
    parser.add_argument("--cells", required=True)
    parser.add_argument("--frames", type=int, required=True)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--out", default="runs/quality")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--read", nargs="*", help="summarise these finished run folders")
    args, explore_options = parser.parse_known_args()
    if args.read:
        folders = [Path(p) for p in args.read]
    else:
        folders = []
        for seed in args.seeds:
            out = Path(args.out) / f"{args.cells}-seed{seed}"
            cli_main(
                [
                    "explore",
                    "--env",
                    args.env,
                    "--cells",
                    args.cells,
                    "--frames",
                    str(args.frames),
                    "--seed",
                    str(seed),
                    "--out",
                    str(out),
                    "--workers",
                    str(args.workers),
                    *explore_options,
                ]
            )
            folders.append(out)
    runs = [json.loads((f / "summary.json").read_text()) for f in folders]
    medians = {}
    for key in FIGURES:
        values = [r[key] for r in runs if r.get(key) is not None]
        if values:
            medians[key] = statistics.median(values)
    print(json.dumps({"env": args.env, "cells": args.cells, "median": medians, "runs": runs}))


if __name__ == "__main__":
    main()
