"""numpy ufuncs called directly, and arrays computed once, on the per-step path.

``np.clip`` is a Python wrapper (``_wrapfunc`` → ``ndarray.clip`` → ``_methods._clip``,
with an ``iinfo`` lookup for integer arrays) around the ``clip`` ufunc; on the small
arrays of one env step the wrapper costs more than the work. Calling the ufunc gives
the same values (it is what the wrapper ends in) at half the cost. The same holds for
``ndarray.sum``/``any``/``all`` (``_methods._sum`` → ``add.reduce`` …) and
``np.nonzero``/``np.flatnonzero`` (``_wrapfunc`` → ``ndarray.nonzero``): the helpers
below call what those end in.
"""

from __future__ import annotations

import functools
import math

import numpy as np

_umath = (getattr(np, "_core", None) or np.core).umath  # numpy 2 renamed np.core

clip = _umath.clip
_count_nonzero = np._core.multiarray.count_nonzero if hasattr(np, "_core") else np.count_nonzero


def any_true(a: np.ndarray) -> bool:
    """``bool(a.any())`` over the whole array."""
    return bool(_count_nonzero(a))


def all_true(a: np.ndarray) -> bool:
    """``bool(a.all())`` of a bool array."""
    return bool(_count_nonzero(a) == a.size)


def total(a: np.ndarray, axis: int | tuple[int, ...]) -> np.ndarray:
    """``a.sum(axis=axis)`` (bools count as int64, as there)."""
    return np.add.reduce(a, axis=axis)


def any_along(a: np.ndarray, axis: int | tuple[int, ...]) -> np.ndarray:
    """``a.any(axis=axis)``."""
    return np.logical_or.reduce(a, axis=axis)


def all_along(a: np.ndarray, axis: int | tuple[int, ...]) -> np.ndarray:
    """``a.all(axis=axis)``."""
    return np.logical_and.reduce(a, axis=axis)


@functools.lru_cache(maxsize=64)
def index_range(n: int) -> np.ndarray:
    """``np.arange(n)``, read-only and made once per ``n`` (an index, e.g. a diagonal's)."""
    out = np.arange(n)
    out.flags.writeable = False
    return out


def max_along(a: np.ndarray, axis: int | None) -> np.ndarray:
    """``a.max(axis=axis)`` (of a non-empty array)."""
    return np.maximum.reduce(a, axis=axis)


@functools.lru_cache(maxsize=64)
def zeros_of(shape: tuple[int, ...]) -> np.ndarray:
    """``np.zeros(shape)``, read-only and made once per shape (an operand, never an output)."""
    out = np.zeros(shape)
    out.flags.writeable = False
    return out


def flat_nonzero(a: np.ndarray) -> np.ndarray:
    """``np.flatnonzero(a)`` of an ndarray."""
    return a.ravel().nonzero()[0]


@functools.lru_cache(maxsize=256)
def unit_steps(n: int) -> np.ndarray:
    """``np.linspace(0.0, 1.0, n)``, read-only and computed once per ``n``: rays and moves
    are sampled at the same few counts every step, and ``linspace`` is slow Python."""
    out = np.linspace(0.0, 1.0, n)
    out.flags.writeable = False
    return out


def cells_of(x: np.ndarray, cell_size: float, last) -> np.ndarray:
    """``clip((x // cell_size).astype(int), 0, last)``: grid cells of coordinates.

    ``floor_divide`` on floats is slow (an ``fmod`` per element: three quarters of a
    batch step's motion test). For a cell size that is a power of two (1 m in every
    preset) ``x * (1 / cell_size)`` is exact, and its truncation is the floor wherever
    ``x >= 0``; below 0 the two differ, but both are at most 0, so both clip to cell 0.
    Other cell sizes take ``//`` itself. Values must be finite.
    """
    mantissa, _ = math.frexp(cell_size)
    q = x * (1.0 / cell_size) if mantissa == 0.5 else x // cell_size
    return clip(q.astype(np.int64), 0, last)
