"""Run folders: a lock held for the run's lifetime, and checkpoints committed as one unit.

A run folder holds what a long command (``goexplore explore``) leaves behind::

    run.json              the options the run was started with (written at start)
    .lock                 held (``fcntl.flock``) by the process that runs it
    checkpoints/000042/   one complete checkpoint: its files and a manifest.json of their
                          sizes and SHA-256 digests, written last
    checkpoint            symlink to the current checkpoint directory
    archive.npz, ...      symlinks through ``checkpoint`` to each file of the current one
    logs/                 the logger's output

A checkpoint is written into a fresh staging directory, synced to disk, renamed into
``checkpoints/`` and then made current by replacing the ``checkpoint`` symlink with one
``rename(2)``, which is atomic: a kill at any moment leaves either the previous complete
checkpoint or the new one current, never a mix of the two. The previous checkpoint is kept,
so a current one damaged later (a disk error, a copy cut short) is detected by its manifest
and the run resumes from the one before.

Examples:
    >>> import tempfile, json
    >>> from pathlib import Path
    >>> root = Path(tempfile.mkdtemp()) / "run"
    >>> run = RunFolder(root)
    >>> run.create(overwrite=False)
    >>> with run.lock():
    ...     run.write_config({"frames": 100})
    ...     _ = run.commit(lambda d: (d / "state.json").write_text('{"frames": 10}'))
    >>> json.loads((root / "state.json").read_text())
    {'frames': 10}
    >>> run.load_checkpoint().name
    '000001'
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import socket
import sys
import time
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

__all__ = [
    "CheckpointError",
    "RunFolder",
    "RunFolderError",
    "atomic_write_text",
    "read_json",
    "trim_csv_logs",
]

MANIFEST = "manifest.json"
CONFIG = "run.json"
LOCK = ".lock"
CURRENT = "checkpoint"
CHECKPOINTS = "checkpoints"
_STAGING = ".staging-"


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
) -> dict[str, Any]:
    """Reads a JSON object, refusing a missing, empty, malformed or incomplete file by name.

    Args:
        path: the file.
        required: keys the object must have.
        error: the exception raised for a damaged file.
        missing_error: the one raised for a missing file (``error`` if None).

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
        torchrl_goexplore.runs.CheckpointError: ...c.json is not valid JSON (truncated or corrupt...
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
    if not isinstance(data, dict):
        raise error(f"{path} does not hold a JSON object")
    missing = [k for k in required if k not in data]
    if missing:
        raise error(f"{path} lacks {missing}")
    return data


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _fsync_dir(path: Path) -> None:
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


class RunFolder:
    """The output folder of one run: creation rules, lock, config and atomic checkpoints.

    Args:
        path: the folder.
        keep: complete checkpoints kept on disk (the current one and ``keep - 1`` before it,
            the fallbacks for a damaged current one); at least 1.
    """

    def __init__(self, path: str | os.PathLike, keep: int = 2) -> None:
        if keep < 1:
            raise ValueError(f"keep must be >= 1, got {keep}")
        self.path = Path(path)
        self.keep = keep
        self._lock_fh: Any = None

    # -- creation and lock ---------------------------------------------------------------
    def is_run(self) -> bool:
        """Whether the folder holds a run (its config or a checkpoint)."""
        return (self.path / CONFIG).is_file() or (self.path / CHECKPOINTS).is_dir()

    def create(self, overwrite: bool) -> None:
        """Makes the folder for a new run.

        Raises:
            RunFolderError: the folder is not empty and ``overwrite`` is False, or
                ``overwrite`` is asked of a folder that holds files that are not a run.
        """
        if self.path.exists() and not self.path.is_dir():
            raise RunFolderError(f"--out {self.path} is a file, not a folder")
        entries = [p for p in self.path.iterdir() if p.name != LOCK] if self.path.is_dir() else []
        if entries and not overwrite:
            what = "a run" if self.is_run() else f"{len(entries)} file(s)"
            raise RunFolderError(
                f"--out {self.path} is not empty (it holds {what}): continue it with "
                f"--resume {self.path}, replace it with --overwrite, or choose another folder"
            )
        if entries and not self.is_run():
            raise RunFolderError(
                f"--overwrite: {self.path} holds files that are not a goexplore run; "
                "refusing to delete them, choose another folder"
            )
        self.path.mkdir(parents=True, exist_ok=True)

    def clear(self) -> None:
        """Deletes everything in the folder but the lock (``--overwrite``; hold the lock)."""
        for entry in self.path.iterdir():
            if entry.name == LOCK:
                continue
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            else:
                entry.unlink()

    @contextlib.contextmanager
    def lock(self) -> Iterator[None]:
        """Holds the folder's lock; another process asking for it fails at once.

        Raises:
            RunFolderError: naming the folder and the process that holds the lock.
        """
        self.path.mkdir(parents=True, exist_ok=True)
        fh = open(self.path / LOCK, "a+")
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            fh.seek(0)
            holder = fh.read().strip() or "another process"
            fh.close()
            raise RunFolderError(
                f"{self.path} is in use by {holder}; wait for it to end or choose another folder"
            ) from None
        fh.seek(0)
        fh.truncate()
        started = time.strftime("%Y-%m-%d %H:%M:%S")
        fh.write(f"process {os.getpid()} on {socket.gethostname()} (since {started})\n")
        fh.flush()
        self._lock_fh = fh
        try:
            self.remove_stale()
            yield
        finally:
            fh.seek(0)
            fh.truncate()
            fcntl.flock(fh, fcntl.LOCK_UN)
            fh.close()
            self._lock_fh = None

    def _require_lock(self) -> None:
        if self._lock_fh is None:
            raise RuntimeError("hold RunFolder.lock() to write to a run folder")

    def remove_stale(self) -> None:
        """Removes staging directories and temporary files that a killed process left."""
        for tmp in self.path.glob("*.tmp"):
            tmp.unlink(missing_ok=True)
        for tmp in self.path.glob(f".{CURRENT}.*"):
            tmp.unlink(missing_ok=True)
        store = self.path / CHECKPOINTS
        if store.is_dir():
            for staging in store.glob(f"{_STAGING}*"):
                shutil.rmtree(staging, ignore_errors=True)

    # -- config --------------------------------------------------------------------------
    def write_config(self, config: dict[str, Any]) -> None:
        """Writes ``run.json`` atomically."""
        self._require_lock()
        atomic_write_text(self.path / CONFIG, json.dumps(config, indent=1))

    def read_config(self) -> dict[str, Any]:
        """The options the run was started with (``run.json``)."""
        return read_json(self.path / CONFIG)

    # -- checkpoints ---------------------------------------------------------------------
    def _numbered(self) -> list[Path]:
        store = self.path / CHECKPOINTS
        if not store.is_dir():
            return []
        return sorted(
            (p for p in store.iterdir() if p.is_dir() and p.name.isdigit()),
            key=lambda p: int(p.name),
        )

    def commit(self, write: Callable[[Path], Any]) -> Path:
        """Writes a new checkpoint with ``write(staging_dir)`` and makes it current atomically.

        Returns:
            The new checkpoint's directory.
        """
        self._require_lock()
        store = self.path / CHECKPOINTS
        store.mkdir(exist_ok=True)
        staging = store / f"{_STAGING}{os.getpid()}-{uuid.uuid4().hex[:8]}"
        staging.mkdir()
        try:
            write(staging)
            files = sorted(p for p in staging.iterdir() if p.is_file() and p.name != MANIFEST)
            manifest = {
                "created": time.time(),
                "files": {p.name: {"bytes": p.stat().st_size, "sha256": _digest(p)} for p in files},
            }
            for p in files:
                with open(p, "rb") as fh:
                    os.fsync(fh.fileno())
            atomic_write_text(staging / MANIFEST, json.dumps(manifest, indent=1))
            _fsync_dir(staging)
            numbered = self._numbered()
            final = store / f"{int(numbered[-1].name) + 1 if numbered else 1:06d}"
            os.rename(staging, final)
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        _fsync_dir(store)
        current = self.path / CURRENT
        if current.is_dir() and not current.is_symlink():
            # a copy of a run folder that followed the links (shutil.copytree, cp -L): the
            # numbered checkpoints are the truth, the copied directory only a stale view
            shutil.rmtree(current)
        link = self.path / f".{CURRENT}.{uuid.uuid4().hex[:8]}"
        os.symlink(Path(CHECKPOINTS) / final.name, link)
        os.replace(link, current)
        _fsync_dir(self.path)
        self._link_files(manifest["files"])
        for old in self._numbered()[: -self.keep]:
            shutil.rmtree(old, ignore_errors=True)
        return final

    def _link_files(self, names: dict[str, Any]) -> None:
        # stable paths (run/archive.npz, ...) for the tools and people who read a run folder
        for name in names:
            target = Path(CURRENT) / name
            dest = self.path / name
            if dest.is_symlink() and Path(os.readlink(dest)) == target:
                continue
            link = self.path / f".{CURRENT}.{uuid.uuid4().hex[:8]}"
            os.symlink(target, link)
            os.replace(link, dest)

    def verify(self, checkpoint: Path) -> None:
        """Checks every file of ``checkpoint`` against its manifest.

        Raises:
            CheckpointError: naming the first file that is missing, of the wrong size or
                with the wrong digest.
        """
        manifest = read_json(checkpoint / MANIFEST, required=("files",))
        for name, entry in manifest["files"].items():
            f = checkpoint / name
            if not f.is_file():
                raise CheckpointError(f"{f} is missing")
            if f.stat().st_size != entry.get("bytes"):
                raise CheckpointError(
                    f"{f} has {f.stat().st_size} bytes, its manifest says {entry.get('bytes')} "
                    "(truncated or replaced)"
                )
            if _digest(f) != entry.get("sha256"):
                raise CheckpointError(f"{f} is corrupt (its SHA-256 does not match the manifest)")

    def has_checkpoint(self) -> bool:
        """Whether any checkpoint directory exists (complete or not)."""
        return bool(self._numbered())

    def load_checkpoint(self) -> Path:
        """The current checkpoint, verified; the newest intact one if it is damaged.

        Raises:
            CheckpointError: no checkpoint, or none intact (the message names the damage).
        """
        current = self.path / CURRENT
        candidates = self._numbered()[::-1]
        if current.is_symlink() and current.resolve().is_dir():
            chosen = current.resolve()
            candidates = [chosen] + [c for c in candidates if c.resolve() != chosen]
        if not candidates:
            raise CheckpointError(
                f"{self.path} has no checkpoint ({CHECKPOINTS}/ is missing or empty)"
            )
        first_error = None
        for cand in candidates:
            try:
                self.verify(cand)
            except CheckpointError as err:
                first_error = first_error or err
                continue
            if first_error is not None:
                print(
                    f"warning: {first_error}; resuming from the previous checkpoint {cand}",
                    file=sys.stderr,
                )
            return cand
        raise CheckpointError(
            f"{first_error}; no intact checkpoint is left in {self.path / CHECKPOINTS} "
            f"(start a new run with --overwrite)"
        )
