"""The files of a run: atomic writes, checked reads, manifests of SHA-256 digests.

Everything a command reads back is checked: JSON files by :func:`read_json` (a missing,
empty, malformed or incomplete file is refused by name), folders of data by the manifest
that :func:`write_manifest` wrote beside them last (:func:`verify_manifest` refuses a
missing, resized or changed file by name).
"""

from __future__ import annotations

import hashlib
import json
import os
import time
import uuid
from collections.abc import Iterable
from pathlib import Path
from typing import Any

__all__ = [
    "MANIFEST",
    "CheckpointError",
    "RunFolderError",
    "atomic_write_text",
    "digest",
    "fsync_dir",
    "read_json",
    "trim_csv_logs",
    "verify_manifest",
    "write_manifest",
]

MANIFEST = "manifest.json"


class RunFolderError(RuntimeError):
    """A run folder that cannot be used as asked (not empty, in use, not a run)."""


class CheckpointError(ValueError):
    """A checkpoint file that is missing, truncated, corrupt or not what it should be; the
    message (one line) names the file."""


def atomic_write_text(path: str | os.PathLike, text: str) -> None:
    """Writes ``text`` to ``path`` through a uniquely named temporary file and a rename.

    Examples:
        >>> import tempfile
        >>> from pathlib import Path
        >>> p = Path(tempfile.mkdtemp()) / "a.json"
        >>> atomic_write_text(p, "{}")
        >>> p.read_text(), sorted(q.name for q in p.parent.iterdir())
        ('{}', ['a.json'])
    """
    path = Path(path)
    tmp = path.with_name(f"{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        with open(tmp, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def read_json(
    path: str | os.PathLike,
    required: tuple[str, ...] = (),
    error: type[Exception] = CheckpointError,
    missing_error: type[Exception] | None = None,
    expect: type = dict,
) -> Any:
    """Reads a JSON object, refusing a missing, empty, malformed or incomplete file by name.

    Args:
        path: the file.
        required: keys the object must have.
        error: the exception raised for a damaged file.
        missing_error: the one raised for a missing file (``error`` if None).
        expect: the type the file holds (``dict``: a JSON object; ``list`` for a history).

    Raises:
        CheckpointError: (or ``error``) naming ``path`` and what is wrong with it.

    Examples:
        >>> import tempfile
        >>> from pathlib import Path
        >>> p = Path(tempfile.mkdtemp()) / "c.json"
        >>> _ = p.write_text('{"config": {}}')
        >>> read_json(p, required=("config",))
        {'config': {}}
        >>> _ = p.write_text('{"conf')
        >>> read_json(p)
        Traceback (most recent call last):
        ...
        torchrl_goexplore.runs.files.CheckpointError: ...c.json is not valid JSON (truncated...
    """
    path = Path(path)
    if not path.is_file():
        raise (missing_error or error)(f"{path} is missing")
    try:
        data = json.loads(path.read_text())
    except UnicodeDecodeError as err:
        raise error(f"{path} is not a text file (corrupt)") from err
    except json.JSONDecodeError as err:
        empty = " (0 bytes)" if path.stat().st_size == 0 else ""
        raise error(f"{path} is not valid JSON{empty} (truncated or corrupt: {err})") from err
    if not isinstance(data, expect):
        what = "a JSON object" if expect is dict else f"a JSON {expect.__name__}"
        raise error(f"{path} does not hold {what}")
    missing = [k for k in required if k not in data]
    if missing:
        raise error(f"{path} lacks {missing}")
    return data


def digest(path: Path) -> str:
    """The SHA-256 of a file, hex."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def fsync_dir(path: Path) -> None:
    """Syncs a directory's entries (a rename in it) to disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def trim_csv_logs(log_dir: str | os.PathLike, max_step: int) -> int:
    """Drops the rows after ``max_step`` (and repeated steps) from TorchRL CSV scalar logs.

    A run killed after its last checkpoint logged steps that its resume will log again; this
    keeps each scalar's file strictly increasing in step. Returns the rows dropped.

    Examples:
        >>> import tempfile
        >>> from pathlib import Path
        >>> d = Path(tempfile.mkdtemp())
        >>> (d / "scalars").mkdir()
        >>> _ = (d / "scalars" / "cells.csv").write_text("10,1.0\\n20,2.0\\n20,2.0\\n30,3.0\\n")
        >>> trim_csv_logs(d, 20)
        2
        >>> (d / "scalars" / "cells.csv").read_text()
        '10,1.0\\n20,2.0\\n'
    """
    dropped = 0
    for csv in sorted(Path(log_dir).rglob("*.csv")):
        kept, last = [], None
        lines = csv.read_text().splitlines()
        for line in lines:
            try:
                step = float(line.split(",", 1)[0])
            except ValueError:
                continue  # a line cut by a kill
            if step > max_step or (last is not None and step <= last):
                continue
            kept.append(line)
            last = step
        dropped += len(lines) - len(kept)
        if len(kept) != len(lines):
            atomic_write_text(csv, "".join(f"{line}\n" for line in kept))
    return dropped


def write_manifest(folder: Path, files: Iterable[Path], sync: bool = True) -> dict[str, Any]:
    """Writes ``folder/manifest.json``: the size and SHA-256 of each of ``files`` (paths
    under ``folder``, named relative to it), synced to disk first when ``sync``.

    Examples:
        >>> import tempfile
        >>> d = Path(tempfile.mkdtemp())
        >>> _ = (d / "a.bin").write_bytes(b"abc")
        >>> manifest = write_manifest(d, [d / "a.bin"])
        >>> manifest["files"]["a.bin"]["bytes"]
        3
        >>> verify_manifest(d)
        >>> _ = (d / "a.bin").write_bytes(b"abd")
        >>> verify_manifest(d)
        Traceback (most recent call last):
        ...
        torchrl_goexplore.runs.files.CheckpointError: ...a.bin is corrupt (its SHA-256 ...
    """
    entries = {}
    for f in sorted(files):
        if sync:
            with open(f, "rb") as fh:
                os.fsync(fh.fileno())
        rel = f.relative_to(folder).as_posix()
        entries[rel] = {"bytes": f.stat().st_size, "sha256": digest(f)}
    manifest = {"created": time.time(), "files": entries}
    atomic_write_text(folder / MANIFEST, json.dumps(manifest, indent=1))
    return manifest


def verify_manifest(folder: Path, error: type[Exception] | None = None) -> None:
    """Checks every file that ``folder/manifest.json`` lists.

    Raises:
        CheckpointError: (or ``error``) naming the manifest or the first file that is
            missing, of another size or with another digest.
    """
    error = error or CheckpointError
    manifest = read_json(folder / MANIFEST, required=("files",), error=error)
    for name, entry in manifest["files"].items():
        f = folder / name
        if not f.is_file():
            raise error(f"{f} is missing")
        if f.stat().st_size != entry.get("bytes"):
            raise error(
                f"{f} has {f.stat().st_size} bytes, its manifest says {entry.get('bytes')} "
                "(truncated or replaced)"
            )
        if digest(f) != entry.get("sha256"):
            raise error(f"{f} is corrupt (its SHA-256 does not match the manifest)")
