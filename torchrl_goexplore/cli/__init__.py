"""The ``goexplore`` command line (:func:`main`), one module a system's commands."""

from torchrl_goexplore.cli.commands import main

__all__ = ["main"]
