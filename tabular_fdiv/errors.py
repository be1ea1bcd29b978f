"""The project's one exception type for invalid input."""

from __future__ import annotations

__all__ = ["FdivError"]


class FdivError(ValueError):
    """Invalid input: the message names the field and the offending value.

    Every public function raises this (and only this) for bad input, so the
    command-line interface can turn it into a one-line error with exit status 2.
    """
