"""Types of the numeric options: a value out of range is refused by argparse (exit status 2,
naming the option), never carried into the run."""

from __future__ import annotations

import argparse
import math

__all__ = ["count", "positive", "at_most"]

#: The largest count any option takes (steps, intervals, frames): OpenMM's step counts are int64.
MAX_COUNT = 2**62


def _number(text: str, kind):
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected {'an integer' if kind is int else 'a number'}, got {text!r}"
        ) from None
    if kind is float and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return value


def count(text: str) -> int:
    """An integer >= 1 (steps, intervals, frames, workers, frames per second).

    Parameters
    ----------
    text : str
        The option's text.

    Returns
    -------
    int
        The value.
    """
    value = _number(text, int)
    if not 1 <= value <= MAX_COUNT:
        raise argparse.ArgumentTypeError(f"must be at least 1 and at most 2^62, got {value}")
    return value


def at_most(limit: int, lowest: int = 1):
    """A count type of at least ``lowest`` and at most ``limit`` (workers, threads, dpi, timed steps:
    a value beyond it would allocate without bound before anything useful happens).

    Parameters
    ----------
    limit : int
        The largest value.
    lowest : int, default 1
        The smallest value.

    Returns
    -------
    callable
        The argparse type.
    """

    def kind(text: str) -> int:
        value = _number(text, int)
        if not lowest <= value <= limit:
            raise argparse.ArgumentTypeError(f"must lie in [{lowest}, {limit}], got {value}")
        return value

    return kind


def positive(text: str) -> float:
    """A finite number > 0 (hours, tau, L/L0, a scale factor).

    Parameters
    ----------
    text : str
        The option's text.

    Returns
    -------
    float
        The value.
    """
    value = _number(text, float)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return value
