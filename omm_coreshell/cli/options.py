"""Types of the numeric options: a value out of range is refused by argparse (exit status 2,
naming the option), never carried into the run."""

from __future__ import annotations

import argparse
import math

__all__ = ["count", "positive", "nonnegative_count"]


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
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def nonnegative_count(text: str) -> int:
    """An integer >= 0 (warm-up steps).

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
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be 0 or more, got {value}")
    return value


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
