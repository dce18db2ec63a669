"""Checkpoints of policy-based Go-Explore: what a ``checkpoint.pt`` holds, loaded safely.

The checkpoint sits beside the policy archive (:data:`ARCHIVE_FILE`); both are written
atomically by :meth:`~torchrl_goexplore.policy_explore.PolicyExplorer.save`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from torchrl_goexplore.learning.checkpoint import (
    CheckpointError,
    checkpoint_file,
    load_checkpoint,
)

__all__ = [
    "ACTION_KEY",
    "ARCHIVE_FILE",
    "CHECKPOINT_ENTRIES",
    "CHECKPOINT_KIND",
    "CHECKPOINT_VERSION",
    "NEXT_STEP",
    "load_policy_checkpoint",
]


CHECKPOINT_KIND = "torchrl_goexplore.policy_explore"
CHECKPOINT_VERSION = 1
CHECKPOINT_ENTRIES = (
    "version",
    "kind",
    "config",
    "actor",
    "critic",
    "optimizer",
    "counters",
    "history",
)
NEXT_STEP = "give the output folder of a `goexplore policy-explore` run (or its checkpoint.pt)"
ARCHIVE_FILE = "policy_archive.npz"
#: The archive keeps the executed actions (sticky ones included): what a SIL actor replays.
ACTION_KEY = ("next", "executed_action")


def load_policy_checkpoint(path: str | Path) -> dict[str, Any]:
    """A policy-explore ``checkpoint.pt`` (the file or its run folder), read with
    ``weights_only=True``.

    Raises:
        CheckpointError: missing, damaged, foreign or of another version (named).
    """
    state = load_checkpoint(
        path,
        required=CHECKPOINT_ENTRIES,
        versions=(CHECKPOINT_VERSION,),
        what="policy-explore",
        next_step=NEXT_STEP,
    )
    if state["kind"] != CHECKPOINT_KIND:
        raise CheckpointError(
            f"{checkpoint_file(path)}: not a policy-explore checkpoint (kind "
            f"{state['kind']!r}); {NEXT_STEP}"
        )
    return state
