"""Robustification checkpoints: plain contents, written atomically, read with ``weights_only``.

A checkpoint holds only tensors, plain containers (dict, list, tuple), numbers, strings,
booleans and ``None`` (:func:`to_plain` converts numpy arrays and scalars, dataclasses and
paths on the way in), so :func:`load_checkpoint` reads it with
``torch.load(..., weights_only=True)``: nothing in a checkpoint can run code. A file that
is missing, empty, truncated, corrupt, foreign (objects other than those, or another
program's dict) or from another version is refused with a :class:`CheckpointError` whose
one-line message names the file and what to do. A checkpoint committed into a run folder
(:class:`~torchrl_goexplore.runs.RunFolder`) is also checked against its manifest's
SHA-256 digests, with the files committed beside it (the summary, a policy archive).
"""

from __future__ import annotations

import dataclasses
import pickle
import zipfile
from pathlib import Path, PurePath
from typing import Any

import numpy as np
import torch

from torchrl_goexplore.runs import MANIFEST, CheckpointError, verify_manifest

__all__ = [
    "CHECKPOINT_VERSION",
    "REQUIRED_ENTRIES",
    "checkpoint_file",
    "load_checkpoint",
    "save_checkpoint",
    "to_plain",
]

#: Version written by :func:`save_checkpoint`; version 1 files (which also held the
#: loss's own copy of the parameters) hold every entry version 2 reads.
CHECKPOINT_VERSION = 2
_READABLE_VERSIONS = (1, 2)

#: The entries :func:`load_checkpoint` requires.
REQUIRED_ENTRIES = (
    "version",
    "task",
    "config",
    "actor",
    "critic",
    "optimizer",
    "curriculum",
    "counters",
    "history",
    "evaluations",
    "episode_scores",
)

_NEXT_STEP = "give the output folder of a `goexplore robustify` run (or its checkpoint.pt)"


def to_plain(obj: Any) -> Any:
    """``obj`` with numpy arrays as tensors, numpy scalars as numbers, dataclasses as
    dicts and paths as strings: only what ``torch.load(weights_only=True)`` reads.

    Raises:
        TypeError: an object of another type (named in the message).

    Examples:
        >>> to_plain({"x": np.float64(0.5), "a": np.arange(2), "p": [Path("runs/a"), (1, None)]})
        {'x': 0.5, 'a': tensor([0, 1]), 'p': ['runs/a', (1, None)]}
    """
    if isinstance(obj, np.generic):  # before float: np.float64 is one, but pickles as numpy
        return obj.item()
    if obj is None or isinstance(obj, (bool, int, float, str, torch.Tensor)):
        return obj
    if isinstance(obj, np.ndarray):
        return torch.from_numpy(np.array(obj))
    if isinstance(obj, PurePath):
        return str(obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return to_plain(dataclasses.asdict(obj))
    if isinstance(obj, dict):
        return {to_plain(k): to_plain(v) for k, v in obj.items()}
    if isinstance(obj, tuple):
        return tuple(to_plain(v) for v in obj)
    if isinstance(obj, list):
        return [to_plain(v) for v in obj]
    raise TypeError(f"a checkpoint holds no {type(obj).__name__} ({obj!r:.80})")


def checkpoint_file(path: str | Path) -> Path:
    """``path`` itself, or ``path/checkpoint.pt`` when ``path`` is a folder."""
    path = Path(path)
    return path / "checkpoint.pt" if path.is_dir() else path


def save_checkpoint(state: dict[str, Any], path: str | Path) -> Path:
    """Writes ``to_plain(state)`` to ``path`` atomically (a temporary file, then a rename)."""
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    torch.save(to_plain(state), tmp)
    tmp.replace(path)
    return path


def _first_line(err: BaseException) -> str:
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    # torch's weights_only refusal explains itself on a later line
    useful = [line for line in lines if "Unsupported" in line or "WeightsUnpickler" in line]
    text = (useful or lines or [""])[0][:160]
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


def _check_archive(file: Path, next_step: str = _NEXT_STEP) -> None:
    """The file is a complete zip archive whose records match their CRC-32 checksums
    (``torch.load`` does not check them, so flipped bytes in tensor data would load)."""
    corrupt = f"restore the file or {next_step}"
    if not zipfile.is_zipfile(file):
        raise CheckpointError(
            f"{file}: not a torch checkpoint archive (truncated, corrupt or another "
            f"format); {corrupt}"
        )
    try:
        with zipfile.ZipFile(file) as archive:
            bad = archive.testzip()
    except (zipfile.BadZipFile, OSError, EOFError, ValueError, UnicodeDecodeError) as err:
        raise CheckpointError(
            f"{file}: corrupt checkpoint archive ({_first_line(err)}); {corrupt}"
        ) from None
    if bad is not None:
        raise CheckpointError(
            f"{file}: corrupt checkpoint: record {bad} does not match its checksum; {corrupt}"
        )


def load_checkpoint(
    path: str | Path,
    *,
    required: tuple[str, ...] = REQUIRED_ENTRIES,
    versions: tuple[int, ...] = _READABLE_VERSIONS,
    what: str = "robustification",
    next_step: str = _NEXT_STEP,
) -> dict[str, Any]:
    """The contents of a checkpoint (a file or its run folder): by default a
    robustification one; ``required``, ``versions``, ``what`` (the kind, in messages) and
    ``next_step`` (what to do, in messages) describe another program's checkpoints.

    Raises:
        CheckpointError: the file is missing, empty, truncated or corrupt, holds objects
            other than tensors and plain containers, misses entries, or has another
            version.
    """
    file = checkpoint_file(path)
    if not file.is_file():
        raise CheckpointError(f"{file}: no checkpoint there; {next_step}")
    if file.stat().st_size == 0:
        raise CheckpointError(f"{file}: the checkpoint is empty (0 bytes); {next_step}")
    committed = file.resolve().parent
    if (committed / MANIFEST).is_file():
        verify_manifest(committed)
    _check_archive(file, next_step)
    try:
        state = torch.load(file, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        raise CheckpointError(
            f"{file}: refused: it holds objects other than tensors and plain containers, "
            f"which are never loaded ({_first_line(err)}); {next_step}"
        ) from None
    except (RuntimeError, EOFError, OSError, ValueError, KeyError) as err:
        raise CheckpointError(
            f"{file}: corrupt checkpoint ({_first_line(err)}); restore the file or {next_step}"
        ) from None
    if not isinstance(state, dict):
        raise CheckpointError(
            f"{file}: not a {what} checkpoint (it holds a {type(state).__name__}); {next_step}"
        )
    missing = [key for key in required if key not in state]
    if missing:
        raise CheckpointError(
            f"{file}: not a {what} checkpoint (no {', '.join(missing)}); {next_step}"
        )
    if state["version"] not in versions:
        raise CheckpointError(
            f"{file}: checkpoint version {state['version']!r}, this package reads "
            f"{list(versions)}; {next_step}"
        )
    return state
