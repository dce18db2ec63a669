"""The ``goexplore`` command line: one module a system's commands.

:mod:`~torchrl_goexplore.cli.explore` (``explore``, ``plot``),
:mod:`~torchrl_goexplore.cli.demos` (``demos``), :mod:`~torchrl_goexplore.cli.robustify`
(``robustify``), :mod:`~torchrl_goexplore.cli.evaluate` (``evaluate``),
:mod:`~torchrl_goexplore.cli.policy_explore`
(``policy-explore``) and :mod:`~torchrl_goexplore.cli.reporting` (``video``, ``report``).
"""

from __future__ import annotations

import argparse
import errno
import sys
from typing import NoReturn

from torchrl_goexplore.archive import ArchiveError
from torchrl_goexplore.cli import (
    demos,
    evaluate,
    explore,
    policy_explore,
    reporting,
    robustify,
)
from torchrl_goexplore.collectors.workers import WorkerError
from torchrl_goexplore.data.buffer import DemoBufferError
from torchrl_goexplore.extras import run_command
from torchrl_goexplore.runs import CheckpointError, RunFolderError

__all__ = ["Parser", "main", "make_parser"]


class Parser(argparse.ArgumentParser):
    """argparse's parser, whose refusal of an option is one line: the command, the option,
    what it allows, and where the help is (no usage block of twenty lines above it)."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def make_parser() -> argparse.ArgumentParser:
    """The parser of every ``goexplore`` command (each sub-command's parser a
    :class:`Parser` too)."""
    parser = Parser(prog="goexplore", description="Go-Explore on TorchRL")
    sub = parser.add_subparsers(dest="command", required=True)
    for commands in (explore, demos, robustify, evaluate, policy_explore, reporting):
        commands.add_commands(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = make_parser().parse_args(argv)
    try:
        run_command(args)
    except (RunFolderError, CheckpointError, ArchiveError, DemoBufferError, WorkerError) as err:
        # bad input (a folder in use, a damaged file): one line that names it, no traceback
        raise SystemExit(f"goexplore {args.command}: {err}") from None
    except OSError as err:
        if err.errno not in (errno.ENOSPC, errno.EDQUOT):
            raise
        # a full disk outside a checkpoint (a log line, a picture): checkpoints are atomic
        raise SystemExit(
            f"goexplore {args.command}: no space left on device while writing "
            f"{err.filename or 'a file'}; the run's last checkpoint is intact"
        ) from None
    return 0


if __name__ == "__main__":
    sys.exit(main())
