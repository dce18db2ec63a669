"""Time of one dynamic-representation search (3,000 proposals) on a pool of real frames.

Collects a pool of grey Montezuma's Revenge frames with random play (repeated actions),
then runs :class:`~torchrl_goexplore.cells.DynamicDownscaleSearch` and prints one JSON line.

    python benchmarks/downscale_search.py --pool 10000 --proposals 3000
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from torchrl_goexplore.cells import DynamicDownscaleSearch
from torchrl_goexplore.envs import make_atari


def collect_frames(env_id: str, n: int, seed: int) -> np.ndarray:
    env = make_atari(env_id, obs_type="grayscale")
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    frames, action = [], 0
    while len(frames) < n:
        if rng.random() > 0.95:
            action = int(rng.integers(env.action_space.n))
        obs, _, term, trunc, _ = env.step(action)
        if rng.random() < 0.2:
            frames.append(obs.copy())
        if term or trunc:
            obs, _ = env.reset()
    return np.stack(frames)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="ALE/MontezumaRevenge-v5")
    parser.add_argument("--pool", type=int, default=10_000)
    parser.add_argument("--proposals", type=int, default=3000)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    frames = collect_frames(args.env, args.pool, args.seed)
    search = DynamicDownscaleSearch(proposals=args.proposals)
    t0 = time.perf_counter()
    params, info = search.search(frames, (11, 8, 8), np.random.default_rng(args.seed))
    seconds = time.perf_counter() - t0
    print(
        json.dumps(
            {
                "pool": len(frames),
                "proposals": args.proposals,
                "seconds": seconds,
                "params": list(params),
                **info,
            }
        )
    )


if __name__ == "__main__":
    main()
