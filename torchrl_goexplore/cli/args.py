"""Argument types of the command line: counts and durations that must be positive.

A zero or negative count (``--steps 0``, ``--log-every 0``) or duration (``--minutes -1``)
is refused by argparse with the option's name and the value, instead of silently falling
back to a default or running a run that cannot be meant.
"""

from __future__ import annotations

import argparse

__all__ = ["count", "count_or_zero", "positive"]


def count(text: str) -> int:
    """An integer of at least 1.

    Examples:
        >>> count("3")
        3
        >>> count("0")
        Traceback (most recent call last):
        ...
        argparse.ArgumentTypeError: must be an integer >= 1, got '0'
    """
    return _int(text, 1)


def count_or_zero(text: str) -> int:
    """An integer of at least 0 (``0``: none).

    Examples:
        >>> count_or_zero("0")
        0
    """
    return _int(text, 0)


def positive(text: str) -> float:
    """A number above 0.

    Examples:
        >>> positive("0.5")
        0.5
        >>> positive("-1")
        Traceback (most recent call last):
        ...
        argparse.ArgumentTypeError: must be a number > 0, got '-1'
    """
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def _int(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
    return value
