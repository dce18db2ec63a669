"""Sampling from the demonstration buffer: slices, steps and whole demonstrations.

Fills a :class:`~torchrl_goexplore.data.DemoBuffer` with ``--demos`` demonstrations of
``--steps`` steps in all (lengths drawn around the mean, as exploration's demonstrations
differ), then times each way of sampling it and prints one JSON line (milliseconds per
call, medians over ``--repeats`` calls after a warm-up call).

    python benchmarks/demo_buffer_sampling.py --steps 200000 --demos 100
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections.abc import Callable

import numpy as np
import torch
from tensordict import TensorDict

from torchrl_goexplore.data import DemoBuffer


def fill(steps: int, demos: int, memmap: bool = True, seed: int = 0) -> DemoBuffer:
    """A buffer of ``demos`` demonstrations, ``steps`` steps in all."""
    rng = np.random.default_rng(seed)
    weights = rng.uniform(0.5, 1.5, demos)
    lengths = np.maximum(64, (weights / weights.sum() * steps).astype(int))
    buffer = DemoBuffer(int(lengths.sum()), memmap=memmap)
    for n in lengths:
        n = int(n)
        buffer.add_demo(
            TensorDict(
                {
                    "observation": torch.randn(n, 16),
                    "action": torch.randint(0, 18, (n,)),
                    "returns": torch.rand(n, 1),
                },
                [n],
            )
        )
    return buffer


def median_ms(call: Callable[[], object], repeats: int) -> float:
    call()  # warm-up (caches built on first use count once, not per call)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        call()
        times.append(time.perf_counter() - t0)
    return 1e3 * statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200_000)
    parser.add_argument("--demos", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=50)
    args = parser.parse_args()
    torch.set_num_threads(1)
    buffer = fill(args.steps, args.demos)
    out = {
        "steps": len(buffer),
        "demos": buffer.num_demos,
        "sample_slices_8x32_ms": median_ms(lambda: buffer.sample_slices(8, 32), args.repeats),
        "sample_steps_256_ms": median_ms(lambda: buffer.sample_steps(256), args.repeats),
        "sample_demo_ms": median_ms(buffer.sample_demo, args.repeats),
        "lengths_ms": median_ms(buffer.lengths, args.repeats),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
