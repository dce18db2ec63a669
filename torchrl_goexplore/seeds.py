"""Every seed the package derives from a run's seed, in one place.

A run's seed gives each worker (and each env of a batch) its own seed,
:func:`worker_seed`; a component that holds several random generators draws each from
its own stream of that seed, :func:`stream_seed`, so that one generator's draws do not
shift another's. The streams are fixed offsets (primes, so that the streams of
neighbouring seeds do not coincide): changing one changes every run's results.

A checkpoint holds where each generator stands, :func:`random_state`, so that a resumed run
draws what the unbroken run would have drawn next (:func:`load_random_state`).

Examples:
    >>> worker_seed(3, 2), stream_seed(5, "choices"), stream_seed(5, "noops")
    (3002, 7924, 104734)
    >>> import numpy as np, torch
    >>> gen, rng = torch.Generator().manual_seed(0), np.random.default_rng(1)
    >>> saved = random_state(gen, rng)
    >>> first = torch.rand(2, generator=gen), rng.random()
    >>> load_random_state(saved, gen, rng)
    >>> torch.equal(torch.rand(2, generator=gen), first[0]) and rng.random() == first[1]
    True
"""

from __future__ import annotations

import base64
from typing import Any

import numpy as np
import torch

__all__ = ["STREAMS", "load_random_state", "random_state", "stream_seed", "worker_seed"]

#: Seeds a run gives its workers and batched envs: ``seed * WORKER_STRIDE + index``.
WORKER_STRIDE = 1000

#: The offset of each stream: ``"choices"`` for a component's own decisions beside its
#: env's (the exploration kernel's start cells, robustification's start points, the goal
#: selector's goals), ``"noops"`` for no-op starts and random exploration, and
#: ``"evaluation_noops"`` for the no-op starts of evaluation envs, ``"resumed_workers"`` for
#: workers whose saved state a resume cannot use (another number of workers).
STREAMS = {"choices": 7919, "noops": 104729, "evaluation_noops": 1, "resumed_workers": 15485863}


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


def random_state(generator: torch.Generator | None, rng: np.random.Generator) -> dict[str, Any]:
    """Where ``generator`` (``None``: torch's global one) and ``rng`` stand, as JSON values."""
    torch_state = torch.get_rng_state() if generator is None else generator.get_state()
    return {
        "torch": base64.b64encode(torch_state.numpy().tobytes()).decode("ascii"),
        "numpy": rng.bit_generator.state,
    }


def load_random_state(
    state: dict[str, Any], generator: torch.Generator | None, rng: np.random.Generator
) -> None:
    """Sets ``generator`` (``None``: torch's global one) and ``rng`` to a :func:`random_state`.

    Raises:
        ValueError: ``state`` is not a :func:`random_state` of generators of these kinds.
    """
    try:
        raw = base64.b64decode(state["torch"], validate=True)
        torch_state = torch.frombuffer(bytearray(raw), dtype=torch.uint8)
        if generator is None:
            torch.set_rng_state(torch_state)
        else:
            generator.set_state(torch_state)
        rng.bit_generator.state = state["numpy"]
    except (KeyError, TypeError, RuntimeError, base64.binascii.Error) as err:
        raise ValueError(f"not a saved random state: {err!r}") from err
