"""Archive files: one versioned ``.npz`` of numpy columns, written atomically, read with checks.

:func:`write_archive_file` writes through a uniquely named temporary file and a rename, so
a reader sees the old file or the new one. :func:`read_archive_file` refuses, naming the
file, anything that is not a complete archive of this format: empty, truncated, corrupt
(the zip checksums), another format version, missing columns or metadata.
"""

from __future__ import annotations

import json
import os
import zipfile
import zlib
from pathlib import Path
from typing import Any, Protocol

import numpy as np

__all__ = [
    "CELL_COLUMNS",
    "FORMAT_VERSION",
    "ArchiveError",
    "ArchiveParts",
    "archive_arrays",
    "archive_meta",
    "fill_archive",
    "read_archive_file",
    "read_npz_file",
    "write_archive_file",
]

FORMAT_VERSION = 2

META_KEYS = {
    "format_version",
    "weights",
    "max_cells",
    "max_snapshot_bytes",
    "action_shape",
    "action_dtype",
    "refused_cells",
    "improvements",
    "user",
}
#: The per-cell columns of an archive file, in the archive's order.
CELL_COLUMNS = (
    "keys",
    "score",
    "length",
    "seen",
    "chosen",
    "chosen_since_new",
    "traj_entry",
    "found_at",
)
#: Every array of an archive file.
COLUMNS = {
    "meta",
    *CELL_COLUMNS,
    "snapshot_lengths",
    "snapshot_blob",
    "log_parent",
    "log_action",
    "log_reward",
    "finished_entry",
    "finished_score",
    "finished_length",
}


class ArchiveError(ValueError):
    """An archive file that cannot be read: missing, truncated, corrupt or of another format."""


class ArchiveParts(Protocol):
    """What an archive file holds of an :class:`~torchrl_goexplore.archive.Archive`: its
    settings and counters, its snapshots and its growable columns by their file names."""

    weights: Any
    max_cells: int | None
    max_snapshot_bytes: int | None
    refused_cells: int
    improvements: int
    log: Any
    snapshots: list[bytes]
    snapshot_bytes: int
    user_metadata: dict[str, Any]

    def file_columns(self) -> dict[str, Any]:
        """The growable columns, by their names in the file."""


def archive_meta(archive: ArchiveParts, user: dict[str, Any] | None = None) -> dict[str, Any]:
    """The JSON metadata of ``archive``'s file: settings, counters and ``user``'s entries."""
    return {
        "format_version": FORMAT_VERSION,
        "weights": archive.weights.to_dict(),
        "max_cells": archive.max_cells,
        "max_snapshot_bytes": archive.max_snapshot_bytes,
        "refused_cells": archive.refused_cells,
        "improvements": archive.improvements,
        "action_shape": list(archive.log.action_shape),
        "action_dtype": str(archive.log.action.data.dtype),
        "user": user or {},
    }


def archive_arrays(archive: ArchiveParts) -> dict[str, np.ndarray]:
    """The arrays of ``archive``'s file: its columns, trajectory log and finished episodes
    (copies), and the snapshots as one byte blob with their lengths."""
    arrays = {name: col.view().copy() for name, col in archive.file_columns().items()}
    arrays["snapshot_lengths"] = np.array([len(s) for s in archive.snapshots], dtype=np.int64)
    arrays["snapshot_blob"] = np.frombuffer(b"".join(archive.snapshots), dtype=np.uint8)
    return arrays


def fill_archive(archive: ArchiveParts, data: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
    """Loads the arrays and counters of a file into the empty ``archive`` built with the
    file's settings (the caller indexes its cells).

    Raises:
        ValueError: columns of different lengths, or snapshot lengths that do not match the
            snapshot bytes.
    """
    archive.refused_cells = meta["refused_cells"]
    archive.improvements = meta["improvements"]
    columns = archive.file_columns()
    for name, col in columns.items():
        col.extend(data[name])
    rows = len(columns["keys"].view())
    lengths = data["snapshot_lengths"]
    if any(len(columns[name].view()) != rows for name in ("score", "length")):
        raise ValueError("columns of different lengths")
    if len(lengths) != rows or int(lengths.sum()) != len(data["snapshot_blob"]):
        raise ValueError("snapshot lengths do not match the snapshot bytes")
    blob = data["snapshot_blob"].tobytes()
    offsets = np.concatenate([[0], np.cumsum(lengths)])
    archive.snapshots = [blob[a:b] for a, b in zip(offsets[:-1], offsets[1:], strict=True)]
    archive.snapshot_bytes = int(offsets[-1])
    archive.user_metadata = meta["user"]


def write_archive_file(
    path: str | os.PathLike, meta: dict[str, Any], arrays: dict[str, np.ndarray]
) -> None:
    """Writes ``meta`` (JSON) and ``arrays`` to ``path`` atomically."""
    path = Path(path)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_npz_file(
    path: str | os.PathLike, what: str = "archive"
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The JSON metadata and the other arrays of a file :func:`write_archive_file` wrote.

    Args:
        path: the file.
        what: what the file should be, in the messages (``"archive"``, ``"policy archive"``).

    Raises:
        ArchiveError: no file at ``path``, or one that is empty, truncated, corrupt (the zip
            checksums) or without the metadata; the message names the file.
    """
    path = Path(path)
    if not path.is_file():
        raise ArchiveError(f"no {what} at {path}")
    if path.stat().st_size == 0:
        raise ArchiveError(f"{path} is empty (0 bytes): the write that made it was cut")
    foreign = (
        f"{path} is not {'an' if what[0] in 'aeiou' else 'a'} {what} written by torchrl-goexplore"
    )
    try:
        loaded = np.load(path, allow_pickle=False)
        if not isinstance(loaded, np.lib.npyio.NpzFile):
            raise ArchiveError(foreign)
        with loaded as data:
            arrays = {name: data[name] for name in data.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as err:
        raise ArchiveError(
            f"{foreign}, or it is truncated or corrupt ({type(err).__name__}: {err})"
        ) from err
    try:
        meta = json.loads(str(arrays.pop("meta")))
        if not isinstance(meta, dict):
            raise ValueError("metadata is not a mapping")
    except (KeyError, ValueError, TypeError) as err:
        raise ArchiveError(foreign) from err
    return meta, arrays


def read_archive_file(path: str | os.PathLike) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The metadata and columns of an archive file.

    Raises:
        ArchiveError: no file at ``path``, or one that is empty, truncated, corrupt, of
            another format version or lacking a column; the message names the file.
    """
    meta, arrays = read_npz_file(path)
    if meta.get("format_version") != FORMAT_VERSION:
        raise ArchiveError(
            f"archive format version {meta.get('format_version')} at {path}; "
            f"this library reads version {FORMAT_VERSION}"
        )
    if not META_KEYS <= set(meta):
        raise ArchiveError(f"{path}: archive metadata lacks {sorted(META_KEYS - set(meta))}")
    missing = sorted(COLUMNS - {"meta"} - set(arrays))
    if missing:
        raise ArchiveError(f"{path}: archive lacks the columns {missing}")
    return meta, arrays
