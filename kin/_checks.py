"""Argument checks shared by :mod:`kin`, :mod:`doe` and the command line: one copy of each.

- :func:`count` — a whole number within bounds (sample counts, pose counts, factors …);
- :func:`rng` — a ``numpy.random.Generator`` from an int seed, a generator or ``None``;
- :func:`excerpt` — a short, bounded ``repr`` of a value for an error message (never the whole
  value: a bad field of a robot file may be megabytes long).
"""

from __future__ import annotations

import reprlib

import numpy as np

_REPR = reprlib.Repr()
_REPR.maxstring = 40
_REPR.maxother = 40
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 6
_REPR.maxlevel = 3
EXCERPT_CHARS = 80
"""The longest value excerpt an error message shows (characters)."""


def excerpt(value, limit: int = EXCERPT_CHARS) -> str:
    """``repr(value)`` cut to at most ``limit`` characters; the work is bounded by the limits of
    :mod:`reprlib` (a few elements per level, three levels), whatever the size of ``value``."""
    text = _REPR.repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def count(name: str, value, minimum: int = 1, maximum: int | None = None, what: str = "an integer") -> int:
    """``value`` as an ``int`` in ``[minimum, maximum]``; ``ValueError`` naming ``name`` otherwise.

    Booleans and floats (even ``2.0``) are refused: a count is a whole number. ``what`` says what
    the number is in the message ("expected a link frame number in [1, 6], got 9").
    """
    bound = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum:,}]"
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ValueError(f"{name}: expected {what} {bound}, got {excerpt(value)}")
    v = int(value)
    if v < minimum or (maximum is not None and v > maximum):
        raise ValueError(f"{name}: expected {what} {bound}, got {v:,}")
    return v


def rng(seed, name: str = "seed") -> np.random.Generator:
    """A random generator from ``seed``: an int >= 0, an existing ``Generator`` (used as it is, so
    successive calls continue its stream) or ``None`` (fresh entropy)."""
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0):
        raise ValueError(f"{name}: expected an integer >= 0, a numpy Generator or None, got {excerpt(seed)}")
    return np.random.default_rng(seed)
