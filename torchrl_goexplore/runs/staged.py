"""Outputs written whole or not at all: a staging folder moved into place when complete.

The one-shot commands (``goexplore demos``, ``evaluate``, ``video``, ``report``) write
their ``--out`` through :func:`staged_output`: everything goes into a staging folder beside
``--out``, and only a complete output replaces what was there, so a command that fails
halfway leaves the old folder as it was. The rules of
:func:`~torchrl_goexplore.runs.folder.check_writable` decide, before anything is written,
whether ``--out`` may be written at all.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import uuid
from collections.abc import Iterator
from pathlib import Path

from torchrl_goexplore.runs.files import RunFolderError, atomic_write_text, fsync_dir
from torchrl_goexplore.runs.folder import OWNER, check_writable

__all__ = ["check_writable_file", "staged_file", "staged_output"]


@contextlib.contextmanager
def staged_output(out: str | os.PathLike, command: str, overwrite: bool) -> Iterator[Path]:
    """Yields a staging folder for ``command``'s output; moves it to ``out`` at the end.

    The output replaces ``out`` only when the block completes; an exception removes the
    staging folder and leaves ``out`` untouched. A second process staging the same
    ``out`` fails at once.

    Raises:
        RunFolderError: ``out`` may not be written (see
            :func:`~torchrl_goexplore.runs.folder.check_writable`) or is in use.

    Examples:
        >>> import tempfile
        >>> out = Path(tempfile.mkdtemp()) / "eval"
        >>> with staged_output(out, "evaluate", overwrite=False) as staging:
        ...     _ = (staging / "summary.json").write_text("{}")
        >>> sorted(p.name for p in out.iterdir())
        ['.goexplore.json', 'summary.json']
        >>> with staged_output(out, "evaluate", overwrite=False) as staging:
        ...     pass
        Traceback (most recent call last):
        ...
        torchrl_goexplore.runs.files.RunFolderError: --out ... holds a `goexplore evaluate` ...
    """
    out = Path(out)
    check_writable(out, command, overwrite)
    out.parent.mkdir(parents=True, exist_ok=True)
    with _parent_lock(out):
        check_writable(out, command, overwrite)  # the folder may have changed meanwhile
        tag = f"{os.getpid()}-{uuid.uuid4().hex[:8]}"
        staging = out.parent / f".{out.name}.staging-{tag}"
        staging.mkdir()
        try:
            yield staging
            entries = sorted(p.name for p in staging.iterdir())
            owner = {"command": command, "entries": entries}
            atomic_write_text(staging / OWNER, json.dumps(owner, indent=1))
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        _swap_in(staging, out, f".{out.name}.old-{tag}")


def check_writable_file(out: Path, overwrite: bool) -> None:
    """Refuses a one-file ``--out`` (a video, a report page) that is a folder, or a file
    that exists when ``overwrite`` is not given.

    Raises:
        RunFolderError: one line naming ``out`` and the way out.
    """
    if out.is_dir():
        raise RunFolderError(f"--out {out} is a folder, not a file: give the file to write")
    if out.exists() and not overwrite:
        raise RunFolderError(
            f"--out {out} exists: replace it with --overwrite, or choose another file"
        )


@contextlib.contextmanager
def staged_file(out: str | os.PathLike, overwrite: bool) -> Iterator[Path]:
    """Yields a temporary path beside ``out`` (with its suffix, which picks a video's
    format); renames it to ``out`` when the block completes, so a command that fails
    halfway leaves no half-written file and an existing ``out`` as it was.

    Raises:
        RunFolderError: see :func:`check_writable_file`, or ``out`` is being written.

    Examples:
        >>> import tempfile
        >>> out = Path(tempfile.mkdtemp()) / "page.html"
        >>> with staged_file(out, overwrite=False) as tmp:
        ...     _ = tmp.write_text("<html></html>")
        >>> out.read_text()
        '<html></html>'
        >>> with staged_file(out, overwrite=False) as tmp:
        ...     pass
        Traceback (most recent call last):
        ...
        torchrl_goexplore.runs.files.RunFolderError: --out ...page.html exists: replace it ...
    """
    out = Path(out)
    check_writable_file(out, overwrite)
    out.parent.mkdir(parents=True, exist_ok=True)
    with _parent_lock(out, remove=True):
        check_writable_file(out, overwrite)
        tmp = out.parent / f".{out.stem}.staging-{os.getpid()}-{uuid.uuid4().hex[:8]}{out.suffix}"
        try:
            yield tmp
            if not tmp.is_file():
                raise RunFolderError(f"nothing was written for --out {out}")
            os.replace(tmp, out)
            fsync_dir(out.parent)
        finally:
            tmp.unlink(missing_ok=True)


def _swap_in(staging: Path, out: Path, old_name: str) -> None:
    """Renames ``staging`` to ``out``; an existing ``out`` (checked) goes first."""
    old = out.parent / old_name
    if out.exists():
        os.rename(out, old)
    os.rename(staging, out)
    fsync_dir(out.parent)
    shutil.rmtree(old, ignore_errors=True)


@contextlib.contextmanager
def _parent_lock(out: Path, remove: bool = False) -> Iterator[None]:
    # the lock lives beside the output: the output folder itself is replaced whole.
    # ``remove``: a one-file output takes its lock away again, so that no entry is left in
    # the folder it was written to (a report page inside a run, which --overwrite checks)
    lock = out.parent / f".{out.name}.lock"
    fh = open(lock, "a+")
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.close()
        raise RunFolderError(
            f"--out {out} is being written by another process; wait for it to end or choose "
            "another folder"
        ) from None
    try:
        yield
    finally:
        if remove:
            lock.unlink(missing_ok=True)
        fcntl.flock(fh, fcntl.LOCK_UN)
        fh.close()
