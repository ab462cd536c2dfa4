"""Argument types shared by subcommands: they reject bad values with a message naming them."""

from __future__ import annotations

import math


def finite_float(text: str) -> float:
    """A finite real number."""
    try:
        value = float(text)
    except ValueError:
        raise ValueError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise ValueError(f"not finite: {text!r}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = finite_float(text)
    if value <= 0:
        raise ValueError(f"must be > 0: {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise ValueError(f"not an integer: {text!r}") from None
    if value < 1:
        raise ValueError(f"must be >= 1: {text!r}")
    return value


# argparse shows the function name in "invalid <name> value" messages.
finite_float.__name__ = "number"
positive_float.__name__ = "positive number"
positive_int.__name__ = "positive integer"


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    value = finite_float(text)
    if value < 0:
        raise ValueError(f"must be >= 0: {text!r}")
    return value


def nonnegative_int(text: str) -> int:
    """An integer >= 0."""
    try:
        return 0 if int(text) == 0 else positive_int(text)
    except ValueError:
        raise ValueError(f"not an integer >= 0: {text!r}") from None


nonnegative_float.__name__ = "non-negative number"
nonnegative_int.__name__ = "non-negative integer"
