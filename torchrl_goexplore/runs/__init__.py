"""Run folders and the files in them: one contract for every command that writes.

* :class:`RunFolder` (:mod:`~torchrl_goexplore.runs.folder`): the folder of a long run
  (``explore``, ``robustify``, ``policy-explore``): who owns it, its lock, its config and
  its checkpoints, each committed as one unit with a manifest of SHA-256 digests.
* :func:`staged_output` (:mod:`~torchrl_goexplore.runs.staged`): the output folder of a
  one-shot command (``demos``, ``evaluate``), written in a staging folder and moved into
  place only when complete; :func:`staged_file` the same for a one-file output (``video``,
  ``report``).
* :mod:`~torchrl_goexplore.runs.files`: atomic writes, checked JSON reads, manifests.
"""

from torchrl_goexplore.runs.files import (
    MANIFEST,
    CheckpointError,
    RunFolderError,
    atomic_write_text,
    digest,
    read_json,
    trim_csv_logs,
    verify_manifest,
    write_manifest,
)
from torchrl_goexplore.runs.folder import COMMANDS, OWNER, RunFolder, adopt, check_writable
from torchrl_goexplore.runs.staged import check_writable_file, staged_file, staged_output

__all__ = [
    "COMMANDS",
    "MANIFEST",
    "OWNER",
    "CheckpointError",
    "RunFolder",
    "RunFolderError",
    "adopt",
    "atomic_write_text",
    "check_writable",
    "check_writable_file",
    "digest",
    "read_json",
    "staged_file",
    "staged_output",
    "trim_csv_logs",
    "verify_manifest",
    "write_manifest",
]
