"""Policy-based Go-Explore without restore on the corridor, against plain PPO (issue 12's CI
target): the far end found by the archive, then returned to in the test episodes.

Runs ``examples/corridor_policy_explore.py`` once per seed and prints one JSON line: per
seed, the Go-Explore archive's cells, whether and when it found the far end, the return
rate of the 100 test episodes (sampled and greedy actions), plain PPO's, and the seconds.

    python benchmarks/policy_explore_corridor.py --length 14 --frames 150000 --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

EXAMPLE = Path(__file__).parents[1] / "examples" / "corridor_policy_explore.py"


def run_seed(length: int, frames: int, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, str(EXAMPLE), "--length", str(length), "--frames", str(frames)]
        cmd += ["--seed", str(seed), "--out", tmp]
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            raise RuntimeError(f"seed {seed} failed:\n{done.stderr[-2000:]}")
        return json.loads((Path(tmp) / "summary.json").read_text())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--length", type=int, default=14)
    parser.add_argument("--frames", type=int, default=150_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args()
    runs = [run_seed(args.length, args.frames, s) for s in args.seeds]
    rates = [r["goexplore"]["reached_rate"] for r in runs]
    print(
        json.dumps(
            {
                "benchmark": "policy_explore_corridor",
                "length": args.length,
                "frames": args.frames,
                "seeds": args.seeds,
                "goexplore_reached_rate": rates,
                "goexplore_far_end_found": [r["goexplore"]["far_end_found"] for r in runs],
                "goexplore_greedy_reached_rate": [
                    r["goexplore"]["greedy"]["reached_rate"] for r in runs
                ],
                "ppo_reached_rate": [r["ppo"]["reached_rate"] for r in runs],
                "ppo_ever_reached": [r["ppo"]["far_end_found_at_frame"] is not None for r in runs],
                "target_met": all(r >= 0.9 for r in rates)
                and not any(r["ppo"]["far_end_found_at_frame"] is not None for r in runs),
                "seconds": [r["seconds"] for r in runs],
                "runs": runs,
            }
        )
    )


if __name__ == "__main__":
    main()
