"""Run folders: who wrote what, a lock held for the run's lifetime, atomic checkpoints.

A run folder holds what a long command (``goexplore explore``, ``robustify``,
``policy-explore``) leaves behind::

    .goexplore.json       the command that owns the folder and every entry it wrote
    run.json              the options the run was started with (written at start)
    .lock                 held (``fcntl.flock``) by the process that runs it
    checkpoints/000042/   one complete checkpoint: its files and a manifest.json of their
                          sizes and SHA-256 digests, written last
    checkpoint            symlink to the current checkpoint directory
    archive.npz, ...      symlinks through ``checkpoint`` to each file of the current one
    logs/                 the logger's output

``.goexplore.json`` decides what a later command may do with the folder: ``--overwrite``
replaces only a run of its own command, and only when the folder holds nothing but what
that run wrote; it deletes exactly those entries.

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
    >>> run = RunFolder(root, "explore")
    >>> run.create(overwrite=False)
    >>> with run.lock():
    ...     run.write_config({"frames": 100})
    ...     _ = run.commit(lambda d: (d / "state.json").write_text('{"frames": 10}'))
    >>> json.loads((root / "state.json").read_text())
    {'frames': 10}
    >>> run.load_checkpoint().name
    '000001'
    >>> sorted(run.owner()["entries"])
    ['checkpoint', 'checkpoints', 'run.json', 'state.json']
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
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

from torchrl_goexplore.runs.files import (
    MANIFEST,
    CheckpointError,
    RunFolderError,
    atomic_write_text,
    fsync_dir,
    read_json,
    verify_manifest,
    write_manifest,
)

__all__ = ["COMMANDS", "OWNER", "RunFolder", "adopt", "check_writable", "out_of_space"]

OWNER = ".goexplore.json"
CONFIG = "run.json"
LOCK = ".lock"
CURRENT = "checkpoint"
CHECKPOINTS = "checkpoints"
_STAGING = ".staging-"

#: The commands that write folders, and whether a run of each can be resumed.
COMMANDS = {
    "explore": True,
    "robustify": True,
    "policy-explore": True,
    "demos": False,
    "evaluate": False,
    "video": False,
    "report": False,
}


def read_owner(path: Path) -> dict[str, Any] | None:
    """The ``.goexplore.json`` of a folder (``None`` when it has none or a damaged one)."""
    try:
        owner = read_json(path / OWNER, required=("command", "entries"))
    except CheckpointError:
        return None
    return owner if isinstance(owner["entries"], list) else None


def check_writable(path: Path, command: str, overwrite: bool) -> None:
    """Refuses an ``--out`` that ``command`` may not write, before anything is written.

    A missing or empty folder may be written. A folder with entries only with
    ``overwrite``, and only when ``.goexplore.json`` says ``command`` wrote it and it holds
    nothing else.

    Raises:
        RunFolderError: one line naming the folder, what it holds and the way out.
        ValueError: an unknown ``command``.
    """
    if command not in COMMANDS:
        raise ValueError(f"command must be one of {sorted(COMMANDS)}, got {command!r}")
    if path.exists() and not path.is_dir():
        raise RunFolderError(f"--out {path} is a file, not a folder")
    entries = sorted(p.name for p in path.iterdir() if p.name != LOCK) if path.is_dir() else []
    if not entries:
        return
    owner = read_owner(path)
    own = owner is not None and owner["command"] == command
    if not overwrite:
        if own:
            again = f"continue it with --resume {path}, " if COMMANDS[command] else ""
            raise RunFolderError(
                f"--out {path} is not empty (it holds a `goexplore {command}` output): "
                f"{again}replace it with --overwrite, or choose another folder"
            )
        raise RunFolderError(
            f"--out {path} is not empty ({len(entries)} entries, such as {entries[0]}): "
            "choose another folder"
        )
    if owner is None:
        raise RunFolderError(
            f"--overwrite: {path} holds files that goexplore did not write "
            f"(such as {entries[0]}); refusing to delete them, choose another folder"
        )
    if not own:
        raise RunFolderError(
            f"--overwrite: {path} holds a `goexplore {owner['command']}` output, not one of "
            f"`goexplore {command}`; choose another folder"
        )
    foreign = [e for e in entries if e != OWNER and e not in owner["entries"]]
    if foreign:
        raise RunFolderError(
            f"--overwrite: {path} also holds {len(foreign)} entries the run did not write "
            f"(such as {foreign[0]}); move them out or choose another folder"
        )


def adopt(file: Path) -> bool:
    """Records a file written into a goexplore folder (a report page beside the run it
    shows) as that folder's own, so that ``--overwrite`` may replace the folder later.

    Returns False, leaving the folder as it is, where the folder is no goexplore output or
    another process holds its lock (a run still running).
    """
    folder = file.parent
    owner = read_owner(folder)
    if owner is None or owner["command"] not in COMMANDS:
        return False
    run = RunFolder(folder, owner["command"])
    try:
        with run.lock():
            run.own(file.name)
    except RunFolderError:
        return False
    return True


def out_of_space(err: BaseException, path: Path) -> bool:
    """Whether ``err``, raised writing under ``path``, is a full disk: ``ENOSPC``, or the
    ``RuntimeError`` of ``torch.save``'s zip writer (which drops the errno) on a file
    system with less than 1 MiB left."""
    if isinstance(err, OSError) and err.errno in (errno.ENOSPC, errno.EDQUOT):
        return True
    if isinstance(err, RuntimeError):
        try:
            return shutil.disk_usage(path).free < 2**20
        except OSError:
            return False
    return False


class RunFolder:
    """The output folder of one run: ownership, creation rules, lock, config and atomic
    checkpoints.

    Args:
        path: the folder.
        command: the command that writes it (a key of :data:`COMMANDS`).
        keep: complete checkpoints kept on disk (the current one and ``keep - 1`` before it,
            the fallbacks for a damaged current one); at least 1.
    """

    def __init__(self, path: str | os.PathLike, command: str, keep: int = 2) -> None:
        if keep < 1:
            raise ValueError(f"keep must be >= 1, got {keep}")
        if command not in COMMANDS:
            raise ValueError(f"command must be one of {sorted(COMMANDS)}, got {command!r}")
        self.path = Path(path)
        self.command = command
        self.keep = keep
        self._lock_fh: Any = None

    # -- ownership, creation and lock ----------------------------------------------------
    def owner(self) -> dict[str, Any] | None:
        """``.goexplore.json``: the command that wrote the folder and the entries it wrote."""
        return read_owner(self.path)

    def is_run(self) -> bool:
        """Whether the folder holds a run of this folder's command."""
        owner = self.owner()
        return owner is not None and owner["command"] == self.command

    def create(self, overwrite: bool) -> None:
        """Makes the folder for a new run (see :func:`check_writable` for the rules).

        Raises:
            RunFolderError: the folder may not be written as asked.
        """
        check_writable(self.path, self.command, overwrite)
        self.path.mkdir(parents=True, exist_ok=True)

    def own(self, *names: str) -> None:
        """Records top-level entries as written by this run (``--overwrite`` deletes them)."""
        self._require_lock()
        owner = self.owner() or {"command": self.command, "entries": []}
        added = [n for n in names if n not in owner["entries"]]
        if added or not (self.path / OWNER).is_file():
            owner["entries"] = sorted({*owner["entries"], *added})
            atomic_write_text(self.path / OWNER, json.dumps(owner, indent=1))

    def child(self, name: str) -> Path:
        """``path / name``, recorded as this run's (for the logger's folder, pictures)."""
        self.own(name)
        return self.path / name

    def clear(self) -> None:
        """Deletes the entries this run wrote (``--overwrite``; hold the lock)."""
        self._require_lock()
        owner = self.owner()
        for name in owner["entries"] if owner else []:
            entry = self.path / name
            if entry.is_dir() and not entry.is_symlink():
                shutil.rmtree(entry)
            elif entry.exists() or entry.is_symlink():
                entry.unlink()
        atomic_write_text(
            self.path / OWNER, json.dumps({"command": self.command, "entries": []}, indent=1)
        )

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
            self.own()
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
        self.own(CONFIG)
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
        self.own(CHECKPOINTS, CURRENT)
        store = self.path / CHECKPOINTS
        store.mkdir(exist_ok=True)
        staging = store / f"{_STAGING}{os.getpid()}-{uuid.uuid4().hex[:8]}"
        staging.mkdir()
        try:
            write(staging)
            files = [p for p in staging.iterdir() if p.is_file() and p.name != MANIFEST]
            manifest = write_manifest(staging, files)
            fsync_dir(staging)
            numbered = self._numbered()
            final = store / f"{int(numbered[-1].name) + 1 if numbered else 1:06d}"
            os.rename(staging, final)
        except BaseException as err:
            shutil.rmtree(staging, ignore_errors=True)
            if out_of_space(err, store):
                current = self.path / CURRENT
                last = current.resolve() if current.is_symlink() else None
                kept = f"the last checkpoint, {last}, is intact" if last else "no checkpoint yet"
                raise RunFolderError(
                    f"no space left on device while writing a checkpoint of {self.path} "
                    f"({err}); {kept}"
                ) from None
            raise
        fsync_dir(store)
        current = self.path / CURRENT
        if current.is_dir() and not current.is_symlink():
            # a copy of a run folder that followed the links (shutil.copytree, cp -L): the
            # numbered checkpoints are the truth, the copied directory only a stale view
            shutil.rmtree(current)
        link = self.path / f".{CURRENT}.{uuid.uuid4().hex[:8]}"
        os.symlink(Path(CHECKPOINTS) / final.name, link)
        os.replace(link, current)
        fsync_dir(self.path)
        self._link_files(manifest["files"])
        for old in self._numbered()[: -self.keep]:
            shutil.rmtree(old, ignore_errors=True)
        return final

    def _link_files(self, names: dict[str, Any]) -> None:
        # stable paths (run/archive.npz, ...) for the tools and people who read a run folder
        self.own(*names)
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
        verify_manifest(checkpoint)

    def has_checkpoint(self) -> bool:
        """Whether any checkpoint directory exists (complete or not)."""
        return bool(self._numbered())

    def current_checkpoint(self) -> Path:
        """The current checkpoint, verified (no fallback: a reader wants this one).

        Raises:
            CheckpointError: no current checkpoint, or a damaged one (the file named).
        """
        current = self.path / CURRENT
        if not (current.is_symlink() and current.resolve().is_dir()):
            raise CheckpointError(f"{self.path} has no current checkpoint ({CURRENT} link)")
        chosen = current.resolve()
        self.verify(chosen)
        return chosen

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
