"""Argument types of the command line: values a command can mean, refused at parse time.

A zero or negative count (``--steps 0``, ``--log-every 0``), a negative seed, a discount
above 1 or a duration of ``-1`` is refused by argparse with the option's name and the
value, instead of silently falling back to a default or failing deep inside a run. The
types live below every layer so that the tasks and the learning layer, which add options of
their own, use them too.
"""

from __future__ import annotations

import argparse

__all__ = [
    "count",
    "count_or_zero",
    "discount",
    "non_negative",
    "positive",
    "unit_interval",
    "widths",
]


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
    """An integer of at least 0 (``0``: none; also a seed).

    Examples:
        >>> count_or_zero("0")
        0
        >>> count_or_zero("-1")
        Traceback (most recent call last):
        ...
        argparse.ArgumentTypeError: must be an integer >= 0, got '-1'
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
    value = _float(text, "a number > 0")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}")
    return value


def non_negative(text: str) -> float:
    """A number of at least 0 (a loss coefficient, a clip).

    Examples:
        >>> non_negative("0")
        0.0
        >>> non_negative("-0.1")
        Traceback (most recent call last):
        ...
        argparse.ArgumentTypeError: must be a number >= 0, got '-0.1'
    """
    value = _float(text, "a number >= 0")
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be a number >= 0, got {text!r}")
    return value


def unit_interval(text: str) -> float:
    """A number in [0, 1] (a discount, a probability).

    Examples:
        >>> unit_interval("0.99")
        0.99
        >>> unit_interval("2")
        Traceback (most recent call last):
        ...
        argparse.ArgumentTypeError: must be a number in [0, 1], got '2'
    """
    value = _float(text, "a number in [0, 1]")
    if not 0 <= value <= 1:
        raise argparse.ArgumentTypeError(f"must be a number in [0, 1], got {text!r}")
    return value


def discount(text: str) -> float:
    """A discount in (0, 1].

    Examples:
        >>> discount("0.999")
        0.999
        >>> discount("0")
        Traceback (most recent call last):
        ...
        argparse.ArgumentTypeError: must be a number in (0, 1], got '0'
    """
    value = _float(text, "a number in (0, 1]")
    if not 0 < value <= 1:
        raise argparse.ArgumentTypeError(f"must be a number in (0, 1], got {text!r}")
    return value


def widths(text: str) -> str:
    """Three convolution filter counts of at least 1, such as ``64,128,128`` (kept as text,
    the form the presets and the stored run options use).

    Examples:
        >>> widths("32,64,64")
        '32,64,64'
        >>> widths("a,b")
        Traceback (most recent call last):
        ...
        argparse.ArgumentTypeError: must be 3 filter counts >= 1 such as 64,128,128, got 'a,b'
    """
    try:
        values = [int(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 3 or min(values) < 1:
        raise argparse.ArgumentTypeError(
            f"must be 3 filter counts >= 1 such as 64,128,128, got {text!r}"
        )
    return ",".join(str(v) for v in values)


def _float(text: str, what: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None


def _int(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be an integer >= {low}, got {text!r}")
    return value
