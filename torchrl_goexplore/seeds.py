"""Every seed the package derives from a run's seed, in one place.

A run's seed gives each worker (and each env of a batch) its own seed,
:func:`worker_seed`; a component that holds several random generators draws each from
its own stream of that seed, :func:`stream_seed`, so that one generator's draws do not
shift another's. The streams are fixed offsets (primes, so that the streams of
neighbouring seeds do not coincide): changing one changes every run's results.

Examples:
    >>> worker_seed(3, 2), stream_seed(5, "choices"), stream_seed(5, "noops")
    (3002, 7924, 104734)
"""

from __future__ import annotations

__all__ = ["STREAMS", "stream_seed", "worker_seed"]

#: Seeds a run gives its workers and batched envs: ``seed * WORKER_STRIDE + index``.
WORKER_STRIDE = 1000

#: The offset of each stream: ``"choices"`` for a component's own decisions beside its
#: env's (the exploration kernel's start cells, robustification's start points, the goal
#: selector's goals), ``"noops"`` for no-op starts and random exploration, and
#: ``"evaluation_noops"`` for the no-op starts of evaluation envs.
STREAMS = {"choices": 7919, "noops": 104729, "evaluation_noops": 1}


def worker_seed(seed: int, index: int) -> int:
    """The seed of worker (or batched env) ``index`` of a run seeded ``seed``."""
    return seed * WORKER_STRIDE + index


def stream_seed(seed: int, stream: str) -> int:
    """The seed of ``stream`` (one of :data:`STREAMS`) for a component seeded ``seed``.

    Raises:
        ValueError: an unknown stream.
    """
    if stream not in STREAMS:
        raise ValueError(f"stream must be one of {tuple(STREAMS)}, got {stream!r}")
    return seed + STREAMS[stream]
