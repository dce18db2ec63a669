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
from typing import Any

import numpy as np

__all__ = [
    "FORMAT_VERSION",
    "ArchiveError",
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
COLUMNS = {
    "meta",
    "keys",
    "score",
    "length",
    "seen",
    "chosen",
    "chosen_since_new",
    "traj_entry",
    "found_at",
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
